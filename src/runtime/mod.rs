//! The runtime: a bundle ([`crate::export::bundle`]) played the way a game drives its
//! character. Without the `train` feature it is the whole library the C API (`capi/`) links:
//! no burn, no server.
//!
//! The game places the character, sets goals or paths, hands it its obstacles, and steps it
//! by its own frame time; the runtime queries the policy every control step (0.2 s) and
//! plays the motion at the database's frame rate in between. [`Character::pose`] changes at
//! that rate (30 fps); [`Character::interpolated_pose`] blends the last two frames shown, so
//! a game that renders faster sees the character move every frame, one motion frame behind.
//!
//! ```no_run
//! use mmrl::runtime::Character;
//! let mut character = Character::load("bundle".as_ref()).unwrap();
//! character.reset(0.0, 0.0, 0.0, None).unwrap();
//! character.set_goal(3.0, 4.0).unwrap();
//! while character.state().goals_reached == 0 {
//!     character.step(1.0 / 60.0).unwrap();
//! }
//! let pose = character.pose(); // root transform and every joint's local rotation
//! # let _ = pose;
//! ```

mod frames;

pub use frames::PoseFrame;

use crate::export::bundle::{Bundle, Manifest};
use crate::motion::block_search::BlockSearch;
use crate::motion::skeleton::Skeleton;
use crate::rl::env::Env;
use crate::tasks::live::LiveCounts;
/// How the boxes handed to [`Character::set_boxes`] move until the next call
/// ([`BoxMotion::Straight`] unless [`Character::set_box_motion`] says otherwise).
pub use crate::tasks::obstacles::boxes::BoxMotion;
use crate::tasks::obstacles::boxes::MovingBox;
use crate::tasks::obstacles::ground;
use crate::tasks::path::shapes::given_path;
use crate::tasks::play::ProposalChooser;
use crate::tasks::scripted::ScriptedConfig;
use crate::tasks::task_env::TaskEnv;
use frames::FrameBuffer;
use glam::{DVec2, Quat, Vec2, Vec3};
use std::path::Path;
use std::sync::{Arc, Mutex};

/// The longest step one call may ask for (s): a game paused for longer resets.
pub const MAX_DT_S: f32 = 1.0;

use crate::tasks::check_coordinates;
/// The largest ground coordinate (m, either axis) of a reset, goal, path point or box. The
/// character is played in a frame centred where it was last reset, so its motion is the same
/// anywhere within it.
pub use crate::tasks::MAX_COORDINATE_M;

/// The path task: a goal set before any path is a straight path walked at this speed (m/s).
pub const DEFAULT_PATH_SPEED: f32 = crate::tasks::live::DEFAULT_PATH_SPEED;

/// What the game can read of the character besides its pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CharacterState {
    /// Seconds played since the last reset.
    pub time_s: f64,
    /// The root on the ground (x, z) and its heading (radians about +Y, 0 facing +Z).
    pub root: [f32; 2],
    pub heading: f32,
    /// The goal walked to, if any: cleared with the frame shown that reaches it (the last
    /// frame of the control step the task judged it reached).
    pub goal: Option<[f32; 2]>,
    pub goals_reached: u64,
    /// Boxes touched (one per contact; the character carries on).
    pub collisions: u64,
    /// The database frame shown.
    pub database_frame: usize,
}

/// A character played from a bundle.
pub struct Character {
    /// The task, played in a frame whose origin is `anchor`: where the character was reset.
    env: TaskEnv,
    anchor: DVec2,
    /// The boxes last handed over, in the task's frame.
    local_boxes: Vec<MovingBox>,
    /// The level's still boxes (task frame), and which of them the task sees: those near
    /// where the character stood when they were last gathered.
    level: Level,
    bundle_policy: crate::policy::net::PolicyNet,
    manifest: Manifest,
    obs: Vec<f32>,
    action: Vec<f32>,
    played: Arc<Mutex<FrameBuffer>>,
    /// Frames of the last control step already shown.
    shown: usize,
    pose: PoseFrame,
    /// The frame shown before `pose`, and the blend of the two the game last asked for.
    previous_pose: PoseFrame,
    interpolated: PoseFrame,
    frame_s: f64,
    time_s: f64,
    /// When the next frame is due (s).
    next_frame_s: f64,
    counts: LiveCounts,
    /// `counts` as of the frame shown: a step's goal or collision shows with its last frame,
    /// the one the task judged.
    shown_counts: LiveCounts,
    /// The path task: how a character with no path to follow stands, and the speed a goal
    /// is walked at (the last path's).
    scripted: ScriptedConfig,
    path_speed: f32,
    /// Which of the policy's proposals [`Self::step`] plays (`[play]` of the bundle's config).
    chooser: ProposalChooser,
}

