//! Tasks built on motion matching, exposed to learning through [`crate::rl::env::Env`].

pub mod baseline;
pub mod goal;
pub mod scripted;

use serde::{Deserialize, Serialize};

/// Which task an experiment runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskKind {
    Goal,
    /// The tiny built-in point-mass environment (no motion), for tests and sanity checks.
    PointMass,
}

/// `[task]`: what the character must do.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskConfig {
    pub kind: TaskKind,
    /// Goals are drawn uniformly from the square of this half-size (m) around the start.
    pub goal_range_m: f32,
    pub goal_min_distance_m: f32,
    pub success_radius_m: f32,
    pub max_steps: u32,
    /// Reward per step is `-reward_distance_scale * distance_to_goal_m`.
    pub reward_distance_scale: f32,
}

impl Default for TaskConfig {
    fn default() -> Self {
        Self {
            kind: TaskKind::Goal,
            goal_range_m: 10.0,
            goal_min_distance_m: 1.0,
            success_radius_m: 0.5,
            max_steps: 1000,
            reward_distance_scale: 0.1,
        }
    }
}

impl TaskConfig {
    pub fn validate(&self) -> Result<(), String> {
        for (key, v) in [
            ("goal_range_m", self.goal_range_m),
            ("success_radius_m", self.success_radius_m),
            ("reward_distance_scale", self.reward_distance_scale),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("task.{key} must be > 0, got {v}"));
            }
        }
        if !(self.goal_min_distance_m >= 0.0 && self.goal_min_distance_m < self.goal_range_m) {
            return Err(format!(
                "task.goal_min_distance_m must be in [0, task.goal_range_m), got {}",
                self.goal_min_distance_m
            ));
        }
        if self.max_steps == 0 {
            return Err("task.max_steps must be >= 1".into());
        }
        Ok(())
    }
}
