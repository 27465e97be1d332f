//! The synthetic character: joint hierarchy, rest offsets (metres, Y up, facing +Z, left = +X)
//! and the segment lengths the animation code needs.

use crate::motion::bvh::{BvhJoint, Channel};
use glam::Vec3;

pub const HIPS: usize = 0;
pub const SPINE: usize = 1;
pub const SPINE1: usize = 2;
pub const SPINE2: usize = 3;
pub const NECK: usize = 4;
pub const HEAD: usize = 5;
/// Per side (0 = left, 1 = right).
pub const SHOULDER: [usize; 2] = [6, 10];
pub const ARM: [usize; 2] = [7, 11];
pub const FOREARM: [usize; 2] = [8, 12];
pub const HAND: [usize; 2] = [9, 13];
pub const UPLEG: [usize; 2] = [14, 18];
pub const LEG: [usize; 2] = [15, 19];
pub const FOOT: [usize; 2] = [16, 20];
pub const TOE: [usize; 2] = [17, 21];
pub const JOINT_COUNT: usize = 22;

/// +1 for the left side (+X), -1 for the right.
pub const SIDE_SIGN: [f32; 2] = [1.0, -1.0];

/// Hips height with straight legs (the rest pose).
pub const REST_HIPS_HEIGHT: f32 = 0.98;
pub const THIGH: f32 = 0.44;
pub const SHIN: f32 = 0.42;
/// Height of the ankle (foot joint) above the floor when the foot is flat.
pub const ANKLE_HEIGHT: f32 = REST_HIPS_HEIGHT + HIP_Y - THIGH - SHIN;
/// Hip joint below the hips joint.
const HIP_Y: f32 = -0.05;
const HIP_X: f32 = 0.09;
/// Toe joint (ball of the foot) relative to the ankle: ahead and down.
pub const TOE_FORWARD: f32 = 0.13;
pub const TOE_DOWN: f32 = 0.05;

/// Hip joint relative to the hips joint, per side.
pub fn hip_offset(side: usize) -> Vec3 {
    Vec3::new(SIDE_SIGN[side] * HIP_X, HIP_Y, 0.0)
}

struct Def {
    name: &'static str,
    parent: Option<usize>,
    offset: [f32; 3],
    end_site: Option<[f32; 3]>,
}

const fn def(
    name: &'static str,
    parent: usize,
    offset: [f32; 3],
    end_site: Option<[f32; 3]>,
) -> Def {
    Def {
        name,
        parent: Some(parent),
        offset,
        end_site,
    }
}

/// Rest pose: standing straight, arms hanging down. Parents come first.
const DEFS: [Def; JOINT_COUNT] = [
    Def {
        name: "Hips",
        parent: None,
        offset: [0.0, REST_HIPS_HEIGHT, 0.0],
        end_site: None,
    },
    def("Spine", HIPS, [0.0, 0.10, -0.01], None),
    def("Spine1", SPINE, [0.0, 0.12, 0.0], None),
    def("Spine2", SPINE1, [0.0, 0.12, 0.01], None),
    def("Neck", SPINE2, [0.0, 0.16, 0.0], None),
    def("Head", NECK, [0.0, 0.10, 0.02], Some([0.0, 0.16, 0.0])),
    def("LeftShoulder", SPINE2, [0.03, 0.12, 0.0], None),
    def("LeftArm", 6, [0.15, -0.01, -0.01], None),
    def("LeftForeArm", 7, [0.0, -0.28, 0.0], None),
    def("LeftHand", 8, [0.0, -0.25, 0.0], Some([0.0, -0.16, 0.0])),
    def("RightShoulder", SPINE2, [-0.03, 0.12, 0.0], None),
    def("RightArm", 10, [-0.15, -0.01, -0.01], None),
    def("RightForeArm", 11, [0.0, -0.28, 0.0], None),
    def("RightHand", 12, [0.0, -0.25, 0.0], Some([0.0, -0.16, 0.0])),
    def("LeftUpLeg", HIPS, [HIP_X, HIP_Y, 0.0], None),
    def("LeftLeg", 14, [0.0, -THIGH, 0.0], None),
    def("LeftFoot", 15, [0.0, -SHIN, 0.0], None),
    def(
        "LeftToe",
        16,
        [0.0, -TOE_DOWN, TOE_FORWARD],
        Some([0.0, 0.0, 0.07]),
    ),
    def("RightUpLeg", HIPS, [-HIP_X, HIP_Y, 0.0], None),
    def("RightLeg", 18, [0.0, -THIGH, 0.0], None),
    def("RightFoot", 19, [0.0, -SHIN, 0.0], None),
    def(
        "RightToe",
        20,
        [0.0, -TOE_DOWN, TOE_FORWARD],
        Some([0.0, 0.0, 0.07]),
    ),
];

/// Rotation channel order of every joint, and of the root.
pub const JOINT_ORDER: [Channel; 3] = [Channel::Zrotation, Channel::Yrotation, Channel::Xrotation];
/// Heading first, so the root's yaw channel is continuous however far the character turns.
pub const ROOT_ORDER: [Channel; 3] = [Channel::Yrotation, Channel::Xrotation, Channel::Zrotation];

/// Parent of every joint (`None` for the root).
#[cfg(test)]
pub fn parents() -> [Option<usize>; JOINT_COUNT] {
    DEFS.map(|d| d.parent)
}

/// Rest offset of every joint from its parent.
#[cfg(test)]
pub fn offsets() -> [Vec3; JOINT_COUNT] {
    DEFS.map(|d| Vec3::from(d.offset))
}

/// The hierarchy as BVH joints: the root with position and rotation channels, the others with
/// rotations only.
pub fn bvh_joints() -> Vec<BvhJoint> {
    use Channel::*;
    DEFS.iter()
        .map(|d| BvhJoint {
            name: d.name.to_string(),
            parent: d.parent,
            offset: Vec3::from(d.offset),
            channels: match d.parent {
                None => [Xposition, Yposition, Zposition]
                    .into_iter()
                    .chain(ROOT_ORDER)
                    .collect(),
                Some(_) => JOINT_ORDER.to_vec(),
            },
            end_site: d.end_site.map(Vec3::from),
        })
        .collect()
}