/// A bundle loaded once for any number of characters: they share its motion database and
/// search, and each keeps its own copy of the small policy. Immutable, so characters of one
/// bundle may each run on a thread of their own.
///
/// ```no_run
/// use mmrl::runtime::{Character, SharedBundle};
/// let bundle = SharedBundle::load("bundle".as_ref()).unwrap();
/// let crowd: Vec<Character> = (0..50)
///     .map(|_| Character::from_shared(&bundle).unwrap())
///     .collect();
/// # let _ = crowd;
/// ```
#[derive(Clone)]
pub struct SharedBundle {
    manifest: Manifest,
    experiment: crate::config::Experiment,
    database: Arc<crate::motion::database::Database>,
    search: Arc<BlockSearch>,
    policy: crate::policy::net::PolicyNet,
}

impl SharedBundle {
    /// Loads and checks the bundle in `dir` (see [`Bundle::load`]) and builds its search.
    pub fn load(dir: &Path) -> Result<SharedBundle, String> {
        Ok(Self::new(Bundle::load(dir)?))
    }

    pub fn new(bundle: Bundle) -> SharedBundle {
        let Bundle {
            manifest,
            mut experiment,
            database,
            policy,
        } = bundle;
        let task = &mut experiment.task;
        // The way around the boxes only served the reward and the critic, which a game
        // needs neither of; a policy that sees the route keeps it.
        if task.route_points == 0 {
            task.path_progress = false;
            task.critic_inputs = false;
        }
        // Nor the jump penalty, whose unit costs a pass over the database to measure.
        task.reward_jump_scale = 0.0;
        // The shown pose keeps each foot under the highest the clips lift it: measured here
        // on load, not on a character's first frame.
        database.envelope();
        let database = Arc::new(database);
        let search = Arc::new(BlockSearch::new(&database));
        SharedBundle {
            manifest,
            experiment,
            database,
            search,
            policy,
        }
    }

    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }
}

impl Character {
    /// Loads the bundle in `dir` (see [`Bundle::load`]) and places the character at the
    /// origin facing +Z. Many characters of one bundle share it through [`SharedBundle`].
    pub fn load(dir: &Path) -> Result<Character, String> {
        Self::new(Bundle::load(dir)?)
    }

    pub fn new(bundle: Bundle) -> Result<Character, String> {
        Self::from_shared(&SharedBundle::new(bundle))
    }

