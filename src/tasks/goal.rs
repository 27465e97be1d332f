//! The goal task: steer the character to a goal on the ground.
//!
//! Observation (17): the 15 normalized current-pose features, then the goal's (x, z) in the
//! character's root frame (m); with `task.observe_previous_query`, then the previous step's
//! 12 query numbers (29). Action (12): the trajectory part of the motion-matching query,
//! in normalized feature units. Reward: `-reward_distance_scale * distance` every step, plus
//! `reward_progress_scale * (how much closer the step came)` (potential-based shaping), minus
//! `reward_jump_scale * (how far the step's jumps moved the pose)` (off by default).
//! The episode ends on success (root within `success_radius_m` of the goal) or is truncated
//! after `max_steps`.

use crate::motion::block_search::BlockSearch;
use crate::motion::database::Database;
use crate::motion::envelope::EnvelopeMeter;
use crate::motion::features::{POSE_DIM, TRAJECTORY_DIM};
use crate::motion::jump_unit::pose_jump_unit;
use crate::motion::matching::{FrameEvent, Matcher};
use crate::motion::pose::PoseTracker;
use crate::motion::settings::MotionConfig;
use crate::motion::sliding::SlidingMeter;
use crate::profile::{self, Section};
use crate::rl::env::{Done, Env, EpisodeInfo, ObservationSpec, Step};
use crate::tasks::TaskConfig;
use glam::{Quat, Vec2, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

pub const OBSERVATION_SIZE: usize = POSE_DIM + 2;

/// Sees every played frame with the pose shown then (see [`PoseOutput::on_frame`]).
pub type FrameHook = Box<dyn FnMut(&FrameEvent, &PoseTracker) + Send>;

/// Full poses and foot sliding of the generated motion, when someone wants them.
pub struct PoseOutput {
    pub pose: PoseTracker,
    pub sliding: SlidingMeter,
    /// Shown frames beyond the database's own envelope of motion.
    pub envelope: EnvelopeMeter,
    /// Sum of the body lowering (m) over the frames shown, and the frames.
    pub lowering_sum_m: f64,
    pub frames: u64,
    /// The episode's start frame has not been played yet: the first played frame starts the
    /// shown motion afresh (see [`GoalEnv::begin_episode`]).
    pub unplayed_start: bool,
    /// Called after every played frame (a recorder, a viewer): steps play several frames, and
    /// `pose` alone only shows the last.
    pub on_frame: Option<FrameHook>,
}

impl PoseOutput {
    /// Mean body lowering (cm) over the frames shown so far (see [`PoseTracker`]).
    pub fn mean_body_lowering_cm(&self) -> f32 {
        (100.0 * self.lowering_sum_m / self.frames.max(1) as f64) as f32
    }
}

/// How a step may end an episode (see [`GoalEnv::conclude`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ending {
    pub success: bool,
    /// A true end other than success: a collision, straying from a path.
    pub failure: bool,
    /// The failure was a collision.
    pub collision: bool,
    /// The episode is truncated at this many steps.
    pub step_limit: u32,
    /// What [`EpisodeInfo::final_distance`] reports.
    pub final_distance: f32,
}

/// The goal task around one motion-matching character.
pub struct GoalEnv {
    pub matcher: Matcher,
    pub config: TaskConfig,
    pub goal: Vec3,
    pub steps: u32,
    episode_return: f32,
    /// Distance to the goal after the previous step, for the progress reward (see
    /// [`GoalEnv::judge`]).
    last_distance: f32,
    /// The last step's [`crate::motion::matching::StepReport::pose_jump`] in the configs' unit
    /// (times [`GoalEnv::pose_jump_unit`]), for the jump penalty.
    last_pose_jump: f32,
    /// What a jump on this database counts in the configs' unit
    /// ([`crate::motion::jump_unit::pose_jump_unit`]); 1 with no jump penalty.
    pose_jump_unit: f32,
    /// A term of this step's reward that a task built on this one adds (the obstacle task's
    /// query hits), taken by the next [`GoalEnv::judge`].
    pub task_reward: f32,
    /// Set by [`GoalEnv::track_poses`]: builds full poses every frame (off the training path).
    pub output: Option<PoseOutput>,
    motion: MotionConfig,
    /// The database holds every clip's mirror, so the task is left-right symmetric.
    symmetric: bool,
    /// The trajectory the last step played (observed with `task.observe_previous_query`).
    previous_query: [f32; TRAJECTORY_DIM],
    /// The goal is observed at most this far (m), in its direction: a game's goal 100 m away
    /// looks like the farthest goal of training, which the policy walks towards. Unbounded
    /// in training.
    pub goal_seen_within_m: f32,
}

