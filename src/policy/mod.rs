//! The exported policy's own types, on the floor below both the trainer ([`crate::rl`]) and
//! the bundle ([`crate::export`]): what either writes and the runtime reads back.
//!
//! - [`net`]: the policy as plain arrays, its forward pass, and its ONNX graph.
//! - [`onnx`]: the ONNX messages a policy graph needs, and a builder.
//! - [`observation`]: the layout of the numbers a policy reads.
//! - [`mixture`]: choosing one component of a mixture policy.
//! - [`fast_tanh`]: the tanh both the trainer and the runtime use, so both give the same
//!   actions.
//! - [`digest`]: the hashes kept of files.

pub mod digest;
pub mod fast_tanh;
pub mod mixture;
pub mod net;
pub mod observation;
pub mod onnx;
