//! A trained character as files an engine can load (a *bundle*), and what reads them back.
//!
//! - [`onnx`]: the ONNX messages a policy graph needs, and a builder.
//! - [`policy`]: the policy as plain arrays, its forward pass, and its ONNX graph.

pub mod bundle;
pub mod golden;
pub mod motion_file;
pub mod onnx;
pub mod policy;