impl GoalEnv {
    pub fn new(
        db: Arc<Database>,
        search: Arc<BlockSearch>,
        motion: &MotionConfig,
        config: &TaskConfig,
    ) -> Self {
        let symmetric = db.clips.iter().any(|c| c.mirrored);
        let pose_jump_unit = if config.reward_jump_scale > 0.0 {
            pose_jump_unit(db.typical_pose_jump())
        } else {
            1.0
        };
        Self {
            symmetric,
            matcher: Matcher::new(db, search, motion),
            config: config.clone(),
            goal: Vec3::ZERO,
            steps: 0,
            episode_return: 0.0,
            last_distance: 0.0,
            last_pose_jump: 0.0,
            pose_jump_unit,
            task_reward: 0.0,
            previous_query: [0.0; TRAJECTORY_DIM],
            goal_seen_within_m: f32::INFINITY,
            output: None,
            motion: motion.clone(),
        }
    }

    /// Builds inertialized full poses and measures foot sliding from now on.
    pub fn track_poses(&mut self) {
        let db = self.matcher.db.clone();
        self.output = Some(PoseOutput {
            sliding: SlidingMeter::new(db.foot_ground),
            envelope: EnvelopeMeter::new(&db),
            lowering_sum_m: 0.0,
            frames: 0,
            unplayed_start: false,
            pose: PoseTracker::new(db, &self.motion),
            on_frame: None,
        });
    }

    /// Seconds of one step.
    pub fn step_seconds(&self) -> f32 {
        self.matcher.step_seconds()
    }

    pub fn distance_to_goal(&self) -> f32 {
        let d = self.goal - self.matcher.root_position;
        (d.x * d.x + d.z * d.z).sqrt()
    }

    /// The goal in the root frame (x, z).
    pub fn goal_in_root_frame(&self) -> [f32; 2] {
        let d = self.matcher.root_rotation.inverse() * (self.goal - self.matcher.root_position);
        let d = Vec2::new(d.x, d.z).clamp_length_max(self.goal_seen_within_m);
        [d.x, d.y]
    }

    /// Length of the state observation: 17, or 29 with the previous query.
    pub fn state_size(&self) -> usize {
        OBSERVATION_SIZE + self.observed_previous_query().len()
    }

    /// What the state holds of the previous query: all of it with
    /// `task.observe_previous_query`, else nothing.
    fn observed_previous_query(&self) -> &[f32] {
        let n = if self.config.observe_previous_query {
            TRAJECTORY_DIM
        } else {
            0
        };
        &self.previous_query[..n]
    }

    /// Writes the state observation ([`Self::state_size`] numbers).
    pub fn observe(&self, obs: &mut [f32]) {
        obs[..POSE_DIM].copy_from_slice(self.matcher.pose_features());
        obs[POSE_DIM..OBSERVATION_SIZE].copy_from_slice(&self.goal_in_root_frame());
        let previous = self.observed_previous_query();
        obs[OBSERVATION_SIZE..OBSERVATION_SIZE + previous.len()].copy_from_slice(previous);
    }

    /// Starts an episode at a random searchable frame, root at the origin with a random facing,
    /// and a goal drawn uniformly from the square around it (at least the minimum distance away).
    pub fn reset_episode(&mut self, rng: &mut impl Rng) {
        self.reset_episode_within(self.config.goal_range_m, rng);
    }