    /// A character of a loaded bundle, at the origin facing +Z.
    pub fn from_shared(bundle: &SharedBundle) -> Result<Character, String> {
        let experiment = &bundle.experiment;
        let policy = bundle.policy.clone();
        let policy_components = policy.components();
        let db = bundle.database.clone();
        let mut env = TaskEnv::new(
            db.clone(),
            bundle.search.clone(),
            &experiment.motion,
            &experiment.task,
        );
        let size = env.observation_spec().size();
        if size < policy.observation_size() {
            return Err(format!(
                "the task writes {size} numbers, the policy reads {}",
                policy.observation_size()
            ));
        }
        let played = Arc::new(Mutex::new(FrameBuffer::new(
            env.goal_env().matcher.step_frames,
            db.joint_count(),
        )));
        if let Some(obstacles) = env.obstacles_mut() {
            obstacles.box_motion = BoxMotion::Straight;
        }
        env.play_anywhere();
        let sink = played.clone();
        let g = env.goal_env_mut();
        g.track_poses();
        g.output.as_mut().expect("poses are tracked").on_frame =
            Some(Box::new(move |event, pose| {
                if let Ok(mut frames) = sink.lock() {
                    frames.push(event, pose);
                }
            }));
        let action = vec![0.0; env.action_size()];
        let mut character = Character {
            frame_s: 1.0 / db.fps as f64,
            pose: PoseFrame::new(db.joint_count()),
            previous_pose: PoseFrame::new(db.joint_count()),
            interpolated: PoseFrame::new(db.joint_count()),
            env,
            anchor: DVec2::ZERO,
            local_boxes: Vec::new(),
            level: Level::default(),
            bundle_policy: policy,
            manifest: bundle.manifest.clone(),
            obs: vec![0.0; size],
            action,
            played,
            shown: 0,
            time_s: 0.0,
            next_frame_s: 0.0,
            counts: LiveCounts::default(),
            shown_counts: LiveCounts::default(),
            scripted: experiment.scripted,
            path_speed: DEFAULT_PATH_SPEED,
            chooser: ProposalChooser::new(
                &experiment.play,
                &experiment.scripted,
                policy_components,
            ),
        };
        character.reset(0.0, 0.0, 0.0, None)?;
        Ok(character)
    }

    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    pub fn skeleton(&self) -> &Skeleton {
        &self.env.goal_env().matcher.db.skeleton
    }

    /// The frame a reset starts from unless told: the searchable frame whose root moves
    /// least (a stand, where the data has one).
    pub fn calmest_frame(&self) -> usize {
        let db = &self.env.goal_env().matcher.db;
        let speed = |f: usize| db.root_offset(f, 1).length();
        db.searchable
            .iter()
            .map(|&f| f as usize)
            .min_by(|&a, &b| speed(a).total_cmp(&speed(b)))
            .unwrap_or(0)
    }

    /// Puts the character at ground `(x, z)` facing `heading` (radians about +Y, 0 facing
    /// +Z) in database `frame` ([`Self::calmest_frame`] if `None`), with no goal and no boxes:
    /// it stands there until given a goal.
    pub fn reset(
        &mut self,
        x: f32,
        z: f32,
        heading: f32,
        frame: Option<usize>,
    ) -> Result<(), String> {
        if !heading.is_finite() {
            return Err(format!("reset: heading must be finite, got {heading}"));
        }
        check_coordinates("reset", x, z)?;
        let frames = self.env.goal_env().matcher.db.frame_count();
        let frame = match frame {
            Some(f) if f >= frames => {
                return Err(format!(
                    "reset: frame {f} is beyond the database's {frames} frames"
                ))
            }
            Some(f) => f,
            None => self.calmest_frame(),
        };
        self.env.reset(0, &mut self.obs);
        self.anchor = DVec2::new(x as f64, z as f64);
        self.level.move_anchor(self.anchor);
        let rotation = Quat::from_rotation_y(heading);
        self.env.goal_env_mut().place(frame, Vec3::ZERO, rotation);
        if let Some(obstacles) = self.env.obstacles_mut() {
            obstacles.origin = Vec2::ZERO;
        }
        self.local_boxes.clear();
        self.hand_over_boxes(true);
        self.counts = LiveCounts::default();
        self.shown_counts = self.counts;
        self.env.aim_at(Vec3::ZERO, &mut self.obs);
        self.time_s = 0.0;
        self.next_frame_s = self.frame_s;
        self.played
            .lock()
            .map_err(|_| "the frame buffer is poisoned")?
            .clear();
        self.shown = 0;
        let db = self.env.goal_env().matcher.db.clone();
        let position = Vec3::new(x, 0.0, z);
        self.pose.set_from_database(&db, frame, position, rotation);
        self.previous_pose.copy_from(&self.pose);
        Ok(())
    }

