//! What `mmrl eval` and `mmrl baseline` measure on the path task, frame by frame: the
//! distance from the path, the overshoot after corners, time against the path's length over
//! its speed; split by smooth paths and paths with corners.

use super::shapes::{corners, Corner, GivenPath};
use super::{PROJECTION_REACH, PROJECTION_SLACK_M};
use crate::rl::env::EpisodeInfo;
use glam::Vec2;
use serde::Serialize;

/// The overshoot after a corner is measured while the projection is within this many metres
/// past it.
pub const OVERSHOOT_ARC_M: f32 = 2.0;

/// One finished episode.
#[derive(Debug, Clone, PartialEq)]
struct Finished {
    /// The given path's name (empty for a random path).
    name: String,
    mean_deviation_m: f32,
    max_deviation_m: f32,
    cornered: bool,
    success: bool,
    /// Ended farther from the path than `max_deviation_m`.
    lost: bool,
    /// Time taken over length / target speed (successes only).
    time_ratio: Option<f32>,
    overshoots: Vec<f32>,
}

/// Collects deviations over episodes (see the module docs).
#[derive(Debug, Clone, Default)]
pub struct PathStats {
    along: f32,
    last_root: Option<Vec2>,
    corners: Vec<Corner>,
    /// Per corner of the path now: the largest distance outside the turn seen after it.
    overshoots: Vec<f32>,
    /// Every frame's deviation (m), of smooth paths and of paths with corners.
    smooth_frames: Vec<f32>,
    corner_frames: Vec<f32>,
    cornered: bool,
    /// This episode's frames: how many, the sum and the largest of their deviations.
    frames: usize,
    deviation_sum: f32,
    deviation_max: f32,
    finished: Vec<Finished>,
}

impl PathStats {
    /// A new path from its start.
    pub fn begin(&mut self, path: &GivenPath) {
        self.along = 0.0;
        self.last_root = None;
        self.corners = corners(&path.way);
        self.overshoots.clear();
        self.overshoots.resize(self.corners.len(), 0.0);
        self.cornered = path.cornered;
        (self.frames, self.deviation_sum, self.deviation_max) = (0, 0.0, 0.0);
    }

    /// A frame with the character's root at `root`; `step_along` is where the task's own
    /// projection stood at the step's start (the frame's is never behind it).
    pub fn frame(&mut self, path: &GivenPath, root: Vec2, step_along: f32) {
        let moved = self.last_root.map_or(0.0, |r| r.distance(root));
        self.last_root = Some(root);
        let from = self.along.max(step_along);
        // As the task's own projection moves per step.
        let reach = PROJECTION_REACH * moved + PROJECTION_SLACK_M;
        let (along, deviation) = path.way.project_forward(root, from, reach);
        self.along = along;
        let frames = if self.cornered {
            &mut self.corner_frames
        } else {
            &mut self.smooth_frames
        };
        frames.push(deviation);
        self.frames += 1;
        self.deviation_sum += deviation;
        self.deviation_max = self.deviation_max.max(deviation);
        let lateral = path
            .way
            .direction_at(along)
            .perp_dot(root - path.way.point_at(along));
        for (corner, worst) in self.corners.iter().zip(&mut self.overshoots) {
            if (corner.s..corner.s + OVERSHOOT_ARC_M).contains(&along) {
                *worst = worst.max(-corner.side * lateral);
            }
        }
    }

    /// The episode on `path` ended as `info` says.
    pub fn end(&mut self, path: &GivenPath, info: &EpisodeInfo) {
        let ideal = path.way.length() / path.speed;
        let random = matches!(path.name.as_str(), "smooth" | "corners");
        self.finished.push(Finished {
            name: if random {
                String::new()
            } else {
                path.name.clone()
            },
            mean_deviation_m: self.deviation_sum / self.frames.max(1) as f32,
            max_deviation_m: self.deviation_max,
            cornered: self.cornered,
            success: info.success,
            lost: !info.success && !info.timeout,
            time_ratio: info.success.then(|| info.time_s / ideal),
            overshoots: self.overshoots.clone(),
        });
    }

    /// The figures so far, by kind of path.
    pub fn summary(&self) -> PathSummary {
        let given = self.finished.iter().filter(|f| !f.name.is_empty());
        PathSummary {
            smooth: self.group(false, &self.smooth_frames),
            corners: self.group(true, &self.corner_frames),
            given: given
                .map(|f| GivenResult {
                    name: f.name.clone(),
                    success: f.success,
                    mean_deviation_m: f.mean_deviation_m,
                    max_deviation_m: f.max_deviation_m,
                    max_corner_overshoot_m: f.overshoots.iter().copied().fold(f32::NAN, f32::max),
                    time_ratio: f.time_ratio,
                })
                .collect(),
        }
    }

