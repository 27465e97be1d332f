//! BVH motion files: parse, write, and evaluate joint transforms.
//!
//! ```no_run
//! use mmrl::motion::bvh::Bvh;
//! let bvh = Bvh::load("walk.bvh".as_ref()).unwrap();
//! let world = bvh.world_positions(0);
//! println!("{} joints, hips at {:?}", bvh.joints.len(), world[0]);
//! ```

use glam::{EulerRot, Quat, Vec3};
use std::path::{Path, PathBuf};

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
    /// 1-based line number (0 when the file could not be read at all).
    pub line: usize,
    pub message: String,
}

impl Bvh {
    /// Number of channels per frame.
    pub fn channel_count(&self) -> usize {
        self.joints.iter().map(|j| j.channels.len()).sum()
    }

    /// Number of frames.
    pub fn frame_count(&self) -> usize {
        let c = self.channel_count();
        if c == 0 {
            0
        } else {
            self.motion.len() / c
        }
    }

    /// Local translation and rotation of every joint at `frame`. A joint without position
    /// channels has its offset as translation; position channels replace the offset.
    pub fn local_pose(&self, frame: usize, translations: &mut [Vec3], rotations: &mut [Quat]) {
        let values = &self.motion[frame * self.channel_count()..];
        let mut k = 0;
        for (j, joint) in self.joints.iter().enumerate() {
            let mut t = joint.offset;
            let mut has_position = false;
            let mut pos = Vec3::ZERO;
            let mut q = Quat::IDENTITY;
            for &c in &joint.channels {
                let v = values[k];
                k += 1;
                match c {
                    Channel::Xposition => (pos.x, has_position) = (v, true),
                    Channel::Yposition => (pos.y, has_position) = (v, true),
                    Channel::Zposition => (pos.z, has_position) = (v, true),
                    // Channels apply left to right: R = R1 * R2 * R3.
                    Channel::Xrotation => q *= Quat::from_rotation_x(v.to_radians()),
                    Channel::Yrotation => q *= Quat::from_rotation_y(v.to_radians()),
                    Channel::Zrotation => q *= Quat::from_rotation_z(v.to_radians()),
                }
            }
            if has_position {
                t = pos;
            }
            translations[j] = t;
            rotations[j] = q;
        }
    }

    /// World position of every joint at `frame` (file units).
    pub fn world_positions(&self, frame: usize) -> Vec<Vec3> {
        let n = self.joints.len();
        let mut t = vec![Vec3::ZERO; n];
        let mut r = vec![Quat::IDENTITY; n];
        self.local_pose(frame, &mut t, &mut r);
        let mut world_r = vec![Quat::IDENTITY; n];
        let mut world_t = vec![Vec3::ZERO; n];
        for j in 0..n {
            match self.joints[j].parent {
                None => {
                    world_r[j] = r[j];
                    world_t[j] = t[j];
                }
                Some(p) => {
                    world_r[j] = world_r[p] * r[j];
                    world_t[j] = world_t[p] + world_r[p] * t[j];
                }
            }
        }
        world_t
    }
}

/// Euler angles (degrees) of `q` for the rotation channels `order` (applied left to right),
/// as written to a BVH file.
pub fn quat_to_euler_degrees(q: Quat, order: [Channel; 3]) -> [f32; 3] {
    use Channel::*;
    let rot = match order {
        [Xrotation, Yrotation, Zrotation] => EulerRot::XYZ,
        [Xrotation, Zrotation, Yrotation] => EulerRot::XZY,
        [Yrotation, Xrotation, Zrotation] => EulerRot::YXZ,
        [Yrotation, Zrotation, Xrotation] => EulerRot::YZX,
        [Zrotation, Xrotation, Yrotation] => EulerRot::ZXY,
        [Zrotation, Yrotation, Xrotation] => EulerRot::ZYX,
        _ => panic!("not a rotation order: {order:?}"),
    };
    let (a, b, c) = q.to_euler(rot);
    [a.to_degrees(), b.to_degrees(), c.to_degrees()]
}

impl Bvh {
    /// Parses BVH text; `file` only names the source in errors.
    pub fn parse(_text: &str, _file: &Path) -> Result<Bvh, BvhError> {
        todo!("BVH parser")
    }

    /// Reads and parses a BVH file.
    pub fn load(path: &Path) -> Result<Bvh, BvhError> {
        let text = std::fs::read_to_string(path).map_err(|e| BvhError {
            file: path.to_path_buf(),
            line: 0,
            message: format!("cannot read: {e}"),
        })?;
        Self::parse(&text, path)
    }

    /// BVH text of this motion.
    pub fn to_bvh_string(&self) -> String {
        todo!("BVH writer")
    }
}