    /// Walks to ground `(x, z)` from wherever the character is (m, anywhere within
    /// [`MAX_COORDINATE_M`]); for the path task it is a straight path at the last path's
    /// speed. A goal farther than any of training is walked towards as to the farthest of
    /// them (and, where the policy sees a route, along the way around the boxes).
    pub fn set_goal(&mut self, x: f32, z: f32) -> Result<(), String> {
        check_coordinates("set_goal", x, z)?;
        let goal = self.local(x, z);
        if self.env.path_task().is_some() {
            let root = ground(self.env.goal_env().matcher.root_position);
            let points = [
                [root.x as f64, root.y as f64],
                [goal.x as f64, goal.y as f64],
            ];
            return self
                .follow_path(&points, self.path_speed)
                .map_err(|why| format!("set_goal: the straight path to it {why}"));
        }
        self.counts.goal = Some(goal);
        self.shown_counts.goal = self.counts.goal;
        self.env
            .aim_at(Vec3::new(goal.x, 0.0, goal.y), &mut self.obs);
        Ok(())
    }

    /// A world ground point in the frame the task is played in.
    fn local(&self, x: f32, z: f32) -> Vec2 {
        (DVec2::new(x as f64, z as f64) - self.anchor).as_vec2()
    }

    /// A ground point of the task's frame in the world.
    fn world(&self, p: Vec2) -> Vec2 {
        (p.as_dvec2() + self.anchor).as_vec2()
    }

    /// The path task: follows the path through `points` (ground `[x, z]`, m) at `speed` m/s
    /// (0 to 10) from where the character stands, joined to it by a straight line when it
    /// starts elsewhere. Reaching its end counts as a goal; the character then stands there.
    pub fn set_path(&mut self, points: &[[f32; 2]], speed: f32) -> Result<(), String> {
        if self.env.path_task().is_none() {
            return Err(format!(
                "set_path: this bundle's task ({}) follows no path",
                self.manifest.task
            ));
        }
        for (k, p) in points.iter().enumerate() {
            check_coordinates(&format!("set_path: point {k}"), p[0], p[1])?;
        }
        let (ax, az) = (self.anchor.x, self.anchor.y);
        let points: Vec<[f64; 2]> = points
            .iter()
            .map(|p| [p[0] as f64 - ax, p[1] as f64 - az])
            .collect();
        self.follow_path(&points, speed)
            .map_err(|why| format!("set_path: the path {why}"))
    }

    /// Follows the path through `points` at `speed` (the path task's); the error says what
    /// is wrong with the path.
    fn follow_path(&mut self, points: &[[f64; 2]], speed: f32) -> Result<(), String> {
        let path = given_path(points, speed as f64, f32::MAX)?;
        let end = path.way.point_at(path.way.length());
        let env = self
            .env
            .path_task_mut()
            .ok_or("this task follows no path")?;
        env.follow(path, &mut self.obs);
        self.path_speed = speed;
        self.counts.goal = Some(end);
        self.shown_counts.goal = self.counts.goal;
        Ok(())
    }

    /// Stops walking: the character stands where it is.
    pub fn clear_goal(&mut self) {
        self.counts.goal = None;
        self.shown_counts.goal = None;
        self.counts.resting = ground(self.env.goal_env().matcher.root_position);
        let at = Vec3::new(self.counts.resting.x, 0.0, self.counts.resting.y);
        self.env.aim_at(at, &mut self.obs);
    }

    /// The obstacle task: how boxes move between calls of [`Self::set_boxes`]
    /// ([`BoxMotion::Straight`] unless set). [`BoxMotion::AsTrained`] bounces every box the
    /// task sees off the training square's edge, the level's still boxes too (those outside
    /// it are moved onto it): it replays training's episodes, not a game's level.
    pub fn set_box_motion(&mut self, motion: BoxMotion) {
        if let Some(obstacles) = self.env.obstacles_mut() {
            obstacles.box_motion = motion;
        }
    }

    /// The obstacle task: replaces the boxes the character sees and collides with (world
    /// frame). They move on in straight lines at their velocities until the next call (see
    /// [`Self::set_box_motion`]).
    pub fn set_boxes(&mut self, boxes: &[MovingBox]) -> Result<(), String> {
        if self.env.obstacles().is_none() {
            return Err(format!(
                "set_boxes: this bundle's task ({}) has no obstacles",
                self.manifest.task
            ));
        }
        let mut local = std::mem::take(&mut self.local_boxes);
        let filled = self.to_local("set_boxes", boxes, &mut local);
        self.local_boxes = local;
        filled?;
        // The first boxes since a reset plan the route at once; later ones move within it.
        let first = !std::mem::replace(&mut self.level.handed_since_reset, true);
        self.hand_over_boxes(first);
        Ok(())
    }

