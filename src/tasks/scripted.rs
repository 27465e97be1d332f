//! The scripted controller: what a game's gamepad controller would ask motion matching for.
//!
//! It wants a velocity towards the goal (run when far, walk when near, slowing to a stop at the
//! goal) and to face where it goes, predicts the next second of root motion with critically
//! damped springs from the character's current velocity and facing, and turns the prediction
//! into the 12 trajectory numbers of the query.

use crate::motion::features::{POSE_DIM, TRAJECTORY_DIM};
use crate::motion::matching::Matcher;
use crate::motion::spring::{predict_position, predict_rotation};
use crate::tasks::boxes::SensorGrid;
use glam::{Quat, Vec2, Vec3};
use serde::{Deserialize, Serialize};

/// `[scripted]`: the gamepad-like controller's tuning.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScriptedConfig {
    pub walk_speed: f32,
    pub run_speed: f32,
    /// Farther than this from the goal (m), run.
    pub run_distance: f32,
    /// Within this distance (m) the wanted speed falls linearly to zero at the goal.
    pub slow_distance: f32,
    /// Half-lives (s) of the velocity and facing springs.
    pub velocity_halflife: f32,
    pub rotation_halflife: f32,
    /// Obstacle avoidance: how hard occupied sensor cells push the wanted direction away, and
    /// from how far (m) they start to.
    pub avoid_gain: f32,
    pub avoid_range_m: f32,
}

impl Default for ScriptedConfig {
    fn default() -> Self {
        Self {
            walk_speed: 1.3,
            run_speed: 3.5,
            run_distance: 4.0,
            slow_distance: 1.0,
            velocity_halflife: 0.27,
            rotation_halflife: 0.27,
            avoid_gain: 2.0,
            avoid_range_m: 2.5,
        }
    }
}

impl ScriptedConfig {
    pub fn validate(&self) -> Result<(), String> {
        for (key, v) in [
            ("walk_speed", self.walk_speed),
            ("run_speed", self.run_speed),
            ("run_distance", self.run_distance),
            ("slow_distance", self.slow_distance),
            ("velocity_halflife", self.velocity_halflife),
            ("rotation_halflife", self.rotation_halflife),
            ("avoid_range_m", self.avoid_range_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("scripted.{key} must be > 0, got {v}"));
            }
        }
        if !(self.avoid_gain.is_finite() && self.avoid_gain >= 0.0) {
            return Err(format!(
                "scripted.avoid_gain must be >= 0, got {}",
                self.avoid_gain
            ));
        }
        Ok(())
    }

    /// Turns the wanted world velocity away from occupied cells of the sensor grid (a
    /// potential field: each cell within `avoid_range_m` pushes away from itself, harder when
    /// near and ahead), and slows down to a walk when something is close ahead.
    pub fn avoid(&self, desired: Vec3, rotation: Quat, grid: &SensorGrid, cells: &[f32]) -> Vec3 {
        let speed = desired.length();
        if speed < 1e-4 {
            return desired;
        }
        let local = rotation.inverse() * desired / speed;
        let want = Vec2::new(local.x, local.z);
        let mut push = Vec2::ZERO;
        let mut nearest_ahead = f32::INFINITY;
        for row in 0..grid.cells {
            for col in 0..grid.cells {
                if cells[row * grid.cells + col] <= 0.0 {
                    continue;
                }
                let c = grid.cell_center(row, col);
                let d = c.length();
                if d < 1e-3 || d > self.avoid_range_m {
                    continue;
                }
                let ahead = (c.dot(want) / d).max(0.0);
                if ahead > 0.5 {
                    nearest_ahead = nearest_ahead.min(d);
                }
                let w = (1.0 - d / self.avoid_range_m).powi(2) * (0.25 + ahead);
                push -= c / d * w;
            }
        }
        let dir = (want + push * self.avoid_gain).normalize_or(want);
        let speed = if nearest_ahead < 1.5 {
            speed.min(self.walk_speed)
        } else {
            speed
        };
        rotation * Vec3::new(dir.x, 0.0, dir.y) * speed
    }

    /// The velocity wanted at world position `at` on the way to `goal` (horizontal).
    pub fn desired_velocity(&self, at: Vec3, goal: Vec3) -> Vec3 {
        let to_goal = Vec3::new(goal.x - at.x, 0.0, goal.z - at.z);
        let distance = to_goal.length();
        if distance < 1e-4 {
            return Vec3::ZERO;
        }
        let cruise = if distance > self.run_distance {
            self.run_speed
        } else {
            self.walk_speed
        };
        let speed = cruise * (distance / self.slow_distance).min(1.0);
        to_goal / distance * speed
    }
}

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
        let d = inv * (x - x0);
        let f = inv * (q * Vec3::Z);
        out[2 * k] = d.x;
        out[2 * k + 1] = d.z;
        out[6 + 2 * k] = f.x;
        out[6 + 2 * k + 1] = f.z;
    }
    db.normalization
        .normalize_part(POSE_DIM, &mut out[..TRAJECTORY_DIM]);
}
