//! The small boundary between learning and tasks.
//!
//! The trainer only ever sees an [`Env`]: fixed-size observations and actions, a reward, and
//! whether (and how) an episode ended. Environments are stepped one per call; the trainer
//! batches many of them across threads.

pub use crate::policy::observation::ObservationSpec;

/// How a step ended the episode, if it did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Done {
    /// The episode goes on.
    No,
    /// A true end (goal reached, collision): the value of the next state is zero.
    Terminated,
    /// Cut by a time limit: the next state still has value, so bootstrap from it.
    Truncated,
}

/// Summary of a finished episode, for metrics.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct EpisodeInfo {
    pub steps: u32,
    pub episode_return: f32,
    pub success: bool,
    pub collision: bool,
    pub timeout: bool,
    /// Seconds of simulated time until success (only meaningful when `success`).
    pub time_s: f32,
    /// Distance to the goal (m) at the end of the episode.
    pub final_distance: f32,
}

/// Result of one [`Env::step`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    pub reward: f32,
    pub done: Done,
    /// Set on the step that ends an episode.
    pub episode: Option<EpisodeInfo>,
}

/// A reinforcement-learning environment.
///
/// `step` writes the observation that follows the action into `obs`; when the step ends the
/// episode, that is the final observation (needed to bootstrap truncated episodes) and the
/// caller must call [`Env::reset`] before stepping again.
pub trait Env: Send {
    fn observation_spec(&self) -> ObservationSpec;
    fn action_size(&self) -> usize;
    /// Starts a new episode drawn from `seed`, writing its first observation.
    fn reset(&mut self, seed: u64, obs: &mut [f32]);
    /// Applies `action` (length `action_size`), writes the next observation.
    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step;
    /// How far training has come (0 at the start, 1 at the end), told before every rollout,
    /// for envs with a curriculum. Envs that are never told (evaluation) run as configured.
    fn set_training_progress(&mut self, _fraction: f32) {}
    /// Writes what a teacher (e.g. a scripted controller) would do in the current state into
    /// `action`, for training with an imitation term (`ppo.teacher_coef`). False: no teacher.
    /// `policy_mean` is the policy's mean action in this state (of a mixture policy, the mean
    /// of the component the action was drawn from, or with `ppo.teacher_follows =
    /// "likeliest"` of the most probable one): a teacher with several equally
    /// good actions can take the one nearest it, so the policy is not taught their average.
    fn teacher_action(&mut self, _policy_mean: &[f32], _action: &mut [f32]) -> bool {
        false
    }
    /// Writes what the teacher would pay (lower is better) for taking each of `actions`
    /// (`costs.len()` actions of `action_size` numbers: a mixture policy's component means)
    /// in the current state into `costs`, for `ppo.teacher_cost_temperature_m`. False: this
    /// teacher cannot judge actions.
    fn teacher_costs(&mut self, _actions: &[f32], _costs: &mut [f32]) -> bool {
        false
    }
    /// Mirrors an observation and an action left to right in place, as the task's symmetry
    /// maps them, for data augmentation: the mirrored action is what mirrors the original's
    /// effect in the mirrored state. False: the task is not symmetric (nothing is changed).
    fn mirror(&self, _obs: &mut [f32], _action: &mut [f32]) -> bool {
        false
    }
}