    /// The obstacle task: the level's still boxes (walls, crates, buildings; world frame,
    /// velocity 0), handed over once. The character sees and collides with those near it
    /// beside the moving ones of [`Self::set_boxes`], so a step costs what the boxes near it
    /// cost, however large the level. Replaces the previous level; kept across resets.
    pub fn set_static_boxes(&mut self, boxes: &[MovingBox]) -> Result<(), String> {
        if self.env.obstacles().is_none() {
            return Err(format!(
                "set_static_boxes: this bundle's task ({}) has no obstacles",
                self.manifest.task
            ));
        }
        if let Some(i) = boxes.iter().position(|b| b.velocity != Vec2::ZERO) {
            return Err(format!(
                "set_static_boxes: box {i} moves (velocity {}, {}): moving boxes go to set_boxes",
                boxes[i].velocity.x, boxes[i].velocity.y
            ));
        }
        let mut still = std::mem::take(&mut self.level.boxes);
        let filled = self.to_local("set_static_boxes", boxes, &mut still);
        self.level.boxes = still;
        filled?;
        self.level.world.clear();
        self.level.world.extend_from_slice(boxes);
        self.level.stale = true;
        self.hand_over_boxes(true);
        Ok(())
    }

    /// Checks `boxes` (world frame) and writes them into `out` in the task's frame.
    fn to_local(
        &self,
        what: &str,
        boxes: &[MovingBox],
        out: &mut Vec<MovingBox>,
    ) -> Result<(), String> {
        out.clear();
        for (i, b) in boxes.iter().enumerate() {
            let numbers = [b.center, b.axis, b.half_extents, b.velocity];
            if !numbers.iter().all(|v| v.is_finite()) || b.half_extents.min_element() < 0.0 {
                out.clear();
                return Err(format!(
                    "{what}: box {i} has a number that is not finite, or a negative size"
                ));
            }
            if let Err(why) = check_coordinates(&format!("{what}: box {i}"), b.center.x, b.center.y)
            {
                out.clear();
                return Err(why);
            }
            let center = (b.center.as_dvec2() - self.anchor).as_vec2();
            out.push(MovingBox { center, ..*b });
        }
        Ok(())
    }

    /// Gives the task the moving boxes and the level's near the character, and observes them;
    /// the route takes them in now if `replan` (or the level is new), else when it is next
    /// planned.
    fn hand_over_boxes(&mut self, replan: bool) {
        let at = ground(self.env.goal_env().matcher.root_position);
        let Some(obstacles) = self.env.obstacles_mut() else {
            return;
        };
        let level = &mut self.level;
        let replan = replan || level.stale;
        level.gather_if_moved(at, &obstacles.inner.config);
        level.handed.clear();
        level.handed.extend_from_slice(&self.local_boxes);
        level.handed.extend_from_slice(&level.near);
        level.moving = self.local_boxes.len();
        if replan {
            obstacles.set_boxes(&level.handed, &mut self.obs);
        } else {
            obstacles.move_boxes(&level.handed, &mut self.obs);
        }
    }

    /// Advances the game's clock by `dt` seconds (0 to [`MAX_DT_S`]): the frames that fall
    /// in it are played, with a policy query at the start of every control step.
    pub fn step(&mut self, dt: f32) -> Result<(), String> {
        if !(dt.is_finite() && (0.0..=MAX_DT_S).contains(&dt)) {
            return Err(format!(
                "step: dt must be between 0 and {MAX_DT_S} s, got {dt}"
            ));
        }
        self.time_s += dt as f64;
        // A microsecond of slack: a game stepping at the frame rate (1/30 in f32) is not a
        // frame late for rounding.
        while self.next_frame_s <= self.time_s + 1e-6 {
            if self.shown == self.played_len() {
                if !self.env.idle_query(&self.scripted, &mut self.action) {
                    let n = self.bundle_policy.observation_size();
                    self.bundle_policy.act(&self.obs[..n], &mut self.action);
                    if self.chooser.looks_ahead() {
                        let net = &self.bundle_policy;
                        let (means, logits) = (net.last_means(), net.last_logits());
                        self.chooser
                            .play(&mut self.env, means, logits, &mut self.action);
                    }
                }
                self.control_step();
            }
            self.show_next();
        }
        Ok(())
    }

