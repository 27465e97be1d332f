//! Either task behind one type, for commands that take the task from the config.

use crate::motion::block_search::BlockSearch;
use crate::motion::database::Database;
use crate::motion::settings::MotionConfig;
use crate::rl::env::{Env, ObservationSpec, Step};
use crate::tasks::goal::GoalEnv;
use crate::tasks::obstacles::ObstacleEnv;
use crate::tasks::path::controllers::{chase_velocity, path_query};
use crate::tasks::path::PathEnv;
use crate::tasks::scripted::{trajectory_towards, ScriptedConfig, Sight};
use crate::tasks::{TaskConfig, TaskKind};
use glam::Vec3;
use std::sync::Arc;

/// What every motion task gives the commands that run it and the teacher that labels it. A
/// new task is a file with its env (an [`Env`]), its `impl MotionTask` here, a [`TaskKind`],
/// and one line in [`TaskEnv::new`]; the compiler names every match on [`TaskKind`] that must
/// learn it. (The impls live here so that the tasks' files need not import this one.)
pub trait MotionTask: Env {
    fn kind(&self) -> TaskKind;
    /// The goal task underneath (the character, its goal, its pose output).
    fn goal_env(&self) -> &GoalEnv;
    fn goal_env_mut(&mut self) -> &mut GoalEnv;
    /// The scripted controller's velocity (world) for the wanted `desired` one (towards the
    /// goal), around what the task puts in the way as `sight` sees it; `policy_query` is the
    /// taught policy's query, followed as `scripted.follow_policy` says.
    fn scripted_velocity(
        &mut self,
        scripted: &ScriptedConfig,
        desired: Vec3,
        sight: Sight,
        policy_query: Option<&[f32]>,
    ) -> Vec3;
    /// The query the scripted controller writes (12 normalized trajectory numbers into
    /// `out`): the springs towards [`Self::scripted_velocity`] of the wanted velocity to the
    /// goal. A task whose controller writes its query whole (the path task) says so here.
    fn scripted_query(
        &mut self,
        scripted: &ScriptedConfig,
        sight: Sight,
        policy_query: Option<&[f32]>,
        out: &mut [f32],
    ) {
        let g = self.goal_env();
        let desired = scripted.desired_velocity(g.matcher.root_position, g.goal);
        let v = self.scripted_velocity(scripted, desired, sight, policy_query);
        trajectory_towards(&self.goal_env().matcher, v, scripted, out);
    }
    /// Points the character at a new `goal` mid-episode, without a reset (a walk through
    /// several goals), and writes the observation of it into `obs`.
    fn aim_at(&mut self, goal: Vec3, obs: &mut [f32]);
    /// The moving boxes, for a task that has them (recordings draw them, evaluations report
    /// how collisions happened).
    fn obstacles(&self) -> Option<&ObstacleEnv> {
        None
    }
    fn obstacles_mut(&mut self) -> Option<&mut ObstacleEnv> {
        None
    }
    /// The path followed, for the path task.
    fn path_task(&self) -> Option<&PathEnv> {
        None
    }
    fn path_task_mut(&mut self) -> Option<&mut PathEnv> {
        None
    }
}

impl MotionTask for GoalEnv {
    fn kind(&self) -> TaskKind {
        TaskKind::Goal
    }

    fn goal_env(&self) -> &GoalEnv {
        self
    }

    fn goal_env_mut(&mut self) -> &mut GoalEnv {
        self
    }

    /// Nothing in the way: the wanted velocity itself.
    fn scripted_velocity(
        &mut self,
        _scripted: &ScriptedConfig,
        desired: Vec3,
        _sight: Sight,
        _policy_query: Option<&[f32]>,
    ) -> Vec3 {
        desired
    }

    fn aim_at(&mut self, goal: Vec3, obs: &mut [f32]) {
        self.set_goal(goal);
        self.observe(obs);
    }
}

impl MotionTask for ObstacleEnv {
    fn kind(&self) -> TaskKind {
        TaskKind::Obstacles
    }

    fn goal_env(&self) -> &GoalEnv {
        &self.inner
    }

    fn goal_env_mut(&mut self) -> &mut GoalEnv {
        &mut self.inner
    }

    /// Seeing the boxes themselves, [`ObstacleEnv::velocity_seeing`]; through the sensor, the
    /// game-style planner on the grid ([`ScriptedConfig::avoid`]).
    fn scripted_velocity(
        &mut self,
        scripted: &ScriptedConfig,
        desired: Vec3,
        sight: Sight,
        policy_query: Option<&[f32]>,
    ) -> Vec3 {
        if sight != Sight::Sensor {
            return self.velocity_seeing(scripted, desired, sight, policy_query);
        }
        let g = &self.inner;
        let [x, z] = g.goal_in_root_frame();
        scripted.avoid(
            desired,
            &g.matcher,
            g.config.character_radius_m,
            &self.grid,
            self.sensor(),
            self.sensor_second(),
            glam::Vec2::new(x, z),
        )
    }

