//! The path task: follow a path on the ground at its target speed.
//!
//! Observation (33 by default): the 15 normalized current-pose features; then
//! `task.path.points` points of the path in the character's frame (x left, z forward; m), the
//! first at the character's projection on the path and each `point_spacing_s` seconds of the
//! target speed further; then the target speed (m/s), what is left of the path (m, at most
//! [`OBSERVED_REST_M`]) and how far behind the target speed's schedule it is (s, at most
//! [`OBSERVED_LAG_S`]). Action (12): the trajectory part of the motion-matching query.
//!
//! The character's place along the path is its projection, searched forward only and no
//! farther than it moved (so a figure-8's crossing or a corner cut is no shortcut). Reward:
//! progress at the target speed, minus the distance from the path, minus the jump penalty
//! (see [`PathConfig`]). The episode succeeds when the projection is within
//! `task.success_radius_m` of the end, fails farther than `max_deviation_m` from the path
//! (losing what the rest of the path would have paid), and is cut after `time_slack x length
//! / speed + 5 s`.

pub mod config;
pub mod controllers;
pub mod shapes;
pub mod stats;

pub use config::{PathConfig, RANGES};

use crate::motion::block_search::BlockSearch;
use crate::motion::database::Database;
use crate::motion::features::{POSE_DIM, TRAJECTORY_DIM};
use crate::motion::settings::MotionConfig;
use crate::rl::env::{Env, ObservationSpec, Step};
use crate::tasks::goal::{Ending, GoalEnv};
use crate::tasks::obstacles::ground;
use crate::tasks::route::{observe_ahead, Polyline};
use crate::tasks::TaskConfig;
use glam::{Quat, Vec2, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shapes::{random_path, GivenPath};
use stats::PathStats;
use std::sync::Arc;

/// What is left of the path is observed up to this many metres...
pub const OBSERVED_REST_M: f32 = 10.0;
/// ...and the lag behind the schedule up to this many seconds.
pub const OBSERVED_LAG_S: f32 = 5.0;
/// A random path's first direction is within this many degrees of the character's facing.
const START_SPREAD_DEG: f32 = 30.0;
/// Seconds an episode is given beyond `time_slack x length / speed`, to get going.
const START_ALLOWANCE_S: f32 = 5.0;
/// A path drawn farther than this (m) from the character is joined to it by a straight line.
const JOIN_M: f32 = 0.3;
/// The projection moves along the path at most this many times as far as the character
/// moved, plus [`PROJECTION_SLACK_M`]: a character that cuts a corner is measured from the
/// corner until, walking on, it is nearer the path's next leg; one that stands gains nothing.
pub const PROJECTION_REACH: f32 = 1.5;
pub const PROJECTION_SLACK_M: f32 = 0.5;

/// The path task around one motion-matching character.
pub struct PathEnv {
    /// The character; its goal is the path's end.
    pub inner: GoalEnv,
    pub config: PathConfig,
    /// The path followed now, resampled every [`shapes::SAMPLE_SPACING_M`].
    pub path: GivenPath,
    /// Arc length (m) of the character's projection on the path.
    pub along: f32,
    /// Distance (m) from the path at the last step.
    pub deviation: f32,
    /// Paths to play in turn instead of random ones (`--paths FILE`); each reset takes the next.
    given: Vec<GivenPath>,
    next_given: usize,
    /// Curvature curriculum: 0 gentle paths, 1 the config's limits.
    sharpness: f32,
    step_limit: u32,
    /// Per-frame deviations and overshoots, when recording ([`Self::record_stats`]).
    pub stats: Option<PathStats>,
    /// False once [`Self::stop`] was called (a live character with no path to follow), until
    /// the next path.
    following: bool,
    symmetric: bool,
}

impl PathEnv {
    pub fn new(
        db: Arc<Database>,
        search: Arc<BlockSearch>,
        motion: &MotionConfig,
        config: &TaskConfig,
    ) -> Self {
        let symmetric = db.clips.iter().any(|c| c.mirrored);
        let straight = shapes::given_path(&[[0.0, 0.0], [0.0, 1.0]], 1.0, f32::MAX)
            .expect("a straight metre is a path");
        Self {
            inner: GoalEnv::new(db, search, motion, config),
            config: config.path.clone(),
            path: straight,
            along: 0.0,
            deviation: 0.0,
            given: Vec::new(),
            next_given: 0,
            sharpness: 1.0,
            step_limit: config.max_steps,
            stats: None,
            following: true,
            symmetric,
        }
    }

    /// Plays `paths` in turn, one per episode, instead of random ones.
    pub fn play_given(&mut self, paths: Vec<GivenPath>) {
        self.given = paths;
        self.next_given = 0;
    }

    /// Measures every frame's deviation and the overshoot after corners from now on.
    pub fn record_stats(&mut self) {
        self.stats = Some(PathStats::default());
    }

    /// Half the side (m) of the square paths stay in.
    pub fn half_area(&self) -> f32 {
        0.5 * self.inner.config.area_size
    }

    fn state_size(&self) -> usize {
        POSE_DIM + 2 * self.config.points + 3
    }

    /// How far (s) the character is behind a point that left the start with it and moves
    /// along the path at the target speed (0 when ahead of it).
    pub fn lag_s(&self) -> f32 {
        let g = &self.inner;
        (g.steps as f32 * g.step_seconds() - self.along / self.path.speed).max(0.0)
    }

    /// Starts an episode on the next given path (the character at its start, facing along
    /// it), or on a random path from the origin within 30 degrees of a random facing.
    fn reset_episode(&mut self, rng: &mut impl Rng) {
        let db = &self.inner.matcher.db;
        let frame = db.searchable[rng.random_range(0..db.searchable.len())] as usize;
        let (path, start, yaw) = if self.given.is_empty() {
            let yaw = rng.random_range(-std::f32::consts::PI..std::f32::consts::PI);
            let spread = START_SPREAD_DEG.to_radians();
            let heading = yaw + rng.random_range(-spread..=spread);
            let half = self.half_area();
            let path = random_path(&self.config, Vec2::ZERO, heading, self.sharpness, half, rng);
            (path, Vec2::ZERO, yaw)
        } else {
            let path = self.given[self.next_given % self.given.len()].clone();
            self.next_given += 1;
            let start = path.way.point_at(0.0);
            let d = path.way.direction_at(0.0);
            (path, start, d.x.atan2(d.y))
        };
        self.inner.matcher.reset(
            frame,
            Vec3::new(start.x, 0.0, start.y),
            Quat::from_rotation_y(yaw),
        );
        self.begin(path);
        self.inner.begin_episode();
    }

    /// Follows `path` from the character's place on: the episode counters restart.
    fn begin(&mut self, path: GivenPath) {
        let end = path.way.point_at(path.way.length());
        self.inner.set_goal(Vec3::new(end.x, 0.0, end.y));
        let (along, deviation) = path.way.project_forward(self.root(), 0.0, 0.0);
        let seconds = self.config.time_slack * path.way.length() / path.speed + START_ALLOWANCE_S;
        let limit = (seconds / self.inner.step_seconds()).ceil() as u32;
        self.step_limit = limit.min(self.inner.config.max_steps);
        self.path = path;
        self.following = true;
        self.along = along;
        self.deviation = deviation;
        if let Some(stats) = &mut self.stats {
            stats.begin(&self.path);
        }
    }

    /// Follows `path` from where the character stands, without a reset (a path drawn live):
    /// a path that starts away from the character is joined to it by a straight line.
    pub fn follow(&mut self, path: GivenPath, obs: &mut [f32]) {
        let root = self.root();
        let path = if path.way.point_at(0.0).distance(root) > JOIN_M {
            let mut joined = Polyline::with_capacity(path.way.points().len() + 1);
            joined.push(root);
            for &p in path.way.points() {
                joined.push(p);
            }
            GivenPath {
                way: joined.resampled(shapes::SAMPLE_SPACING_M),
                ..path
            }
        } else {
            path
        };
        self.begin(path);
        self.observe(obs);
    }

    /// Whether there is a path to follow (see [`Self::stop`]).
    pub fn following(&self) -> bool {
        self.following
    }

    /// Leaves the path: the character has none to follow until the next (a live character
    /// that finished its path, whose controller should stand).
    pub fn stop(&mut self) {
        self.following = false;
    }

    /// Restarts the episode's counters on the same path, from where the character is along
    /// it (a live character that took too long or strayed goes on).
    pub fn carry_on(&mut self) {
        self.inner.restart_counters();
    }

    /// Goes on to the next path from where the character stands: the next given one (joined
    /// to the character), or a random one from its place and facing. False, and nothing
    /// changes, when every given path has been played.
    pub fn next_path(&mut self, rng: &mut impl Rng, obs: &mut [f32]) -> bool {
        let path = if self.given.is_empty() {
            let f = self.inner.matcher.root_rotation * Vec3::Z;
            let half = self.half_area();
            random_path(
                &self.config,
                self.root(),
                f.x.atan2(f.z),
                self.sharpness,
                half,
                rng,
            )
        } else if let Some(path) = self.given.get(self.next_given) {
            self.next_given += 1;
            path.clone()
        } else {
            return false;
        };
        self.follow(path, obs);
        true
    }

    /// The nearest point of the path up to `window` metres past the projection, however far
    /// the character moved (its arc length): where a hand-made controller, which keeps no
    /// account of progress, would look the path up.
    pub fn nearest_ahead(&self, window: f32) -> f32 {
        self.path
            .way
            .project_forward(self.root(), self.along, window)
            .0
    }

    fn root(&self) -> Vec2 {
        ground(self.inner.matcher.root_position)
    }

    /// Writes the observation ([`Self::state_size`] numbers).
    pub fn observe(&self, obs: &mut [f32]) {
        let m = &self.inner.matcher;
        obs[..POSE_DIM].copy_from_slice(m.pose_features());
        let points = &mut obs[POSE_DIM..POSE_DIM + 2 * self.config.points];
        let spacing = self.path.speed * self.config.point_spacing_s;
        let from = self.along - spacing;
        observe_ahead(
            &self.path.way,
            from,
            spacing,
            m.root_position,
            m.root_rotation,
            points,
        );
        let rest = (self.path.way.length() - self.along).min(OBSERVED_REST_M);
        let n = POSE_DIM + 2 * self.config.points;
        let lag = self.lag_s().min(OBSERVED_LAG_S);
        obs[n..n + 3].copy_from_slice(&[self.path.speed, rest, lag]);
    }

    /// Moves the projection on from where it was, no farther than the character moved (times
    /// [`PROJECTION_REACH`]), and returns how far it moved.
    fn advance(&mut self, moved: f32) -> f32 {
        let reach = PROJECTION_REACH * moved + PROJECTION_SLACK_M;
        let (along, deviation) = self
            .path
            .way
            .project_forward(self.root(), self.along, reach);
        let progress = along - self.along;
        self.along = along;
        self.deviation = deviation;
        progress
    }

    /// The reward and the episode's end after a step that moved the projection `progress` m.
    fn judge(&mut self, progress: f32) -> Step {
        let c = &self.config;
        let g = &self.inner;
        let wanted = self.path.speed * g.step_seconds();
        let pace = progress / wanted;
        // 1 from the target speed to `pace_tolerance` times it, less below and above.
        let pace_reward = pace.min(1.0) - (pace - c.pace_tolerance).max(0.0);
        let rest = self.path.way.length() - self.along;
        let success = rest < g.config.success_radius_m;
        let lost = self.deviation > c.max_deviation_m;
        let lag_s = self.lag_s();
        let mut reward = c.reward_progress * pace_reward
            - c.reward_deviation * self.deviation
            - c.reward_lag * lag_s
            - g.config.reward_jump_scale * g.last_pose_jump();
        if success {
            reward += g.config.reward_success;
        }
        if lost {
            // What the rest of the path would have paid at the target speed: straying never
            // pays, however much staying near the path costs.
            reward -= c.reward_progress * rest / wanted;
        }
        let ending = Ending {
            success,
            failure: lost,
            collision: false,
            step_limit: self.step_limit,
            final_distance: rest,
        };
        let step = self.inner.conclude(reward, ending);
        if let (Some(stats), Some(info)) = (&mut self.stats, &step.episode) {
            stats.end(&self.path, info);
        }
        step
    }
}

impl Env for PathEnv {
    fn observation_spec(&self) -> ObservationSpec {
        ObservationSpec {
            state: self.state_size(),
            grid: None,
            critic: 0,
        }
    }

    fn action_size(&self) -> usize {
        TRAJECTORY_DIM
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        self.reset_episode(&mut rng);
        self.observe(obs);
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step {
        let before = self.root();
        let (path, stats) = (&self.path, &mut self.stats);
        let along = self.along;
        self.inner.play_with(action, |event| {
            if let Some(stats) = stats.as_mut() {
                stats.frame(path, ground(event.root_position), along);
            }
        });
        let progress = self.advance(self.root().distance(before));
        let step = self.judge(progress);
        self.observe(obs);
        step
    }

    fn set_training_progress(&mut self, fraction: f32) {
        let over = self.config.curvature_curriculum;
        self.sharpness = if over > 0.0 {
            (fraction / over).min(1.0)
        } else {
            1.0
        };
    }

    /// Symmetric when the database holds every clip's mirror: the pose features and the query
    /// mirror as the database's features do, the path points' x changes sign.
    fn mirror(&self, obs: &mut [f32], action: &mut [f32]) -> bool {
        if !self.symmetric {
            return false;
        }
        let n = &self.inner.matcher.db.normalization;
        n.mirror_part(0, &mut obs[..POSE_DIM]);
        for xz in obs[POSE_DIM..POSE_DIM + 2 * self.config.points].chunks_exact_mut(2) {
            xz[0] = -xz[0];
        }
        n.mirror_part(POSE_DIM, action);
        true
    }
}
