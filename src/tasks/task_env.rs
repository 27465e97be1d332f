//! Either task behind one type, for commands that take the task from the config.

use crate::motion::block_search::BlockSearch;
use crate::motion::database::Database;
use crate::motion::settings::MotionConfig;
use crate::rl::env::{Env, ObservationSpec, Step};
use crate::tasks::goal::GoalEnv;
use crate::tasks::obstacles::ObstacleEnv;
use crate::tasks::scripted::{trajectory_towards, ScriptedConfig, Sight};
use crate::tasks::{TaskConfig, TaskKind};
use glam::Vec3;
use std::sync::Arc;

// One per env slot, built once and never moved in a loop: the size difference costs nothing.
#[allow(clippy::large_enum_variant)]
pub enum TaskEnv {
    Goal(GoalEnv),
    Obstacles(ObstacleEnv),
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
        match config.kind {
            TaskKind::Obstacles => TaskEnv::Obstacles(ObstacleEnv::new(db, search, motion, config)),
            TaskKind::Goal => TaskEnv::Goal(GoalEnv::new(db, search, motion, config)),
            TaskKind::PointMass => panic!("task.kind = \"point_mass\" has no motion task env"),
        }
    }

    /// The goal task underneath (the character, its goal, its pose output).
    pub fn goal_env(&self) -> &GoalEnv {
        match self {
            TaskEnv::Goal(e) => e,
            TaskEnv::Obstacles(e) => &e.inner,
        }
    }

    pub fn goal_env_mut(&mut self) -> &mut GoalEnv {
        match self {
            TaskEnv::Goal(e) => e,
            TaskEnv::Obstacles(e) => &mut e.inner,
        }
    }

    /// The scripted controller's wanted velocity: to the goal, around the obstacles it sees
    /// (through the sensor, or all of them).
    pub fn scripted_velocity(&mut self, scripted: &ScriptedConfig, sight: Sight) -> Vec3 {
        self.scripted_velocity_near(scripted, sight, None)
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
        let v = self.scripted_velocity_near(teacher, teacher.teacher_sight, Some(policy_mean));
        trajectory_towards(&self.goal_env().matcher, v, teacher, out);
    }

    /// [`Self::scripted_velocity`], which (seeing the boxes themselves) follows the query
    /// `policy_query` as `scripted.follow_policy` says.
    pub fn scripted_velocity_near(
        &mut self,
        scripted: &ScriptedConfig,
        sight: Sight,
        policy_query: Option<&[f32]>,
    ) -> Vec3 {
        let g = self.goal_env();
        let v = scripted.desired_velocity(g.matcher.root_position, g.goal);
        match self {
            TaskEnv::Goal(_) => v,
            TaskEnv::Obstacles(e) if sight != Sight::Sensor => {
                e.velocity_seeing(scripted, v, sight, policy_query)
            }
            TaskEnv::Obstacles(e) => {
                let g = &e.inner;
                let [x, z] = g.goal_in_root_frame();
                scripted.avoid(
                    v,
                    &g.matcher,
                    e.inner.config.character_radius_m,
                    &e.grid,
                    e.sensor(),
                    e.sensor_second(),
                    glam::Vec2::new(x, z),
                )
            }
        }
    }
}

impl Env for TaskEnv {
    fn observation_spec(&self) -> ObservationSpec {
        match self {
            TaskEnv::Goal(e) => e.observation_spec(),
            TaskEnv::Obstacles(e) => e.observation_spec(),
        }
    }

    fn action_size(&self) -> usize {
        match self {
            TaskEnv::Goal(e) => e.action_size(),
            TaskEnv::Obstacles(e) => e.action_size(),
        }
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        match self {
            TaskEnv::Goal(e) => e.reset(seed, obs),
            TaskEnv::Obstacles(e) => e.reset(seed, obs),
        }
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step {
        match self {
            TaskEnv::Goal(e) => e.step(action, obs),
            TaskEnv::Obstacles(e) => e.step(action, obs),
        }
    }

    fn set_training_progress(&mut self, fraction: f32) {
        if let TaskEnv::Obstacles(e) = self {
            e.set_training_progress(fraction);
        }
    }

    fn mirror(&self, obs: &mut [f32], action: &mut [f32]) -> bool {
        match self {
            TaskEnv::Goal(e) => e.mirror(obs, action),
            TaskEnv::Obstacles(e) => e.mirror(obs, action),
        }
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
}