    fn aim_at(&mut self, goal: Vec3, obs: &mut [f32]) {
        ObstacleEnv::aim_at(self, goal, obs);
    }

    fn obstacles(&self) -> Option<&ObstacleEnv> {
        Some(self)
    }

    fn obstacles_mut(&mut self) -> Option<&mut ObstacleEnv> {
        Some(self)
    }
}

impl MotionTask for PathEnv {
    fn kind(&self) -> TaskKind {
        TaskKind::Path
    }

    fn goal_env(&self) -> &GoalEnv {
        &self.inner
    }

    fn goal_env_mut(&mut self) -> &mut GoalEnv {
        &mut self.inner
    }

    /// Along the path: the springs' chase of the point ahead.
    fn scripted_velocity(
        &mut self,
        _scripted: &ScriptedConfig,
        _desired: Vec3,
        _sight: Sight,
        _policy_query: Option<&[f32]>,
    ) -> Vec3 {
        chase_velocity(self)
    }

    /// The hand-made query `scripted.path_query` names (the springs' chase among them).
    fn scripted_query(
        &mut self,
        scripted: &ScriptedConfig,
        _sight: Sight,
        _policy_query: Option<&[f32]>,
        out: &mut [f32],
    ) {
        path_query(self, scripted.path_query, scripted, out);
    }

    /// A goal is a straight path from the character to it, at the path's speed now.
    fn aim_at(&mut self, goal: Vec3, obs: &mut [f32]) {
        let from = crate::tasks::obstacles::ground(self.inner.matcher.root_position);
        let points = [
            [from.x as f64, from.y as f64],
            [goal.x as f64, goal.z as f64],
        ];
        match crate::tasks::path::shapes::given_path(&points, self.path.speed as f64, f32::MAX) {
            Ok(path) => self.follow(path, obs),
            // Nearer than a path can be: already there, nothing to follow.
            Err(_) => {
                self.stop();
                self.observe(obs);
            }
        }
    }

    fn path_task(&self) -> Option<&PathEnv> {
        Some(self)
    }

    fn path_task_mut(&mut self) -> Option<&mut PathEnv> {
        Some(self)
    }
}

/// The motion database `motion` names and its search structure; for the obstacle task,
/// also checks that its boxes can be laid out with a way through (an error that says what
/// to change, before any run starts).
pub fn load_motion(
    motion: &MotionConfig,
    task: &TaskConfig,
    seed: u64,
) -> Result<(Arc<Database>, Arc<BlockSearch>), String> {
    let db = Arc::new(Database::load(motion)?);
    let search = Arc::new(BlockSearch::new(&db));
    if task.kind == TaskKind::Obstacles {
        ObstacleEnv::new(db.clone(), search.clone(), motion, task)
            .check_layouts(seed)
            .map_err(|e| format!("task: {e}"))?;
    }
    Ok((db, search))
}

/// The task the config names, behind one type.
pub struct TaskEnv {
    task: Box<dyn MotionTask>,
}

impl TaskEnv {
    /// The env for `config.kind`.
    ///
    /// # Panics
    ///
    /// For `TaskKind::PointMass`, which has no character (the command line refuses it first).
    pub fn new(
        db: Arc<Database>,
        search: Arc<BlockSearch>,
        motion: &MotionConfig,
        config: &TaskConfig,
    ) -> Self {
        let task: Box<dyn MotionTask> = match config.kind {
            TaskKind::Goal => Box::new(GoalEnv::new(db, search, motion, config)),
            TaskKind::Obstacles => Box::new(ObstacleEnv::new(db, search, motion, config)),
            TaskKind::Path => Box::new(PathEnv::new(db, search, motion, config)),
            TaskKind::PointMass => panic!("task.kind = \"point_mass\" has no motion task env"),
        };
        Self { task }
    }

    pub fn kind(&self) -> TaskKind {
        self.task.kind()
    }

    /// The goal task underneath (the character, its goal, its pose output).
    pub fn goal_env(&self) -> &GoalEnv {
        self.task.goal_env()
    }

    pub fn goal_env_mut(&mut self) -> &mut GoalEnv {
        self.task.goal_env_mut()
    }

    /// Points the character at a new `goal` mid-episode and writes the observation of it
    /// into `obs` (see [`MotionTask::aim_at`]).
    pub fn aim_at(&mut self, goal: Vec3, obs: &mut [f32]) {
        self.task.aim_at(goal, obs)
    }

    /// Plays the task where a game plays it, not where it trained: the way round the boxes is
    /// planned in a window that follows the character, and a goal farther than training's
    /// farthest (a corner of `task.goal_range_m`'s square) is seen as that far in its
    /// direction. Training's episodes never reach either, so a policy sees nothing new.
    pub fn play_anywhere(&mut self) {
        if let Some(obstacles) = self.obstacles_mut() {
            obstacles.route_window_follows = true;
        }
        let g = self.goal_env_mut();
        g.goal_seen_within_m = g.config.goal_range_m * std::f32::consts::SQRT_2;
    }

