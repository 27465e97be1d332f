//! The recorded motion as BVH, on the database's skeleton (metres) at its frame rate, with the
//! root motion in world space.

use crate::motion::bvh::{Bvh, BvhJoint, Channel};
use crate::output::OutputError;
use crate::tasks::recording::Recording;
use glam::{Quat, Vec3};
use std::path::Path;

/// The recording as BVH: every joint's local rotation from the world rotations shown (so the
/// locked feet and their IK are in), and the hips at their world position.
///
/// The database holds the hips relative to the character's root, and the joints above them
/// (a `joint_Root` and the like) as identities. So when the hips are not the BVH root, the
/// root joint follows the character's ground root without rotating, and the hips get
/// position channels of their own (as in the source files of such skeletons); the other
/// joints sit at their rest offsets.
pub fn to_bvh(rec: &Recording) -> Result<Bvh, String> {
    let n = rec.joints.len();
    let roots = rec.parents.iter().filter(|p| p.is_none()).count();
    if roots != 1 {
        return Err(format!(
            "cannot write BVH for a skeleton with {roots} roots (one is needed)"
        ));
    }
    // The joints above the hips, and the rest offsets of those strictly between the root and
    // the hips.
    let mut above_hips = vec![false; n];
    let mut between = Vec3::ZERO;
    let mut root = rec.hips;
    while let Some(p) = rec.parents[root] {
        above_hips[p] = true;
        if root != rec.hips {
            between += rec.offsets[root];
        }
        root = p;
    }
    let template: Vec<BvhJoint> = (0..n)
        .map(|j| BvhJoint {
            name: rec.joints[j].clone(),
            parent: rec.parents[j],
            offset: rec.offsets[j],
            channels: Vec::new(),
            end_site: rec.end_sites[j],
        })
        .collect();
    let frames = rec.frames.len();
    let mut root_positions = Vec::with_capacity(frames);
    let mut hips_positions = Vec::with_capacity(frames);
    let mut rotations = Vec::with_capacity(frames * n);
    for frame in &rec.frames {
        let world = &frame.rotations;
        root_positions.push(frame.positions[root]);
        hips_positions.push(frame.positions[rec.hips] - frame.positions[root] - between);
        // The parent's rotation as the BVH has it: identity above the hips.
        let parent = |j: usize| match rec.parents[j] {
            Some(p) if !above_hips[p] => world[p],
            _ => Quat::IDENTITY,
        };
        rotations.extend((0..n).map(|j| {
            if above_hips[j] {
                Quat::IDENTITY
            } else {
                parent(j).inverse() * world[j]
            }
        }));
    }
    let mut bvh = Bvh::from_local_poses(&template, 1.0 / rec.fps, &root_positions, &rotations);
    if root != rec.hips {
        add_position_channels(&mut bvh, rec.hips, &hips_positions);
    }
    Ok(bvh)
}

/// Gives joint `j` position channels (before its rotations) holding `positions`, one a frame.
fn add_position_channels(bvh: &mut Bvh, j: usize, positions: &[Vec3]) {
    use Channel::*;
    let before: usize = bvh.joints[..j].iter().map(|x| x.channels.len()).sum();
    let stride = bvh.channel_count();
    let mut motion = Vec::with_capacity(bvh.motion.len() + 3 * positions.len());
    for (values, p) in bvh.motion.chunks_exact(stride).zip(positions) {
        motion.extend_from_slice(&values[..before]);
        motion.extend_from_slice(&p.to_array());
        motion.extend_from_slice(&values[before..]);
    }
    bvh.motion = motion;
    bvh.joints[j]
        .channels
        .splice(0..0, [Xposition, Yposition, Zposition]);
}

/// Writes the recording as a BVH file (atomically).
pub fn write(rec: &Recording, path: &Path) -> Result<(), OutputError> {
    let bvh = to_bvh(rec).map_err(|e| OutputError::new(path, e))?;
    bvh.save(path)
        .map_err(|e| OutputError::new(path, e.message))
}
