//! A trained character as files an engine can load (a *bundle*), and what reads them back;
//! the policy's own types are in [`crate::policy`].

pub mod bundle;
pub mod golden;
pub mod motion_file;
