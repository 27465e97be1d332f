//! Configuration of the policy network, the PPO algorithm and checkpointing.
//!
//! Each struct is one section of the experiment file (`[policy]`, `[ppo]`, `[checkpoint]`).
//! Every field has a default (`#[serde(default)]`), unknown keys are rejected, and
//! `validate` reports the first bad value with its full key.

use serde::{Deserialize, Serialize};

use crate::validate::{check_ranges, require, ConfigError, Range};

/// Hidden-layer nonlinearity of the MLP trunks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    #[default]
    Tanh,
    Relu,
}

/// The conv encoder used when the observation carries a grid (see
/// [`ObservationSpec`](crate::policy::observation::ObservationSpec)): two strided convolutions with ReLU, a
/// ReLU dense layer, then concatenation with the state vector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EncoderConfig {
    pub conv1_filters: usize,
    pub conv1_kernel: usize,
    pub conv1_stride: usize,
    pub conv2_filters: usize,
    pub conv2_kernel: usize,
    pub conv2_stride: usize,
    /// Width of the dense layer after the flattened conv features.
    pub dense: usize,
}

impl Default for EncoderConfig {
    fn default() -> Self {
        Self {
            conv1_filters: 16,
            conv1_kernel: 4,
            conv1_stride: 2,
            conv2_filters: 16,
            conv2_kernel: 3,
            conv2_stride: 2,
            dense: 32,
        }
    }
}

/// `[policy]`: the Gaussian policy and the value network (same trunk shape, separate weights).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PolicyConfig {
    /// Widths of the hidden layers of both MLPs.
    pub hidden_sizes: Vec<usize>,
    pub activation: Activation,
    /// Initial value of the state-independent log standard deviation of every action dimension.
    pub init_log_std: f32,
    /// Gaussians in the policy's action distribution. 1: one Gaussian around the mean. Above
    /// 1: a mixture, each component with its own mean and a learned weight (all share the
    /// std), so the policy can hold two answers (dodge left, dodge right) instead of their
    /// average; its deterministic action is the most probable component's mean.
    pub mixture_components: usize,
    /// Encoder for grid observations (ignored when the observation has no grid).
    pub encoder: EncoderConfig,
}

impl Default for PolicyConfig {
    fn default() -> Self {
        Self {
            hidden_sizes: vec![32, 32],
            activation: Activation::Tanh,
            init_log_std: -0.5,
            mixture_components: 1,
            encoder: EncoderConfig::default(),
        }
    }
}

/// Which of a mixture policy's component means the teacher is shown as the policy's lean
/// ([`crate::rl::env::Env::teacher_action`]'s `policy_mean`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum TeacherFollows {
    /// The component the rollout's action was drawn from: the teacher answers on the side
    /// the action came from.
    #[default]
    Drawn,
    /// The most probable component, the one the deterministic policy plays: of dodges about
    /// as good, the teacher takes the one the policy would play, so the weights learn to
    /// keep it likeliest instead of a coin's share between the sides.
    Likeliest,
}

