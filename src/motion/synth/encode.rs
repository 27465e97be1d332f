//! Poses to BVH channels: root position, then Euler angles per joint in the skeleton's orders.

use super::pose::Pose;
use super::skeleton::{bvh_joints, JOINT_ORDER, ROOT_ORDER};
use crate::motion::bvh::{quat_to_euler_degrees, Bvh};

/// A BVH clip of `poses`, `frame_time` seconds apart. Each angle is unwrapped against the
/// previous frame so channels stay continuous (a whole turn adds 360 rather than jumping).
pub fn to_bvh(poses: &[Pose], frame_time: f32) -> Bvh {
    let joints = bvh_joints();
    let per_frame = 3 + 3 * joints.len();
    let mut motion = Vec::with_capacity(poses.len() * per_frame);
    for (f, pose) in poses.iter().enumerate() {
        motion.extend_from_slice(&pose.root.to_array());
        for (j, q) in pose.rotations.iter().enumerate() {
            let order = if j == 0 { ROOT_ORDER } else { JOINT_ORDER };
            for a in quat_to_euler_degrees(*q, order) {
                let k = motion.len();
                let unwrapped = match f {
                    0 => a,
                    _ => {
                        let prev = motion[k - per_frame];
                        a + 360.0 * ((prev - a) / 360.0).round()
                    }
                };
                motion.push(unwrapped);
            }
        }
    }
    Bvh {
        joints,
        frame_time,
        motion,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::synth::skeleton::{offsets, parents, JOINT_COUNT};
    use glam::{Quat, Vec3};

    /// The encoding must reproduce, through `Bvh::world_positions`, the joint positions the
    /// generator meant: forward kinematics of the same local rotations.
    #[test]
    fn fk_of_encoded_clip_matches_intended_positions() {
        let (parents, offsets) = (parents(), offsets());
        let mut poses = Vec::new();
        for f in 0..50 {
            let mut rotations = [Quat::IDENTITY; JOINT_COUNT];
            for (j, r) in rotations.iter_mut().enumerate() {
                let s = (f * JOINT_COUNT + j) as f32;
                *r = Quat::from_euler(
                    glam::EulerRot::XYZ,
                    (s * 0.37).sin() * 2.5,
                    (s * 0.71).cos() * 1.5,
                    (s * 1.13).sin() * 3.0,
                );
            }
            let root = Vec3::new(f as f32 * 0.9, 0.95, -(f as f32) * 1.3);
            poses.push(Pose { root, rotations });
        }
        let bvh = to_bvh(&poses, 1.0 / 30.0);
        for (f, pose) in poses.iter().enumerate() {
            let mut world = [(Vec3::ZERO, Quat::IDENTITY); JOINT_COUNT];
            for j in 0..JOINT_COUNT {
                world[j] = match parents[j] {
                    None => (pose.root, pose.rotations[j]),
                    Some(p) => (
                        world[p].0 + world[p].1 * offsets[j],
                        world[p].1 * pose.rotations[j],
                    ),
                };
            }
            let decoded = bvh.world_positions(f);
            for j in 0..JOINT_COUNT {
                let err = (decoded[j] - world[j].0).length();
                assert!(err < 1e-3, "frame {f} joint {j}: {err} m");
            }
        }
    }
}
