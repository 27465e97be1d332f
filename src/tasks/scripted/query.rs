//! The scripted controller's query: a wanted velocity turned into the 12 trajectory numbers.

use super::config::ScriptedConfig;
use crate::motion::features::{POSE_DIM, TRAJECTORY_DIM};
use crate::motion::matching::Matcher;
use crate::motion::spring::{predict_position, predict_rotation};
use glam::{Quat, Vec3};

/// Writes the 12 normalized trajectory numbers that steer `matcher` towards the world
/// velocity `desired_velocity`, facing along it (or keeping the facing when it is ~zero).
pub fn trajectory_towards(
    matcher: &Matcher,
    desired_velocity: Vec3,
    config: &ScriptedConfig,
    out: &mut [f32],
) {
    let db = &matcher.db;
    let x0 = matcher.root_position;
    let v0 = matcher.root_velocity();
    let q0 = matcher.root_rotation;
    let w0 = Vec3::Y * matcher.root_yaw_rate();
    let target_rotation = if desired_velocity.length_squared() > 1e-4 {
        Quat::from_rotation_y(desired_velocity.x.atan2(desired_velocity.z))
    } else {
        q0
    };
    let inv = q0.inverse();
    for (k, &frames) in db.future_frames.iter().enumerate() {
        let t = frames as f32 / db.fps;
        let (x, _, _) = predict_position(
            x0,
            v0,
            Vec3::ZERO,
            desired_velocity,
            config.velocity_halflife,
            t,
        );
        let (q, _) = predict_rotation(q0, w0, target_rotation, config.rotation_halflife, t);
        set_future(out, k, inv * (x - x0), inv * (q * Vec3::Z));
    }
    db.normalization
        .normalize_part(POSE_DIM, &mut out[..TRAJECTORY_DIM]);
}

/// Writes future point `k` of a raw (not yet normalized) trajectory query: the root's
/// `offset` and `facing` then, in the character's frame (only x and z are kept).
pub fn set_future(out: &mut [f32], k: usize, offset: Vec3, facing: Vec3) {
    out[2 * k] = offset.x;
    out[2 * k + 1] = offset.z;
    out[6 + 2 * k] = facing.x;
    out[6 + 2 * k + 1] = facing.z;
}