/// `[ppo]`: the algorithm (names follow CleanRL's `ppo_continuous_action.py`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// Environment steps to train for (summed over all envs). Training runs
    /// `total_steps / (num_envs * rollout_steps)` updates.
    pub total_steps: u64,
    pub num_envs: usize,
    /// Steps per env in each rollout; a batch is `num_envs * rollout_steps` samples.
    pub rollout_steps: usize,
    /// Passes over the batch per update.
    pub epochs: usize,
    /// Samples per gradient step. The batch is shuffled each epoch and cut into
    /// `batch / minibatch_size` minibatches; a remainder is left out of that epoch.
    pub minibatch_size: usize,
    pub gamma: f64,
    pub gae_lambda: f64,
    pub clip_coef: f64,
    /// Clip the value loss around the rollout's value predictions like the policy ratio.
    pub clip_vloss: bool,
    pub ent_coef: f64,
    pub vf_coef: f64,
    pub learning_rate: f64,
    /// Decay the learning rate linearly to zero over the run.
    pub anneal_lr: bool,
    /// Global L2 norm the gradient of all parameters is clipped to.
    pub max_grad_norm: f64,
    /// Normalize the state part of observations by running mean/std (clipped to ±10).
    pub normalize_obs: bool,
    /// Scale rewards by the running std of the discounted return (clipped to ±10).
    pub normalize_reward: bool,
    /// Worker threads for rollouts and gradient computation; 0 = all cores.
    pub threads: usize,
    /// Stop an update's epochs early when an epoch's mean approximate KL exceeds this.
    pub target_kl: Option<f64>,
    /// Weight of the teacher term: the mean squared difference between the policy's mean
    /// action and the env's teacher action ([`crate::rl::env::Env::teacher_action`]) in the
    /// states the policy visits (DAgger-style labels). 0 turns it off.
    pub teacher_coef: f64,
    /// The teacher weight falls linearly from `teacher_coef` to 0 over this fraction of
    /// training, after which PPO alone improves on what was imitated. Above 1 the weight
    /// never reaches 0 (2: half of it is left at the end); 0 keeps it constant.
    pub teacher_fraction: f64,
    /// The fraction of training at which that fall begins: the policy first learns its
    /// teacher at full weight, then PPO takes over (0: from the start).
    pub teacher_fade_start: f64,
    /// The weight the teacher term keeps once it has faded (0: none, PPO alone): a small
    /// pull towards the teacher's answers that keeps PPO from trading motion for safety.
    pub teacher_floor: f64,
    /// The clipped surrogate's weight while the teacher is at full weight (1: PPO and the
    /// teacher together; 0: imitation alone, DAgger, while the value function learns).
    pub taught_policy_gradient: f64,
    /// Once a fading teacher's weight is 0, the learning rate is this, constant, instead of
    /// `learning_rate`'s schedule: PPO fine-tunes what was imitated in small steps, which
    /// keep it from unlearning the teacher (unset: the schedule goes on).
    pub untaught_learning_rate: Option<f64>,
    /// Fit the teacher on each state's mirror image too ([`crate::rl::env::Env::mirror`]),
    /// with the mirrored answer: twice the imitation data, and a policy taught that a dodge
    /// to the left in one state is a dodge to the right in its mirror. The env must be
    /// mirror-symmetric.
    pub teacher_mirror: bool,
    /// Which component's mean a mixture policy shows its teacher (one Gaussian: its mean).
    pub teacher_follows: TeacherFollows,
    /// Keep the taught states of this many earlier rollouts (0: none) and fit the teacher on
    /// them too: each minibatch adds as many states drawn from that memory, and the teacher
    /// term is the mean over both halves (DAgger's aggregated dataset). Each state is then
    /// imitated for more than one update. The memory is not checkpointed: a resumed run
    /// starts it empty.
    pub teacher_memory: usize,
    /// The share of each rollout's envs whose states the teacher labels (1: every state).
    /// The labelled envs rotate from one rollout to the next, so every env is taught in turn,
    /// and the teacher term is the mean over the labelled states. A teacher that is costly
    /// to ask (the obstacle task's planner) then costs this share of its time.
    pub teacher_label_fraction: f64,
    /// A mixture policy's weights learn, in the labelled states, which of its own components
    /// the teacher would take: a softmax of minus what the teacher would pay for each
    /// component's mean as the next action ([`crate::rl::env::Env::teacher_costs`]), over
    /// this temperature (in the teacher's cost unit, metres for the obstacle planner). Near
    /// ties share the target instead of one of them winning by chance. 0: the weights learn
    /// the component nearest the teacher's answer (as do mirrored states and envs whose
    /// teacher cannot judge actions).
    pub teacher_cost_temperature_m: f64,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            total_steps: 2_000_000,
            num_envs: 16,
            rollout_steps: 128,
            epochs: 10,
            minibatch_size: 512,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip_coef: 0.2,
            clip_vloss: true,
            ent_coef: 0.0,
            vf_coef: 0.5,
            learning_rate: 3e-4,
            anneal_lr: true,
            max_grad_norm: 0.5,
            normalize_obs: true,
            normalize_reward: true,
            threads: 0,
            target_kl: None,
            teacher_coef: 0.0,
            teacher_fraction: 0.5,
            teacher_fade_start: 0.0,
            teacher_floor: 0.0,
            taught_policy_gradient: 1.0,
            untaught_learning_rate: None,
            teacher_mirror: false,
            teacher_follows: TeacherFollows::Drawn,
            teacher_memory: 0,
            teacher_label_fraction: 1.0,
            teacher_cost_temperature_m: 0.0,
        }
    }
}

/// `[checkpoint]`: when to write checkpoints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CheckpointConfig {
    /// Write a checkpoint every this many updates (0 = only at the end). One is always written
    /// when training ends.
    pub interval_updates: u64,
}