    /// The moving boxes, for a task that has them.
    pub fn obstacles(&self) -> Option<&ObstacleEnv> {
        self.task.obstacles()
    }

    pub fn obstacles_mut(&mut self) -> Option<&mut ObstacleEnv> {
        self.task.obstacles_mut()
    }

    /// The path task, for a task that follows a path.
    pub fn path_task(&self) -> Option<&PathEnv> {
        self.task.path_task()
    }

    pub fn path_task_mut(&mut self) -> Option<&mut PathEnv> {
        self.task.path_task_mut()
    }

    /// The query the scripted controller writes in this state (12 normalized trajectory
    /// numbers into `out`): towards the goal, around what `sight` sees; on the path task,
    /// the hand-made query `scripted.path_query` names.
    pub fn scripted_query(&mut self, scripted: &ScriptedConfig, sight: Sight, out: &mut [f32]) {
        self.task.scripted_query(scripted, sight, None, out);
    }

    /// The query the scripted controller `teacher` asks for in this state, planning with its
    /// `teacher_sight` and following the policy's query `policy_mean` (the teacher of
    /// [`TaughtEnv`]).
    pub fn teacher_answer(
        &mut self,
        teacher: &ScriptedConfig,
        policy_mean: &[f32],
        out: &mut [f32],
    ) {
        let sight = teacher.teacher_sight;
        self.task
            .scripted_query(teacher, sight, Some(policy_mean), out);
    }

    /// What the teacher `teacher` (a look-ahead planner that sees the boxes) would pay for
    /// each of `queries` (12 normalized numbers each) as the next step, into `costs`; false
    /// where it cannot say (no boxes, or a teacher without a look-ahead).
    pub fn teacher_query_costs(
        &mut self,
        teacher: &ScriptedConfig,
        queries: &[f32],
        costs: &mut [f32],
    ) -> bool {
        let sight = teacher.teacher_sight;
        self.obstacles_mut()
            .is_some_and(|o| o.query_costs_seeing(teacher, sight, queries, costs))
    }

    /// With nothing to do (the path task with every path behind it), writes the query that
    /// stands still into `out` and says so: whoever drives, the character waits.
    pub fn idle_query(&self, scripted: &ScriptedConfig, out: &mut [f32]) -> bool {
        let idle = self.path_task().is_some_and(|p| !p.following());
        if idle {
            trajectory_towards(&self.goal_env().matcher, Vec3::ZERO, scripted, out);
        }
        idle
    }
}

impl Env for TaskEnv {
    fn observation_spec(&self) -> ObservationSpec {
        self.task.observation_spec()
    }

    fn action_size(&self) -> usize {
        self.task.action_size()
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        self.task.reset(seed, obs)
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step {
        self.task.step(action, obs)
    }

    fn set_training_progress(&mut self, fraction: f32) {
        self.task.set_training_progress(fraction)
    }

    fn mirror(&self, obs: &mut [f32], action: &mut [f32]) -> bool {
        self.task.mirror(obs, action)
    }
}

/// A task env taught by the scripted controller: its [`Env::teacher_action`] is what the
/// controller would ask for in the current state (seeing what `scripted.teacher_sight` says),
/// for training with `ppo.teacher_coef`.
pub struct TaughtEnv {
    pub env: TaskEnv,
    pub teacher: ScriptedConfig,
}

impl TaughtEnv {
    /// The task of `config.kind`, taught by the scripted controller `teacher`.
    pub fn new(
        db: Arc<Database>,
        search: Arc<BlockSearch>,
        motion: &MotionConfig,
        config: &TaskConfig,
        teacher: ScriptedConfig,
    ) -> Self {
        Self {
            env: TaskEnv::new(db, search, motion, config),
            teacher,
        }
    }
}

impl Env for TaughtEnv {
    fn observation_spec(&self) -> ObservationSpec {
        self.env.observation_spec()
    }

    fn action_size(&self) -> usize {
        self.env.action_size()
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        self.env.reset(seed, obs)
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step {
        self.env.step(action, obs)
    }

    fn set_training_progress(&mut self, fraction: f32) {
        self.env.set_training_progress(fraction)
    }

    fn mirror(&self, obs: &mut [f32], action: &mut [f32]) -> bool {
        self.env.mirror(obs, action)
    }

    fn teacher_action(&mut self, policy_mean: &[f32], action: &mut [f32]) -> bool {
        self.env.teacher_answer(&self.teacher, policy_mean, action);
        true
    }

    fn teacher_costs(&mut self, actions: &[f32], costs: &mut [f32]) -> bool {
        self.env.teacher_query_costs(&self.teacher, actions, costs)
    }
}
