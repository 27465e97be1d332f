//! A task played live, one control step at a time, with goals set from outside (`mmrl serve`):
//! the character never resets. It walks to each goal it is given and stands there until the
//! next one comes (a goal reached is cleared from the state, and stays where it stands). The policy or the scripted controller writes each step's query, and either
//! can take over at any step.
//!
//! A collision is counted, and the simulation carries on: the character goes on from where it
//! stands, the boxes keep moving (a box that stays against the character counts once), and
//! the goal stays set.
//!
//! ```no_run
//! # use mmrl::tasks::{live::*, task_env::TaskEnv};
//! # fn demo(env: TaskEnv, scripted: mmrl::tasks::scripted::ScriptedConfig) {
//! let mut sim = LiveSim::new(env, None, scripted, 1);
//! sim.set_goal(3.0, 4.0).unwrap();
//! let mut frames = Vec::new();
//! while sim.state().goals_reached == 0 {
//!     frames.clear();
//!     sim.step(&mut frames); // the frames of one control step (0.2 s)
//! }
//! # }
//! ```

use crate::motion::features::{POSE_DIM, TRAJECTORY_DIM};
use crate::motion::matching::FrameEvent;
use crate::motion::pose::PoseTracker;
use crate::rl::env::{Env, EpisodeInfo};
use crate::tasks::obstacles::path_field::PathField;
use crate::tasks::obstacles::{ground, PATH_CELL_M};
use crate::tasks::path::shapes::given_path;
use crate::tasks::path::PathEnv;
use crate::tasks::scripted::{ScriptedConfig, Sight};
use crate::tasks::task_env::TaskEnv;
use crate::tasks::{check_coordinates, MAX_COORDINATE_M};
use glam::{Quat, Vec2, Vec3};
use serde::Serialize;
use std::sync::mpsc;

/// The path task: a goal set before any path is a straight path walked at this speed (m/s).
pub const DEFAULT_PATH_SPEED: f32 = 1.3;

/// The goal task's live area, in goal ranges around the start: room to walk far beyond
/// where training put goals, and a bound on what a click can ask.
pub const GOAL_AREA_RANGES: f32 = 5.0;

/// What writes the query.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Controller {
    Policy,
    Scripted,
}

/// A policy: the deterministic action for a raw observation, in the state of the task (which
/// a look-ahead choice among a mixture's proposals judges them in; see [`super::play`]).
pub type PolicyFn = Box<dyn FnMut(&mut TaskEnv, &[f32], &mut [f32]) + Send>;

/// One frame as shown: the root on the ground, its yaw, every joint's world position.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LiveFrame {
    pub time_s: f64,
    pub root: [f32; 2],
    pub root_yaw: f32,
    pub database_frame: usize,
    pub positions: Vec<[f32; 3]>,
}

/// What `GET /api/state` reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LiveState {
    pub root: [f32; 2],
    pub goal: Option<[f32; 2]>,
    pub goals_reached: u64,
    pub collisions: u64,
    pub controller: Controller,
    pub time_s: f64,
    /// The clip playing.
    pub clip: String,
    /// Ground speed over the last step (m/s).
    pub speed_m_per_s: f32,
    /// The path task: the path followed now (or the last one), and how it goes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path: Option<LivePath>,
}

/// How the path task's live character follows its path (`GET /api/state`'s `path`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LivePath {
    /// Counts the paths set: a page fetches the points (`GET /api/path`) when it changes.
    pub version: u64,
    /// A path (or a goal, a straight path) was set since the start or the last reset.
    pub set: bool,
    /// Still following it (false once it is done).
    pub following: bool,
    /// Target speed (m/s) and length (m).
    pub speed_m_per_s: f32,
    pub length_m: f32,
    /// The share of its length behind the character's projection on it.
    pub done_share: f32,
    /// Distance from the path now, and its mean and largest since the path was set (m, at
    /// every control step).
    pub deviation_m: f32,
    pub mean_deviation_m: f32,
    pub max_deviation_m: f32,
}