impl Default for CheckpointConfig {
    fn default() -> Self {
        Self {
            interval_updates: 50,
        }
    }
}

/// `[policy]`'s ranges, the encoder's included (see [`Range`]).
pub const POLICY_RANGES: &[Range] = &[
    Range::closed("hidden_sizes", 1.0, 4096.0),
    Range::closed("init_log_std", -5.0, 2.0),
    Range::closed("mixture_components", 1.0, 16.0),
    Range::closed("encoder.conv1_filters", 1.0, 256.0),
    Range::closed("encoder.conv1_kernel", 1.0, 16.0),
    Range::closed("encoder.conv1_stride", 1.0, 16.0),
    Range::closed("encoder.conv2_filters", 1.0, 256.0),
    Range::closed("encoder.conv2_kernel", 1.0, 16.0),
    Range::closed("encoder.conv2_stride", 1.0, 16.0),
    Range::closed("encoder.dense", 1.0, 4096.0),
];

/// Most hidden layers an MLP may have.
pub const MAX_HIDDEN_LAYERS: usize = 8;

impl PolicyConfig {
    /// Every key in its range ([`POLICY_RANGES`]).
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_ranges("policy", self, POLICY_RANGES)?;
        let layers = self.hidden_sizes.len();
        require(layers <= MAX_HIDDEN_LAYERS, "policy.hidden_sizes", || {
            format!("must list at most {MAX_HIDDEN_LAYERS} layers, got {layers}")
        })
    }
}

/// `[ppo]`'s ranges (see [`Range`]); [`PpoConfig::validate`] bounds the batch and the teacher
/// memory too.
pub const PPO_RANGES: &[Range] = &[
    Range::closed("total_steps", 1.0, 1e10),
    Range::closed("num_envs", 1.0, 1024.0),
    Range::closed("rollout_steps", 1.0, 100_000.0),
    Range::closed("epochs", 1.0, 100.0),
    Range::closed("minibatch_size", 1.0, MAX_BATCH as f64),
    Range::above("gamma", 0.0, 1.0),
    Range::closed("gae_lambda", 0.0, 1.0),
    Range::above("clip_coef", 0.0, 10.0),
    Range::closed("ent_coef", 0.0, 10.0),
    Range::closed("vf_coef", 0.0, 100.0),
    Range::above("learning_rate", 0.0, 1.0),
    Range::above("max_grad_norm", 0.0, 1e6),
    Range::closed("threads", 0.0, 256.0),
    Range::above("target_kl", 0.0, 10.0),
    Range::closed("teacher_coef", 0.0, 1000.0),
    Range::closed("teacher_fraction", 0.0, 100.0),
    Range::closed("teacher_fade_start", 0.0, 1.0),
    Range::closed("teacher_floor", 0.0, 1000.0),
    Range::closed("taught_policy_gradient", 0.0, 1.0),
    Range::above("untaught_learning_rate", 0.0, 1.0),
    Range::closed("teacher_memory", 0.0, 1000.0),
    Range::above("teacher_label_fraction", 0.0, 1.0),
    Range::closed("teacher_cost_temperature_m", 0.0, 1000.0),
];

/// Most samples in one batch (`num_envs * rollout_steps`): the rollout's buffers stay within
/// a few hundred MB with the obstacle task's 529-number observations.
pub const MAX_BATCH: usize = 1 << 18;

/// Most states the teacher memory may hold (`teacher_memory * batch`).
pub const MAX_TEACHER_MEMORY_STATES: usize = 1 << 20;

impl PpoConfig {
    /// The teacher weight at `progress` (0 to 1) of training: `teacher_coef` until
    /// `teacher_fade_start`, then falling linearly to 0 over the next `teacher_fraction` of
    /// training (constant when that is 0).
    ///
    /// ```
    /// let ppo = mmrl::config::learning::PpoConfig {
    ///     teacher_coef: 1.0,
    ///     teacher_fraction: 0.25,
    ///     teacher_fade_start: 0.5,
    ///     ..Default::default()
    /// };
    /// assert_eq!(ppo.teacher_weight(0.4), 1.0);
    /// assert_eq!(ppo.teacher_weight(0.625), 0.5);
    /// assert_eq!(ppo.teacher_weight(0.9), 0.0);
    /// ```
    pub fn teacher_weight(&self, progress: f64) -> f64 {
        if self.teacher_fraction == 0.0 {
            return self.teacher_coef;
        }
        let faded = (progress - self.teacher_fade_start).max(0.0);
        let weight = self.teacher_coef * (1.0 - faded / self.teacher_fraction).max(0.0);
        weight.max(self.teacher_floor.min(self.teacher_coef))
    }

