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
use std::cmp::Reverse;
use std::collections::BinaryHeap;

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
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("scripted.{key} must be > 0, got {v}"));
            }
        }
        Ok(())
    }

    /// Re-plans the way to the goal on the sensor grid every step, as a game's local
    /// navigation would: a shortest path (8-connected, cells next to an occupied cell avoided)
    /// from the character's cell to the goal's cell, or (goal outside the grid) to the border
    /// cell that is cheapest counting the straight-line rest of the way to the goal; the
    /// character then heads for the path's cell ~1 m ahead,
    /// and walks when something is close ahead. Sees the goal through `goal_local` (character
    /// frame, x left, z forward). Cells occupied in `cells` (now) or in `ahead` (where the boxes
    /// are going; may be all zero) are avoided alike.
    pub fn avoid(
        &self,
        desired: Vec3,
        rotation: Quat,
        grid: &SensorGrid,
        cells: &[f32],
        ahead: &[f32],
        goal_local: Vec2,
    ) -> Vec3 {
        let speed = desired.length();
        if speed < 1e-4 {
            return desired;
        }
        let n = grid.cells;
        let cell = grid.size / n as f32;
        let occupied = |i: usize| cells[i] > 0.0 || ahead.get(i).is_some_and(|&a| a > 0.0);
        // Cells touching an occupied cell are out too: the character is ~one cell wide.
        let blocked: Vec<bool> = (0..n * n)
            .map(|i| {
                let (r, c) = ((i / n) as isize, (i % n) as isize);
                (-1..=1).any(|dr| {
                    (-1..=1).any(|dc| {
                        let (rr, cc) = (r + dr, c + dc);
                        rr >= 0
                            && cc >= 0
                            && rr < n as isize
                            && cc < n as isize
                            && occupied(rr as usize * n + cc as usize)
                    })
                })
            })
            .collect();
        let start = (n / 2) * n + n / 2;
        // Dijkstra from the character's cell (it may itself be "blocked": leave it anyway).
        let mut dist = vec![f32::INFINITY; n * n];
        let mut parent = vec![usize::MAX; n * n];
        let mut heap = BinaryHeap::with_capacity(n * n);
        dist[start] = 0.0;
        // Non-negative f32s order like their bit patterns.
        heap.push(Reverse((0f32.to_bits(), start)));
        while let Some(Reverse((d_bits, i))) = heap.pop() {
            if f32::from_bits(d_bits) > dist[i] {
                continue; // a stale entry
            }
            let (r, c) = ((i / n) as isize, (i % n) as isize);
            for (dr, dc) in [
                (-1, 0),
                (1, 0),
                (0, -1),
                (0, 1),
                (-1, -1),
                (-1, 1),
                (1, -1),
                (1, 1),
            ] {
                let (rr, cc) = (r + dr, c + dc);
                if rr < 0 || cc < 0 || rr >= n as isize || cc >= n as isize {
                    continue;
                }
                let j = rr as usize * n + cc as usize;
                if blocked[j] {
                    continue;
                }
                let d = dist[i]
                    + cell
                        * if dr != 0 && dc != 0 {
                            std::f32::consts::SQRT_2
                        } else {
                            1.0
                        };
                if d < dist[j] {
                    dist[j] = d;
                    parent[j] = i;
                    heap.push(Reverse((d.to_bits(), j)));
                }
            }
        }
        // Where the path must lead: the goal's cell when the grid holds the goal, else out of
        // the grid, through the border cell that leaves the least straight-line way on.
        let center = |i: usize| grid.cell_center(i / n, i % n);
        let half = grid.size / 2.0;
        let goal_cell = (goal_local.x.abs() < half && goal_local.y.abs() < half).then(|| {
            let q = (goal_local + Vec2::splat(half)) / cell;
            (q.y as usize).min(n - 1) * n + (q.x as usize).min(n - 1)
        });
        let exit = |i: usize| {
            let (r, c) = (i / n, i % n);
            match goal_cell {
                Some(g) => i == g,
                None => r == 0 || c == 0 || r == n - 1 || c == n - 1,
            }
        };
        let any_exit = (0..n * n).any(|i| exit(i) && dist[i].is_finite());
        let best = (0..n * n)
            .filter(|&i| dist[i].is_finite() && (exit(i) || !any_exit))
            .min_by(|&a, &b| {
                (dist[a] + center(a).distance(goal_local))
                    .total_cmp(&(dist[b] + center(b).distance(goal_local)))
            })
            .unwrap_or(start);
        // Walk back to the path's cell about 1 m from the character.
        let mut aim = best;
        while parent[aim] != usize::MAX && dist[aim] > 1.0 {
            aim = parent[aim];
        }
        let dir = if aim == start {
            goal_local
        } else {
            center(aim)
        };
        let dir = dir.normalize_or(Vec2::Y);
        let close_ahead = (0..n * n).any(|i| {
            let c = center(i);
            occupied(i) && c.length() < 1.5 && c.dot(dir) > 0.5 * c.length()
        });
        let speed = if close_ahead || aim != best {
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