    /// [`Self::reset_episode`] with goals from the square of half-size `goal_range` (m)
    /// instead of `goal_range_m` (a training curriculum's).
    pub fn reset_episode_within(&mut self, goal_range: f32, rng: &mut impl Rng) {
        self.previous_query = [0.0; TRAJECTORY_DIM];
        let db = &self.matcher.db;
        let frame = db.searchable[rng.random_range(0..db.searchable.len())] as usize;
        let yaw = rng.random_range(-std::f32::consts::PI..std::f32::consts::PI);
        self.matcher
            .reset(frame, Vec3::ZERO, Quat::from_rotation_y(yaw));
        let r = goal_range;
        self.goal = loop {
            let g = Vec3::new(rng.random_range(-r..=r), 0.0, rng.random_range(-r..=r));
            if g.length() >= self.config.goal_min_distance_m {
                break g;
            }
        };
        self.begin_episode();
    }

    /// Starts an episode at database `frame` with the root at `position` facing `rotation`
    /// (the goal unchanged): a character placed by its game.
    pub fn place(&mut self, frame: usize, position: Vec3, rotation: Quat) {
        self.previous_query = [0.0; TRAJECTORY_DIM];
        self.matcher.reset(frame, position, rotation);
        self.begin_episode();
    }

    /// Points the character at a new goal from wherever it is, without a reset: the episode
    /// counters restart, the motion and the pose output carry on (a walk through several goals).
    pub fn set_goal(&mut self, goal: Vec3) {
        self.goal = goal;
        self.restart_counters();
    }

    /// Starts the episode's step count and return afresh, the motion and goal going on.
    pub fn restart_counters(&mut self) {
        self.steps = 0;
        self.episode_return = 0.0;
    }

    /// Measures progress from `distance` on (a task whose progress is not a straight line).
    pub fn restart_progress(&mut self, distance: f32) {
        self.last_distance = distance;
    }

    /// How far the last step's jumps moved the pose, in the configs' unit (see
    /// `task.reward_jump_scale`).
    pub fn last_pose_jump(&self) -> f32 {
        self.last_pose_jump
    }

    /// The distance the last step's progress was measured to.
    pub fn progress_distance(&self) -> f32 {
        self.last_distance
    }

    /// Resets the episode counters for the matcher's current state.
    ///
    /// The shown motion starts afresh at the first frame the episode plays, after its first
    /// search (the pose and the sliding meter are reset there, in [`GoalEnv::play_with`]):
    /// the start frame (random, often mid-stride) only seeds that search. Blending away from
    /// it would blend from a pose never shown, and its swinging foot, carried by the blend,
    /// lands skidding (goal and obstacle tasks alike).
    pub fn begin_episode(&mut self) {
        self.steps = 0;
        self.episode_return = 0.0;
        self.last_distance = self.distance_to_goal();
        if let Some(out) = &mut self.output {
            out.unplayed_start = true;
        }
    }

    /// Plays one control interval with `trajectory` (normalized, 12 numbers).
    pub fn play(&mut self, trajectory: &[f32]) {
        self.play_with(trajectory, |_| {});
    }

    /// Like [`GoalEnv::play`], also showing every frame to `on_frame`.
    pub fn play_with(&mut self, trajectory: &[f32], mut on_frame: impl FnMut(&FrameEvent)) {
        let dt = 1.0 / self.matcher.db.fps;
        let output = &mut self.output;
        let matcher = &mut self.matcher;
        let report = profile::time(Section::Matching, || {
            matcher.step(trajectory, |event| {
                if let Some(out) = output.as_mut() {
                    if out.unplayed_start {
                        // Nothing was played before: no pose to blend away from.
                        out.unplayed_start = false;
                        out.pose.reset(event);
                        out.sliding.cut();
                        out.envelope.cut();
                    } else {
                        out.pose.update(event, dt);
                    }
                    out.sliding.add(out.pose.feet(), dt);
                    let jumped = event.jumped_from.is_some();
                    let shown = &out.pose.world_positions;
                    out.envelope.add(shown, event.frame, jumped, dt);
                    out.lowering_sum_m += out.pose.body_lowering_m() as f64;
                    out.frames += 1;
                    if let Some(hook) = &mut out.on_frame {
                        hook(event, &out.pose);
                    }
                }
                on_frame(event);
            })
        });
        self.last_pose_jump = report.pose_jump * self.pose_jump_unit;
        self.previous_query.copy_from_slice(trajectory);
        self.steps += 1;
    }

