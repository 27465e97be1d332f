//! The recorded motion as BVH, on the database's skeleton (metres) at its frame rate, with the
//! root motion in world space.

use crate::motion::bvh::{Bvh, BvhJoint};
use crate::output::OutputError;
use crate::tasks::recording::Recording;
use glam::{Quat, Vec3};
use std::path::Path;

/// The recording as BVH: every joint's local rotation from the world rotations shown (so the
/// locked feet and their IK are in), and the hips at their world position.
///
/// Joints above the hips are identities in the database (the hips are relative to the
/// character's root), so they are written as identities and the root joint's position
/// channel is set where it puts the hips. Other joints sit at their rest offsets.
pub fn to_bvh(rec: &Recording) -> Result<Bvh, String> {
    let n = rec.joints.len();
    let roots = rec.parents.iter().filter(|p| p.is_none()).count();
    if roots != 1 {
        return Err(format!(
            "cannot write BVH for a skeleton with {roots} roots (one is needed)"
        ));
    }
    let mut above_hips = vec![false; n];
    let mut hips_from_root = Vec3::ZERO;
    let mut j = rec.hips;
    while let Some(p) = rec.parents[j] {
        above_hips[p] = true;
        hips_from_root += rec.offsets[j];
        j = p;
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
    let mut root_positions = Vec::with_capacity(rec.frames.len());
    let mut rotations = Vec::with_capacity(rec.frames.len() * n);
    for frame in &rec.frames {
        let world = &frame.rotations;
        root_positions.push(frame.positions[rec.hips] - hips_from_root);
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
    Ok(Bvh::from_local_poses(
        &template,
        1.0 / rec.fps,
        &root_positions,
        &rotations,
    ))
}

/// Writes the recording as a BVH file (atomically).
pub fn write(rec: &Recording, path: &Path) -> Result<(), OutputError> {
    let bvh = to_bvh(rec).map_err(|e| OutputError::new(path, e))?;
    bvh.save(path)
        .map_err(|e| OutputError::new(path, e.message))
}