/// The path task's path as `GET /api/path` gives it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LivePathPoints {
    pub version: u64,
    pub speed_m_per_s: f32,
    /// Ground points `[x, z]`, 10 cm apart.
    pub points: Vec<[f32; 2]>,
}

/// What the controller asked for and what it got, for the page's overlays (world ground
/// points `[x, z]`).
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct Overlay {
    /// The last step's query: where it asked the root to be at the three future times, and
    /// which way to face there.
    pub query: [[f32; 2]; 3],
    pub query_facing: [[f32; 2]; 3],
    /// The same three points and facings of the database frame that answered it.
    pub matched: [[f32; 2]; 3],
    pub matched_facing: [[f32; 2]; 3],
    /// The obstacle task's sensor grid as the policy sees it.
    pub sensor: Option<SensorView>,
    /// With `task.route_points`: the way to the goal around the boxes the policy was shown
    /// (its first metres), from the character; empty without a route.
    pub route: Vec<[f32; 2]>,
}

/// The sensor grid on the ground: `cells` x `cells` over `size_m` around `center`, rows
/// along `forward`, columns to the left of it (`[forward.y, -forward.x]`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensorView {
    pub cells: usize,
    pub size_m: f32,
    pub center: [f32; 2],
    pub forward: [f32; 2],
    /// Row-major, 0 (free) to 1 (covered).
    pub values: Vec<f32>,
}

/// The goals and collisions of a character that never resets (a live one, or a game's):
/// a goal reached is cleared and the character stands there until the next.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LiveCounts {
    /// The goal walked to, if any.
    pub goal: Option<Vec2>,
    /// Where the character stands when it has no goal: the last one reached, or the start.
    pub resting: Vec2,
    pub goals_reached: u64,
    /// Boxes walked into, one per box touched.
    pub collisions: u64,
    /// A box touched the character at the last step.
    pub touching: bool,
}

impl LiveCounts {
    /// Counts how the task's episode ended (a goal, a box, time) and returns where the
    /// character aims from here: the goal, or where it rests.
    pub fn episode_ended(&mut self, info: &EpisodeInfo) -> Vec2 {
        if info.collision && !self.touching {
            self.collisions += 1;
        }
        self.touching = info.collision;
        if let (true, Some(goal)) = (info.success, self.goal) {
            self.goals_reached += 1;
            self.goal = None;
            self.resting = goal;
        }
        self.goal.unwrap_or(self.resting)
    }

    /// The path task's episode ended: done, the character stands at the end; too slow or
    /// astray, it goes on along the same path.
    pub fn path_episode_ended(&mut self, info: &EpisodeInfo, path: &mut PathEnv) {
        if info.success && path.following() {
            self.goals_reached += 1;
            self.goal = None;
            path.stop();
        } else {
            path.carry_on();
        }
    }
}

/// Around the character (m), the ground counts as free when goals are checked for a way to
/// them: it stands there, and may stand in a slot between boxes narrower than the path
/// grid's cells can show.
const CHARACTER_FREE_M: f32 = 0.75;

/// The task, its controllers and the live counters.
pub struct LiveSim {
    env: TaskEnv,
    policy: Option<PolicyFn>,
    scripted: ScriptedConfig,
    /// What the scripted controller plans on: the sensor (the baseline) unless set.
    sight: Sight,
    controller: Controller,
    seed: u64,
    /// Where the character started (the goal task's area is around it).
    start: Vec2,
    obs: Vec<f32>,
    action: Vec<f32>,
    frames: mpsc::Receiver<LiveFrame>,
    counts: LiveCounts,
    overlay: Overlay,
    time_s: f64,
    speed: f32,
    /// The path task: paths set so far, and the deviations since the last one (sum over
    /// steps, steps, largest).
    path_version: u64,
    path_deviation: (f32, u32, f32),
    /// A path or goal was set since the last reset.
    path_set: bool,
    /// The speed (m/s) of the last path set; a goal is a straight path at it.
    path_speed: f32,
}

