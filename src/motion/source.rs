//! What a database is built from: clips as parsed BVH, and where they came from.

use crate::motion::bvh::Bvh;
use std::path::PathBuf;

/// A clip before it enters the database.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceClip {
    pub name: String,
    pub bvh: Bvh,
}

/// Where the frames came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    Synthetic,
    Bvh(PathBuf),
    /// A database read back from an exported bundle's motion file.
    Bundle(PathBuf),
}