    fn group(&self, cornered: bool, frames: &[f32]) -> Option<PathGroup> {
        let episodes: Vec<&Finished> = self
            .finished
            .iter()
            .filter(|f| f.cornered == cornered)
            .collect();
        if episodes.is_empty() {
            return None;
        }
        let n = episodes.len() as f32;
        let rate = |f: fn(&Finished) -> bool| episodes.iter().filter(|e| f(e)).count() as f32 / n;
        let overshoots: Vec<f32> = episodes.iter().flat_map(|e| e.overshoots.clone()).collect();
        let ratios: Vec<f32> = episodes.iter().filter_map(|e| e.time_ratio).collect();
        let mut sorted = frames.to_vec();
        sorted.sort_by(f32::total_cmp);
        Some(PathGroup {
            episodes: episodes.len(),
            success_rate: rate(|e| e.success),
            lost_rate: rate(|e| e.lost),
            mean_deviation_m: mean(&sorted),
            p95_deviation_m: percentile(&sorted, 0.95),
            max_deviation_m: sorted.last().copied().unwrap_or(f32::NAN),
            corners: overshoots.len(),
            mean_corner_overshoot_m: mean(&overshoots),
            max_corner_overshoot_m: overshoots.iter().copied().fold(f32::NAN, f32::max),
            time_ratio: mean(&ratios),
        })
    }
}

/// [`PathStats`]' figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PathSummary {
    /// Paths of straights and arcs (absent when none was played).
    pub smooth: Option<PathGroup>,
    /// Paths with corners of more than 60 degrees.
    pub corners: Option<PathGroup>,
    /// Each given path (`--paths FILE`) on its own, in the order played.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub given: Vec<GivenResult>,
}

/// One given path's episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GivenResult {
    pub name: String,
    pub success: bool,
    pub mean_deviation_m: f32,
    pub max_deviation_m: f32,
    /// NaN (null) for a path without corners.
    pub max_corner_overshoot_m: f32,
    pub time_ratio: Option<f32>,
}

/// The figures of one kind of path.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PathGroup {
    pub episodes: usize,
    /// Completed paths.
    pub success_rate: f32,
    /// Episodes that ended farther from the path than `task.path.max_deviation_m`.
    pub lost_rate: f32,
    /// Distance (m) of the root from the path, over every frame played.
    pub mean_deviation_m: f32,
    pub p95_deviation_m: f32,
    pub max_deviation_m: f32,
    /// Corners (turns of more than 60 degrees within a metre) passed...
    pub corners: usize,
    /// ...and the farthest the root went outside the turn within 2 m after each (m).
    pub mean_corner_overshoot_m: f32,
    pub max_corner_overshoot_m: f32,
    /// Time to complete a path over its length / target speed (successes).
    pub time_ratio: f32,
}

/// Mean of `values`; NaN (null in JSON) for none.
fn mean(values: &[f32]) -> f32 {
    values.iter().sum::<f32>() / values.len() as f32
}

/// The `q` quantile of `sorted` (nearest rank); NaN for none.
fn percentile(sorted: &[f32], q: f32) -> f32 {
    if sorted.is_empty() {
        return f32::NAN;
    }
    let rank = (q * sorted.len() as f32).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tasks::path::shapes::given_path;

    #[test]
    fn overshoot_is_measured_outside_the_turn_after_the_corner() {
        // Up +z 4 m, then a right-angle turn towards +x: the outside is beyond z = 4.
        let path = given_path(&[[0.0, 0.0], [0.0, 4.0], [4.0, 4.0]], 1.0, 20.0).unwrap();
        let mut stats = PathStats::default();
        stats.begin(&path);
        for k in 0..=40 {
            stats.frame(&path, Vec2::new(0.0, k as f32 * 0.1), 0.0);
        }
        // Swinging wide: 0.3 m past the corner's line, then back onto it.
        for (x, z) in [(0.3, 4.3), (0.8, 4.3), (1.5, 4.1), (2.5, 4.0)] {
            stats.frame(&path, Vec2::new(x, z), 0.0);
        }
        let info = EpisodeInfo {
            success: true,
            time_s: 8.0,
            ..Default::default()
        };
        stats.end(&path, &info);
        let corners = stats.summary().corners.unwrap();
        assert_eq!(corners.corners, 1);
        assert!(
            (corners.max_corner_overshoot_m - 0.3).abs() < 0.02,
            "{corners:?}"
        );
        assert!((corners.time_ratio - 1.0).abs() < 1e-5);
        assert!(stats.summary().smooth.is_none());
        assert!((percentile(&[1.0, 2.0, 3.0, 4.0], 0.95) - 4.0).abs() < 1e-6);
    }
}