impl LiveSim {
    /// Starts `env` from `seed` with no goal (the character stands where it starts). With
    /// `policy`, the policy drives; without, the scripted controller.
    pub fn new(
        mut env: TaskEnv,
        policy: Option<PolicyFn>,
        scripted: ScriptedConfig,
        seed: u64,
    ) -> Self {
        let (sender, frames) = mpsc::channel();
        let fps = env.goal_env().matcher.db.fps as f64;
        env.play_anywhere();
        let mut shown = 0u64;
        {
            let g = env.goal_env_mut();
            g.track_poses();
            g.output.as_mut().expect("poses are tracked").on_frame =
                Some(Box::new(move |event: &FrameEvent, pose: &PoseTracker| {
                    shown += 1;
                    let _ = sender.send(LiveFrame::new(shown as f64 / fps, event, pose));
                }));
        }
        let obs = vec![0f32; env.observation_spec().size()];
        let action = vec![0f32; env.action_size()];
        let controller = if policy.is_some() {
            Controller::Policy
        } else {
            Controller::Scripted
        };
        let mut sim = Self {
            env,
            policy,
            scripted,
            sight: Sight::Sensor,
            controller,
            seed,
            start: Vec2::ZERO,
            obs,
            action,
            frames,
            counts: LiveCounts::default(),
            overlay: Overlay::default(),
            time_s: 0.0,
            speed: 0.0,
            path_version: 0,
            path_deviation: (0.0, 0, 0.0),
            path_set: false,
            path_speed: DEFAULT_PATH_SPEED,
        };
        sim.reset();
        sim
    }

    /// Back to the start: a new start frame and boxes from the seed, no goal, counters zero.
    pub fn reset(&mut self) {
        self.env.reset(self.seed, &mut self.obs);
        while self.frames.try_recv().is_ok() {}
        self.counts = LiveCounts::default();
        self.time_s = 0.0;
        self.speed = 0.0;
        self.start = self.root();
        self.counts.resting = self.start;
        self.aim_at(self.start);
        // The path task: no path until one is drawn (not the reset's random one).
        if self.path_set {
            self.path_version += 1;
            self.path_set = false;
        }
        self.path_deviation = (0.0, 0, 0.0);
    }

    /// The task's database frame rate.
    pub fn fps(&self) -> f32 {
        self.env.goal_env().matcher.db.fps
    }

    pub fn env(&self) -> &TaskEnv {
        &self.env
    }

    /// Whether a policy was given (else only the scripted controller can drive).
    pub fn has_policy(&self) -> bool {
        self.policy.is_some()
    }

    /// Sets the goal (ground `x`, `z`, m, anywhere within [`MAX_COORDINATE_M`]); for the
    /// obstacle task not on a box nor walled off by them.
    pub fn set_goal(&mut self, x: f32, z: f32) -> Result<(), String> {
        check_coordinates("the goal", x, z)?;
        let goal = Vec2::new(x, z);
        // The path task: a goal is a straight path to it, at the speed of the last path set.
        if self.env.path_task().is_some() {
            let root = self.root();
            let points = [[root.x as f64, root.y as f64], [x as f64, z as f64]];
            return self.set_path(&points, self.path_speed as f64);
        }
        if let Some(e) = self.env.obstacles() {
            let c = &e.inner.config;
            if e.boxes
                .iter()
                .any(|b| b.distance(goal) < c.character_radius_m)
            {
                return Err(format!(
                    "the goal ({x}, {z}) is on a box: the character ({} m around its root) \
                     cannot stand there",
                    c.character_radius_m
                ));
            }
            let root = self.root();
            let mut paths = PathField::new(root, c.area_size / 2.0, PATH_CELL_M);
            paths.follow(root);
            paths.mark_blocked(&e.boxes, c.character_radius_m);
            paths.unblock_around(root, CHARACTER_FREE_M);
            paths.solve(goal, Some(root));
            if !paths.distance(root).is_finite() {
                return Err(format!(
                    "the goal ({x}, {z}) is walled off by the boxes as they stand: no way \
                     to it from the character"
                ));
            }
        }
        self.counts.goal = Some(goal);
        self.aim_at(goal);
        self.path_began();
        Ok(())
    }