    /// The policy's input now (grid, then state): what an engine that runs `policy.onnx`
    /// itself feeds it.
    pub fn observe(&self) -> &[f32] {
        &self.obs[..self.bundle_policy.observation_size()]
    }

    /// One whole control step with `action` (the engine's own policy output): its frames are
    /// played at once, and the clock moves to the last of them. A path-task character with no
    /// path to follow stands, whatever the action.
    pub fn step_with_action(&mut self, action: &[f32]) -> Result<(), String> {
        if action.len() != self.action.len() || !action.iter().all(|a| a.is_finite()) {
            return Err(format!(
                "step_with_action: the action must be {} finite numbers, got {}",
                self.action.len(),
                action.len()
            ));
        }
        while self.shown < self.played_len() {
            self.show_next();
        }
        if !self.env.idle_query(&self.scripted, &mut self.action) {
            self.action.copy_from_slice(action);
        }
        self.control_step();
        while self.shown < self.played_len() {
            self.show_next();
        }
        self.time_s = self.time_s.max(self.next_frame_s - self.frame_s);
        Ok(())
    }

    /// The pose shown now: the motion's frame due last, which stays until the next is due.
    pub fn pose(&self) -> &PoseFrame {
        &self.pose
    }

    /// The pose one motion frame (1/fps) behind the clock, blended between the last two
    /// frames shown: it moves at any render rate where [`Self::pose`] moves at the motion's.
    /// A clock on a frame gives the frame before; after [`Self::step_with_action`], the
    /// control step's last frame but one.
    pub fn interpolated_pose(&mut self) -> &PoseFrame {
        let shown_at = self.next_frame_s - self.frame_s;
        let t = ((self.time_s - shown_at) / self.frame_s).clamp(0.0, 1.0);
        self.interpolated
            .blend(&self.previous_pose, &self.pose, t as f32);
        &self.interpolated
    }

    pub fn state(&self) -> CharacterState {
        let m = &self.env.goal_env().matcher;
        let facing = m.root_rotation * Vec3::Z;
        CharacterState {
            time_s: self.time_s,
            root: ground(self.pose.root_position).to_array(),
            heading: facing.x.atan2(facing.z),
            goal: self.shown_counts.goal.map(|g| self.world(g).to_array()),
            goals_reached: self.shown_counts.goals_reached,
            collisions: self.shown_counts.collisions,
            database_frame: self.pose.database_frame,
        }
    }

    /// The level's boxes near the character again, once it has walked
    /// [`LEVEL_REFRESH_M`] from where they were gathered (the moving ones stay as the task
    /// moved them).
    fn refresh_level(&mut self) {
        let at = ground(self.env.goal_env().matcher.root_position);
        let level = &mut self.level;
        let Some(obstacles) = self.env.obstacles_mut() else {
            return;
        };
        if level.boxes.is_empty() || !level.gather_if_moved(at, &obstacles.inner.config) {
            return;
        }
        obstacles.boxes.truncate(level.moving);
        obstacles.boxes.extend_from_slice(&level.near);
    }

    fn played_len(&self) -> usize {
        self.played.lock().map_or(0, |f| f.len())
    }

    fn show_next(&mut self) {
        if let Ok(frames) = self.played.lock() {
            std::mem::swap(&mut self.previous_pose, &mut self.pose);
            self.pose.copy_from(frames.get(self.shown));
            let root = self.world(ground(self.pose.root_position));
            self.pose.root_position.x = root.x;
            self.pose.root_position.z = root.y;
        }
        self.shown += 1;
        self.next_frame_s += self.frame_s;
        if self.shown >= self.played_len() {
            self.shown_counts = self.counts;
        }
    }

