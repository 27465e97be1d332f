//! What a BVH file holds: the joint hierarchy, its channels, the motion, and its errors.

use glam::Vec3;
use std::path::PathBuf;

/// One animation channel of a joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    Xposition,
    Yposition,
    Zposition,
    Xrotation,
    Yrotation,
    Zrotation,
}

impl Channel {
    pub(super) const ALL: [Channel; 6] = [
        Channel::Xposition,
        Channel::Yposition,
        Channel::Zposition,
        Channel::Xrotation,
        Channel::Yrotation,
        Channel::Zrotation,
    ];

    /// The channel's name as written in a BVH file.
    pub(super) fn name(self) -> &'static str {
        match self {
            Channel::Xposition => "Xposition",
            Channel::Yposition => "Yposition",
            Channel::Zposition => "Zposition",
            Channel::Xrotation => "Xrotation",
            Channel::Yrotation => "Yrotation",
            Channel::Zrotation => "Zrotation",
        }
    }

    pub(super) fn from_name(name: &str) -> Option<Channel> {
        Self::ALL
            .into_iter()
            .find(|c| c.name().eq_ignore_ascii_case(name))
    }
}

/// A joint of the hierarchy. Joints are stored parents-first (`parent < index`).
#[derive(Debug, Clone, PartialEq)]
pub struct BvhJoint {
    pub name: String,
    pub parent: Option<usize>,
    pub offset: Vec3,
    pub channels: Vec<Channel>,
    /// Offset of the `End Site` child, if the joint has one.
    pub end_site: Option<Vec3>,
}

/// A parsed BVH file: hierarchy plus motion, in the file's own units.
#[derive(Debug, Clone, PartialEq)]
pub struct Bvh {
    pub joints: Vec<BvhJoint>,
    /// Seconds per frame.
    pub frame_time: f32,
    /// Channel values, frame-major: `motion[frame * channel_count() + k]`; rotations in degrees.
    pub motion: Vec<f32>,
}

/// A BVH error, located in its file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}:{line}: {message}", file.display())]
pub struct BvhError {
    pub file: PathBuf,
    /// 1-based line number (0 when the error is not about a line: the file could not be read
    /// or written).
    pub line: usize,
    pub message: String,
}
