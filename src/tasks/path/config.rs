//! `[task.path]`: the path task's paths, observation and reward.

use crate::validate::{require, ConfigError, Range};
use serde::{Deserialize, Serialize};

/// `[task.path]`: how training and evaluation paths are drawn, what the policy sees of them,
/// and what following them pays.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PathConfig {
    /// Random paths are this long (m), uniformly in `[min, max]`.
    pub length_m: [f32; 2],
    /// A path is walked at a speed (m/s) uniform in `walk_speed` or, with probability
    /// `run_share`, in `run_speed`: the database's two gaits, not the jog between them that
    /// neither plays.
    pub walk_speed: [f32; 2],
    pub run_speed: [f32; 2],
    pub run_share: f32,
    /// The share of random paths with sharp corners between their pieces; the others are
    /// smooth (straights and arcs).
    pub corner_share: f32,
    /// Sharpest corner (degrees of turn) of a random path.
    pub max_corner_deg: f32,
    /// Tightest arc radius (m); at speed `v` an arc is no tighter than `v^2 /
    /// arc_lateral_accel` either, as nobody runs a 1 m circle.
    pub min_radius_m: f32,
    pub arc_lateral_accel: f32,
    /// Training only: the sharpest corner and the tightest arc grow from gentle (30 degrees,
    /// 8 m) to the limits above over this fraction of training (0: the limits from the start).
    pub curvature_curriculum: f32,
    /// The policy sees this many points of the path ahead of its projection, each
    /// `point_spacing_s` seconds of the target speed further along.
    pub points: usize,
    pub point_spacing_s: f32,
    /// The episode fails when the character is farther than this (m) from the path.
    pub max_deviation_m: f32,
    /// Reward per step: `reward_progress * (min(pace, 1) - max(pace - pace_tolerance, 0))`,
    /// where `pace` is the step's progress along the path over the target speed's: 1 at the
    /// target speed and up to `pace_tolerance` times it (room to make up for a start or a
    /// corner), less below and above...
    pub reward_progress: f32,
    pub pace_tolerance: f32,
    /// ...minus `reward_deviation * deviation (m)`...
    pub reward_deviation: f32,
    /// ...minus `reward_lag * lag (s)`, how far the character is behind a point that left
    /// the start with it and moves along the path at the target speed: time lost in a corner
    /// or at the start is made up afterwards (the pace term alone pays each step for itself
    /// only). Minus the jump penalty (`task.reward_jump_scale`); `task.reward_success` on
    /// completing the path.
    pub reward_lag: f32,
    /// Steps allowed per path: `slack x length / speed` seconds, plus 5 s to get going.
    pub time_slack: f32,
}

impl Default for PathConfig {
    fn default() -> Self {
        Self {
            length_m: [20.0, 40.0],
            walk_speed: [1.0, 1.6],
            run_speed: [2.5, 3.5],
            run_share: 0.5,
            corner_share: 0.5,
            max_corner_deg: 150.0,
            min_radius_m: 1.0,
            arc_lateral_accel: 3.0,
            curvature_curriculum: 0.0,
            points: 6,
            point_spacing_s: 1.0 / 3.0,
            max_deviation_m: 2.0,
            reward_progress: 1.0,
            pace_tolerance: 1.2,
            reward_deviation: 2.0,
            reward_lag: 0.3,
            time_slack: 2.0,
        }
    }
}

/// `[task.path]`'s ranges (see [`Range`]), as keys of `[task]` (checked with its own).
pub const RANGES: &[Range] = &[
    Range::above("path.length_m", 0.0, 1000.0),
    Range::above("path.walk_speed", 0.0, 10.0),
    Range::above("path.run_speed", 0.0, 10.0),
    Range::closed("path.run_share", 0.0, 1.0),
    Range::closed("path.corner_share", 0.0, 1.0),
    Range::closed("path.max_corner_deg", 0.0, 175.0),
    Range::above("path.min_radius_m", 0.0, 100.0),
    Range::above("path.arc_lateral_accel", 0.0, 100.0),
    Range::closed("path.curvature_curriculum", 0.0, 1.0),
    Range::closed("path.points", 1.0, 32.0),
    Range::above("path.point_spacing_s", 0.0, 10.0),
    Range::above("path.max_deviation_m", 0.0, 100.0),
    Range::closed("path.reward_progress", 0.0, 100.0),
    Range::closed("path.pace_tolerance", 1.0, 10.0),
    Range::closed("path.reward_deviation", 0.0, 100.0),
    Range::closed("path.reward_lag", 0.0, 100.0),
    Range::above("path.time_slack", 1.0, 100.0),
];

impl PathConfig {
    /// The keys whose pairs must be ordered (ranges are checked with `[task]`'s).
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (key, [low, high]) in [
            ("task.path.length_m", self.length_m),
            ("task.path.walk_speed", self.walk_speed),
            ("task.path.run_speed", self.run_speed),
        ] {
            require(low <= high, key, || {
                format!("must be [min, max] with min <= max, got [{low}, {high}]")
            })?;
        }
        Ok(())
    }
}
