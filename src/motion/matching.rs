//! The motion-matching controller: plays the database, searches at a fixed interval with a
//! query of the current pose features plus a trajectory supplied from outside, and integrates
//! root motion in world space.
//!
//! This is the training hot path: it touches only features and root motion. Full poses
//! (inertialized, forward kinematics) are built on demand by [`crate::motion::pose`] from the
//! [`FrameEvent`]s the controller reports.

use crate::motion::block_search::BlockSearch;
use crate::motion::database::Database;
use crate::motion::features::{pose_distance, Feature, FEATURE_DIM, POSE_DIM, TRAJECTORY_DIM};
use crate::motion::search::squared_distance;
use crate::motion::settings::MotionConfig;
use crate::motion::spring::shortest;
use glam::{Quat, Vec3};
use std::sync::Arc;

/// What happened on one played frame, for whoever builds full poses or metrics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameEvent {
    /// Database frame shown now.
    pub frame: usize,
    /// Set when playback jumped here from that frame instead of advancing.
    pub jumped_from: Option<usize>,
    /// World transform of the character's root.
    pub root_position: Vec3,
    pub root_rotation: Quat,
}

/// Counts of one [`Matcher::step`].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepReport {
    pub searches: u32,
    pub jumps: u32,
    /// Sum over the jumps of the squared distance between the pose features (normalized) of
    /// the frame left and the frame jumped to: how far the blend has to carry the pose.
    pub pose_jump: f32,
}

/// Plays a database under motion-matching control.
#[derive(Clone)]
pub struct Matcher {
    pub db: Arc<Database>,
    search: Arc<BlockSearch>,
    /// Current database frame.
    pub frame: usize,
    pub root_position: Vec3,
    pub root_rotation: Quat,
    /// Frames between searches.
    pub step_frames: usize,
    same_frame_window: usize,
    jump_cost_bias: f32,
}

impl Matcher {
    pub fn new(db: Arc<Database>, search: Arc<BlockSearch>, config: &MotionConfig) -> Self {
        let step_frames = ((config.step_seconds * db.fps).round() as usize).max(1);
        Self {
            db,
            search,
            frame: 0,
            root_position: Vec3::ZERO,
            root_rotation: Quat::IDENTITY,
            step_frames,
            same_frame_window: config.same_frame_window,
            jump_cost_bias: config.jump_cost_bias,
        }
    }

    /// Puts the character at database `frame`, its root at `position` facing `rotation`.
    pub fn reset(&mut self, frame: usize, position: Vec3, rotation: Quat) {
        self.frame = frame;
        self.root_position = position;
        self.root_rotation = rotation;
    }

    /// Normalized current-pose features (feet and hips) of the current frame.
    pub fn pose_features(&self) -> &[f32] {
        &self.db.features[self.frame][..POSE_DIM]
    }

    /// World velocity of the root at the current frame (m/s).
    pub fn root_velocity(&self) -> Vec3 {
        let (delta, _) = self.db.root_delta(self.frame);
        self.root_rotation * delta * self.db.fps
    }

    /// Seconds of one control step (`step_frames` frames).
    pub fn step_seconds(&self) -> f32 {
        self.step_frames as f32 / self.db.fps
    }

    /// Yaw rate of the root at the current frame (rad/s, positive = turning left, towards +X).
    pub fn root_yaw_rate(&self) -> f32 {
        let (_, turn) = self.db.root_delta(self.frame);
        let (axis, angle) = shortest(turn).to_axis_angle();
        axis.y.signum() * angle * self.db.fps
    }

    /// The query for the current frame with `trajectory` (normalized feature units).
    pub fn query(&self, trajectory: &[f32]) -> Feature {
        let mut q = [0f32; FEATURE_DIM];
        q[..POSE_DIM].copy_from_slice(self.pose_features());
        q[POSE_DIM..].copy_from_slice(&trajectory[..TRAJECTORY_DIM]);
        q
    }

    /// The frame a search with `trajectory` would jump to, or `None` when the best frame is
    /// (near) the current one and playback carries on. `forced` searches even when carrying on
    /// would do (at a clip's end).
    pub fn best_jump(&self, trajectory: &[f32], forced: bool) -> Option<usize> {
        let query = self.query(trajectory);
        let best = if forced {
            self.search.nearest(&query)
        } else {
            // Only a frame that beats carrying on from the current one is worth a jump.
            let current = squared_distance(&query, &self.db.features[self.frame]);
            self.search
                .nearest_within(&query, current - self.jump_cost_bias)?
        };
        let clip = self.db.clip_of[self.frame];
        let near = self.db.clip_of[best.frame] == clip
            && best.frame.abs_diff(self.frame) <= self.same_frame_window;
        (!near).then_some(best.frame)
    }

    /// Searches with `trajectory` and jumps if the best frame is not (near) the current one.
    /// Returns where it jumped from.
    fn search_and_jump(&mut self, trajectory: &[f32], forced: bool) -> Option<usize> {
        let to = self.best_jump(trajectory, forced)?;
        let from = self.frame;
        self.frame = to;
        Some(from)
    }

    /// One control interval: search with `trajectory`, then play `step_frames` frames,
    /// reporting each to `on_frame`. A search is forced when playback reaches a clip's end.
    pub fn step(
        &mut self,
        trajectory: &[f32],
        mut on_frame: impl FnMut(&FrameEvent),
    ) -> StepReport {
        let mut report = StepReport {
            searches: 1,
            jumps: 0,
            pose_jump: 0.0,
        };
        let mut jumped_from = self.search_and_jump(trajectory, false);
        for _ in 0..self.step_frames {
            if jumped_from.is_none() && self.frame + 1 >= self.db.clip(self.frame).end {
                report.searches += 1;
                jumped_from = self.search_and_jump(trajectory, true);
            }
            // The root moves as the frame being left moves it; then the next frame shows.
            let leaving = match jumped_from {
                Some(from) => {
                    report.jumps += 1;
                    report.pose_jump +=
                        pose_distance(&self.db.features[from], &self.db.features[self.frame]);
                    from
                }
                None => {
                    self.frame += 1;
                    self.frame - 1
                }
            };
            let (delta, turn) = self.db.root_delta(leaving);
            self.root_position += self.root_rotation * delta;
            self.root_rotation = (self.root_rotation * turn).normalize();
            on_frame(&FrameEvent {
                frame: self.frame,
                jumped_from,
                root_position: self.root_position,
                root_rotation: self.root_rotation,
            });
            jumped_from = None;
        }
        report
    }
}