    /// Reward and episode end after a step, given the distance to the goal and whether the
    /// character hit something.
    ///
    /// A collision ends the episode with a penalty of what standing still at this distance
    /// would cost for a whole episode (`max_steps`, or `collision_penalty_steps`), plus
    /// `reward_distance_scale * goal_range_m`: more than waiting out the rest of any episode
    /// would, so ending an episode early never pays. It depends on the distance (which the
    /// policy sees) and not on the step count (which it does not), so the value function can
    /// predict it.
    ///
    /// Progress is measured in `progress_distance`: the straight-line `distance` in the goal
    /// task, the path around the boxes in the obstacle task.
    pub fn judge(&mut self, distance: f32, progress_distance: f32, collision: bool) -> Step {
        let scale = self.config.reward_distance_scale;
        let progress = self.last_distance - progress_distance;
        self.last_distance = progress_distance;
        let mut reward = -scale * distance + self.config.reward_progress_scale * progress
            - self.config.reward_jump_scale * self.last_pose_jump
            + std::mem::take(&mut self.task_reward);
        if collision {
            let steps = self.config.collision_penalty_steps;
            let steps = steps.unwrap_or(self.config.max_steps) as f32;
            reward -= scale * (steps * distance + self.config.goal_range_m);
        }
        let success = !collision && distance < self.config.success_radius_m;
        if success {
            reward += self.config.reward_success;
        }
        let ending = Ending {
            success,
            failure: collision,
            collision,
            step_limit: self.config.max_steps,
            final_distance: distance,
        };
        self.conclude(reward, ending)
    }

    /// Adds the step's `reward` to the episode and says whether and how the episode ended
    /// (the step that reaches `ending.step_limit` truncates it): the end of every task's
    /// judging.
    pub fn conclude(&mut self, reward: f32, ending: Ending) -> Step {
        self.episode_return += reward;
        let done = if ending.success || ending.failure {
            Done::Terminated
        } else if self.steps >= ending.step_limit {
            Done::Truncated
        } else {
            Done::No
        };
        let episode = (done != Done::No).then(|| EpisodeInfo {
            steps: self.steps,
            episode_return: self.episode_return,
            success: ending.success,
            collision: ending.collision,
            timeout: done == Done::Truncated,
            time_s: self.steps as f32 * self.step_seconds(),
            final_distance: ending.final_distance,
        });
        Step {
            reward,
            done,
            episode,
        }
    }
}

impl Env for GoalEnv {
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
        self.play(action);
        let distance = self.distance_to_goal();
        let step = self.judge(distance, distance, false);
        self.observe(obs);
        step
    }

    /// Symmetric when the database holds every clip's mirror (`motion.mirror`): the pose
    /// features and the query mirror as the database's features do, the goal's x changes sign.
    fn mirror(&self, obs: &mut [f32], action: &mut [f32]) -> bool {
        if !self.symmetric {
            return false;
        }
        let db = &self.matcher.db;
        db.normalization.mirror_part(0, &mut obs[..POSE_DIM]);
        obs[POSE_DIM] = -obs[POSE_DIM];
        if self.config.observe_previous_query {
            db.normalization
                .mirror_part(POSE_DIM, &mut obs[OBSERVATION_SIZE..]);
        }
        db.normalization.mirror_part(POSE_DIM, action);
        true
    }
}