    /// The path task: follows the path through `points` (ground `[x, z]`, m, within
    /// [`MAX_COORDINATE_M`]) at `speed` m/s from where the character stands (joined to it by
    /// a straight line when it starts elsewhere). The error says what is wrong with them.
    pub fn set_path(&mut self, points: &[[f64; 2]], speed: f64) -> Result<(), String> {
        let Some(env) = self.env.path_task_mut() else {
            return Err(
                "this task follows no path: serve a path-task checkpoint (e.g. \
                 checkpoints/pretrained/path) or --scripted --config path"
                    .into(),
            );
        };
        env.follow(given_path(points, speed, MAX_COORDINATE_M)?, &mut self.obs);
        self.path_speed = speed as f32;
        let end = env.path.way.point_at(env.path.way.length());
        self.counts.goal = Some(end);
        self.path_began();
        Ok(())
    }

    /// The path task's path now, for drawing.
    /// (No points before the first path or goal is set.)
    pub fn path_points(&self) -> Option<LivePathPoints> {
        let env = self.env.path_task()?;
        let points = if self.path_set {
            env.path.way.points().iter().map(|p| p.to_array()).collect()
        } else {
            Vec::new()
        };
        Some(LivePathPoints {
            version: self.path_version,
            speed_m_per_s: env.path.speed,
            points,
        })
    }

    fn path_began(&mut self) {
        self.path_version += 1;
        self.path_deviation = (0.0, 0, 0.0);
        self.path_set = true;
    }

    /// Who writes the query from the next step on; the policy only if there is one.
    pub fn set_controller(&mut self, controller: Controller) -> Result<(), String> {
        if controller == Controller::Policy && self.policy.is_none() {
            return Err("no policy is loaded: serve a checkpoint to drive with one".into());
        }
        self.controller = controller;
        Ok(())
    }

    /// What the scripted controller plans on from the next step on: the sensor (the
    /// baseline, the default), or every box (the planner that teaches the obstacle policy, a
    /// yardstick).
    pub fn set_scripted_sight(&mut self, sight: Sight) {
        self.sight = sight;
    }

    /// One control step; the frames it played are appended to `out`.
    pub fn step(&mut self, out: &mut Vec<LiveFrame>) {
        match (self.controller, self.policy.as_mut()) {
            _ if self.env.idle_query(&self.scripted, &mut self.action) => {}
            (Controller::Policy, Some(policy)) => {
                policy(&mut self.env, &self.obs, &mut self.action)
            }
            _ => self
                .env
                .scripted_query(&self.scripted, self.sight, &mut self.action),
        }
        let before = self.root();
        let (at, facing) = {
            let m = &self.env.goal_env().matcher;
            (m.root_position, m.root_rotation)
        };
        let step = self.env.step(&self.action, &mut self.obs);
        let start = out.len();
        out.extend(self.frames.try_iter());
        if let Some(first) = out.get(start) {
            self.overlay = self.overlay_of(at, facing, first.database_frame);
        }
        if let Some(last) = out[start..].last() {
            self.time_s = last.time_s;
        }
        let seconds = self.env.goal_env().step_seconds();
        self.speed = self.root().distance(before) / seconds;
        if let Some(p) = self.env.path_task().filter(|p| p.following()) {
            let (sum, n, max) = self.path_deviation;
            self.path_deviation = (sum + p.deviation, n + 1, max.max(p.deviation));
        }
        let Some(info) = step.episode else {
            self.counts.touching = false;
            return;
        };
        if let Some(p) = self.env.path_task_mut() {
            self.counts.path_episode_ended(&info, p);
            return;
        }
        // The episode ended (reached, timed out, or a box): the task goes on from here.
        let aim = self.counts.episode_ended(&info);
        self.aim_at(aim);
    }