    /// Whether a fading teacher has faded by `progress` (0 to 1) of training: its weight is
    /// down to `teacher_floor`.
    pub fn teacher_faded(&self, progress: f64) -> bool {
        self.teacher_coef > 0.0
            && self.teacher_fraction > 0.0
            && progress >= self.teacher_fade_start + self.teacher_fraction
    }

    /// Samples per update: `num_envs * rollout_steps`.
    pub fn batch_size(&self) -> usize {
        self.num_envs * self.rollout_steps
    }

    /// Number of updates the run performs.
    pub fn num_updates(&self) -> u64 {
        self.total_steps / self.batch_size().max(1) as u64
    }

    /// Every key in its range ([`PPO_RANGES`]), and the batch, minibatch, run length and
    /// teacher memory consistent and bounded.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_ranges("ppo", self, PPO_RANGES)?;
        let batch = self.batch_size();
        require(batch <= MAX_BATCH, "ppo.rollout_steps", || {
            format!(
                "makes a batch of ppo.num_envs * ppo.rollout_steps = {batch}, above {MAX_BATCH}"
            )
        })?;
        require(self.minibatch_size <= batch, "ppo.minibatch_size", || {
            format!(
                "must be <= ppo.num_envs * ppo.rollout_steps (= {batch}), got {}",
                self.minibatch_size
            )
        })?;
        require(self.total_steps >= batch as u64, "ppo.total_steps", || {
            format!(
                "must be >= ppo.num_envs * ppo.rollout_steps (= {batch}), got {}",
                self.total_steps
            )
        })?;
        let remembered = self.teacher_memory * batch;
        require(
            remembered <= MAX_TEACHER_MEMORY_STATES,
            "ppo.teacher_memory",
            || {
                format!(
                    "keeps {remembered} states (ppo.teacher_memory * batch), \
                     above {MAX_TEACHER_MEMORY_STATES}"
                )
            },
        )?;
        Ok(())
    }

    /// How many of the `num_envs` envs the teacher labels in each rollout (at least one).
    pub fn labelled_envs(&self) -> usize {
        ((self.teacher_label_fraction * self.num_envs as f64).round() as usize)
            .clamp(1, self.num_envs)
    }

    /// Whether the teacher labels env `env`'s states in rollout `update` (counted from 0):
    /// [`Self::labelled_envs`] envs spread evenly over the env indices (so that every
    /// rollout worker, which steps a contiguous run of envs, gets its share), shifted by one
    /// env every rollout, so each env is labelled in the same share of rollouts.
    pub fn labels(&self, env: usize, update: u64) -> bool {
        let (n, m) = (self.num_envs as u64, self.labelled_envs() as u64);
        ((env as u64 + update % n) * m) % n < m
    }
}

/// `[checkpoint]`'s ranges (see [`Range`]).
pub const CHECKPOINT_RANGES: &[Range] = &[Range::closed("interval_updates", 0.0, 1e9)];

impl CheckpointConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_ranges("checkpoint", self, CHECKPOINT_RANGES)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labelled_envs_are_spread_over_the_workers_and_rotate_evenly() {
        let cfg = |fraction: f64| PpoConfig {
            num_envs: 16,
            teacher_label_fraction: fraction,
            ..PpoConfig::default()
        };
        let quarter = cfg(0.25);
        let mut times = [0; 16];
        for update in 0..16 {
            let labelled: Vec<usize> = (0..16).filter(|&e| quarter.labels(e, update)).collect();
            assert_eq!(labelled.len(), 4, "update {update}: {labelled:?}");
            // Two workers step envs 0..8 and 8..16: each gets half of the labelled ones.
            assert_eq!(labelled.iter().filter(|&&e| e < 8).count(), 2);
            labelled.iter().for_each(|&e| times[e] += 1);
        }
        assert_eq!(
            times, [4; 16],
            "every env labelled in a quarter of the rollouts"
        );
        let all = cfg(1.0);
        assert!((0..16).all(|e| (0..20).all(|u| all.labels(e, u))));
        assert_eq!(cfg(0.01).labelled_envs(), 1, "at least one env");
        assert!(cfg(0.0).validate().is_err() && cfg(1.5).validate().is_err());
    }
}