    /// Plays one control step with `self.action`; a goal reached is cleared, and whatever
    /// ended the task's episode (a goal, a box, time), the character goes on from there.
    fn control_step(&mut self) {
        if let Ok(mut frames) = self.played.lock() {
            frames.clear();
        }
        self.shown = 0;
        self.refresh_level();
        let step = self.env.step(&self.action, &mut self.obs);
        let Some(info) = step.episode else {
            self.counts.touching = false;
            return;
        };
        if let Some(path) = self.env.path_task_mut() {
            self.counts.path_episode_ended(&info, path);
            return;
        }
        let aim = self.counts.episode_ended(&info);
        self.env.aim_at(Vec3::new(aim.x, 0.0, aim.y), &mut self.obs);
    }
}

/// How far (m) the character walks before the level's boxes near it are gathered again.
const LEVEL_REFRESH_M: f32 = 2.0;

/// A level's still boxes, and which of them were last handed to the task.
#[derive(Default)]
struct Level {
    /// As given (world frame), and in the task's frame.
    world: Vec<MovingBox>,
    boxes: Vec<MovingBox>,
    /// The level's boxes near `near_at` (task frame), where they were last gathered, unless
    /// `stale` (a new level, or a reset).
    near: Vec<MovingBox>,
    near_at: Vec2,
    stale: bool,
    /// The boxes handed to the task: the `moving` ones first, then `near`.
    handed: Vec<MovingBox>,
    moving: usize,
    handed_since_reset: bool,
}

impl Level {
    /// How near (m) a still box must be to matter: within the route's window (which moves
    /// with the character) where the policy sees a route, else the sensor's square or the
    /// contact rays' walk, whichever is farther, and the walk until the next gathering.
    fn reach(config: &crate::tasks::TaskConfig) -> f32 {
        let half = if config.route_points > 0 {
            config.area_size / 2.0
        } else {
            config.sensor_size_m / 2.0
        };
        let rays = crate::tasks::obstacles::contact::ContactRays::of(config).walk_m();
        (half * std::f32::consts::SQRT_2).max(rays) + LEVEL_REFRESH_M + config.character_radius_m
    }

    /// Gathers the boxes near `at` again if the level is new or the character has walked
    /// [`LEVEL_REFRESH_M`] since they were last gathered; whether it did.
    fn gather_if_moved(&mut self, at: Vec2, config: &crate::tasks::TaskConfig) -> bool {
        let moved = self.stale || self.near_at.distance(at) >= LEVEL_REFRESH_M;
        if moved {
            self.gather_near(at, Self::reach(config));
        }
        moved
    }

    /// The level's boxes within `reach` of `at`, into `near`.
    fn gather_near(&mut self, at: Vec2, reach: f32) {
        self.near_at = at;
        self.stale = false;
        self.near.clear();
        let near = self.boxes.iter().filter(|b| b.distance(at) < reach);
        self.near.extend(near);
    }

    /// The task's frame is now centred on `anchor` (a reset).
    fn move_anchor(&mut self, anchor: DVec2) {
        self.stale = true;
        self.handed_since_reset = false;
        for (local, b) in self.boxes.iter_mut().zip(&self.world) {
            local.center = (b.center.as_dvec2() - anchor).as_vec2();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tasks::TaskConfig;

    #[test]
    fn a_level_gathers_the_boxes_the_contact_rays_walk_to() {
        let sensor = TaskConfig {
            sensor_size_m: 6.0,
            route_points: 0,
            ..TaskConfig::default()
        };
        let rays = TaskConfig {
            contact_rays: 16,
            contact_speeds_m_s: [1.3, 3.0],
            contact_horizon_s: 2.0,
            ..sensor.clone()
        };
        // The sensor's corner is 4.2 m away; the fastest ray walks 6 m in its horizon.
        let slack = LEVEL_REFRESH_M + sensor.character_radius_m;
        assert!((Level::reach(&sensor) - (3.0 * std::f32::consts::SQRT_2 + slack)).abs() < 1e-5);
        assert!((Level::reach(&rays) - (6.0 + slack)).abs() < 1e-5);
    }
}