    pub fn state(&self) -> LiveState {
        let g = self.env.goal_env();
        let frame = g.matcher.frame;
        LiveState {
            root: self.root().to_array(),
            goal: self.counts.goal.map(|g| g.to_array()),
            goals_reached: self.counts.goals_reached,
            collisions: self.counts.collisions,
            controller: self.controller,
            time_s: self.time_s,
            clip: g.matcher.db.clip(frame).name.clone(),
            speed_m_per_s: self.speed,
            path: self.env.path_task().map(|p| {
                let (sum, n, max) = self.path_deviation;
                LivePath {
                    version: self.path_version,
                    set: self.path_set,
                    following: p.following(),
                    speed_m_per_s: p.path.speed,
                    length_m: p.path.way.length(),
                    done_share: (p.along / p.path.way.length().max(1e-6)).min(1.0),
                    deviation_m: p.deviation,
                    mean_deviation_m: if n > 0 { sum / n as f32 } else { 0.0 },
                    max_deviation_m: max,
                }
            }),
        }
    }

    /// The overlays of the last step.
    pub fn overlay(&self) -> &Overlay {
        &self.overlay
    }

    /// The query of the step that started with the root at `at` facing `facing`, the
    /// trajectory of `matched` (the first frame it played), and the sensor now.
    fn overlay_of(&self, at: Vec3, facing: Quat, matched: usize) -> Overlay {
        let db = &self.env.goal_env().matcher.db;
        let mut query = [0f32; TRAJECTORY_DIM];
        query.copy_from_slice(&self.action[..TRAJECTORY_DIM]);
        db.normalization.denormalize_part(POSE_DIM, &mut query);
        let answer = &db.raw_features[matched][POSE_DIM..];
        let world = |x: f32, z: f32, point: bool| {
            let v = facing * Vec3::new(x, 0.0, z);
            let p = if point { at + v } else { v.normalize_or_zero() };
            [p.x, p.z]
        };
        let points = |t: &[f32]| std::array::from_fn(|k| world(t[2 * k], t[2 * k + 1], true));
        let facings = |t: &[f32]| std::array::from_fn(|k| world(t[6 + 2 * k], t[7 + 2 * k], false));
        let sensor = self.env.obstacles().map(|e| {
            let m = &e.inner.matcher;
            SensorView {
                cells: e.grid.cells,
                size_m: e.grid.size,
                center: ground(m.root_position).to_array(),
                forward: ground(m.root_rotation * Vec3::Z)
                    .normalize_or(Vec2::Y)
                    .to_array(),
                values: e.sensor().to_vec(),
            }
        });
        let route = self
            .env
            .obstacles()
            .filter(|e| e.inner.config.route_points > 0)
            .map_or(Vec::new(), |e| {
                e.route.points().iter().map(|p| p.to_array()).collect()
            });
        Overlay {
            query: points(&query),
            query_facing: facings(&query),
            matched: points(answer),
            matched_facing: facings(answer),
            sensor,
            route,
        }
    }

    /// Where goals may be set: the square (centre, half its side) of the obstacle task's
    /// boxes; for the path task, `task.area_size` around the origin (paths' points are
    /// checked there); for the goal task,
    /// [`GOAL_AREA_RANGES`] times its goal range around the start.
    pub fn area(&self) -> (Vec2, f32) {
        if let Some(p) = self.env.path_task() {
            return (Vec2::ZERO, p.half_area());
        }
        match self.env.obstacles() {
            Some(e) => (e.origin, e.inner.config.area_size / 2.0),
            None => (
                self.start,
                GOAL_AREA_RANGES * self.env.goal_env().config.goal_range_m,
            ),
        }
    }

    fn root(&self) -> Vec2 {
        ground(self.env.goal_env().matcher.root_position)
    }

    /// Points the task at `goal` without a reset, and into the observation.
    fn aim_at(&mut self, goal: Vec2) {
        self.env
            .aim_at(Vec3::new(goal.x, 0.0, goal.y), &mut self.obs);
    }
}

impl LiveFrame {
    fn new(time_s: f64, event: &FrameEvent, pose: &PoseTracker) -> Self {
        let facing = event.root_rotation * Vec3::Z;
        Self {
            time_s,
            root: ground(event.root_position).to_array(),
            root_yaw: facing.x.atan2(facing.z),
            database_frame: event.frame,
            positions: pose.world_positions.iter().map(|p| p.to_array()).collect(),
        }
    }
}
