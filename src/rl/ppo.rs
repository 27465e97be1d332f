//! Proximal Policy Optimization, in the order CleanRL's `ppo_continuous_action.py` runs it.
//! [`Ppo::iterate`] reads top to bottom: rollout, rewards, GAE, then [`Ppo::update`]'s
//! epochs and minibatches. The parts live beside it: [`rollout`](super::rollout) (the buffer
//! and the workers that step the envs), [`loss`](super::loss) (ratio, clipped surrogate,
//! value loss, entropy, teacher term), [`gradients`](super::gradients) (chunks in parallel,
//! global-norm clipping, the optimizer step), [`mixture`](crate::policy::mixture) (the policy's
//! density on the host), [`seeding`](super::seeding).
//!
//! 1. **Rollout** ([`Ppo::collect_rollout`]): `num_envs` envs, split into contiguous slices
//!    over `threads` workers. Each worker owns its slice and an inference copy of the model
//!    (`model.valid()`), and per step does one batched forward for its envs, samples actions,
//!    steps the envs. Observations are normalized with the statistics frozen at the start of
//!    the rollout; the statistics are updated after it with every raw observation seen.
//!    Episode seeds come from `(run seed, env index, episode number)`, action noise from one
//!    RNG per env, so results do not depend on scheduling. (Measured against the alternative,
//!    one forward for all envs then parallel env steps behind two barriers per step, see
//!    [`bench`](super::bench): equal on one thread, and per-worker inference is faster on two,
//!    e.g. 34k vs 30k env steps/s with 50 us env steps, 0.78M vs 0.29M with free ones.)
//! 2. **Rewards**: scaled by the running std of the discounted return (updated with this
//!    rollout's returns first), clipped to ±10. A step that hit the time limit
//!    (`Done::Truncated`) gets `gamma * V(final obs)` added: the episode is cut, not over.
//!    `Done::Terminated` adds nothing.
//! 3. **GAE** ([`compute_gae`]): advantages with `gamma`, `gae_lambda`; returns = advantages +
//!    values.
//! 4. **Update** ([`Ppo::update`]): `epochs` passes over the shuffled batch in minibatches;
//!    per minibatch: advantage normalization, clipped surrogate, (clipped) value loss, entropy
//!    bonus, backward, global gradient-norm clipping, Adam step at the (linearly annealed)
//!    learning rate. A minibatch's gradient is computed in row chunks, in parallel on the
//!    worker threads, and summed in chunk order.
//! 5. **Teacher term** (optional, `ppo.teacher_coef` > 0; not in CleanRL): during the rollout
//!    each env also writes what its teacher would do in the state the policy saw
//!    ([`Env::teacher_action`], e.g. a scripted controller), and the loss adds
//!    `coef * mean((mean action - teacher action)^2)`: DAgger-style imitation on the policy's
//!    own states, with `coef` annealed linearly to 0 over `ppo.teacher_fraction` of training
//!    from `ppo.teacher_fade_start` (fraction 0: constant). A mixture policy (`policy.mixture_components` > 1) fits it
//!    winner-takes-all: the nearest component's squared difference plus the cross-entropy of
//!    the weights on that component; its teacher is shown the drawn component's mean, or the
//!    most probable one's (`ppo.teacher_follows`). With `ppo.teacher_mirror` the rollout also
//!    stores each state's mirror image ([`Env::mirror`]) with the mirrored teacher action, and
//!    the term is the mean over both. With `ppo.teacher_memory` = M > 0 the taught states of
//!    the last M rollouts are kept ([`TeacherMemory`]); each minibatch draws as many of them
//!    as it has rows, and the term is the mean of this rollout's part and theirs.
//!    While the teacher is at full weight, `ppo.taught_policy_gradient` weights the clipped
//!    surrogate (0: imitation alone, as DAgger, while the value function learns).
//!
//! Anything non-finite (observation, reward, loss, gradient) stops training with
//! [`RlError::NonFinite`]. With the same seed and thread count, runs are bit-identical.

use burn::optim::{AdamConfig, ModuleOptimizer};
use burn::prelude::*;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::backend;
use super::env::{Env, EpisodeInfo, ObservationSpec};
use super::error::RlError;
use super::gradients::minibatch_step;
use super::loss::{LossCoefs, LossStats, Minibatch};
use super::networks::{ActorCritic, Architecture};
use super::normalizer::{Moments, ObsNormalizer, RewardScaler, CLIP};
use super::rollout::{
    non_finite, run_worker, EnvSlot, EnvSlotState, Rollout, RolloutCtx, WorkerReport,
};
use super::seeding::{episode_seed, rng_for, RngState};
use super::teacher_memory::TeacherMemory;
use crate::config::learning::{PolicyConfig, PpoConfig};
use crate::profile::{self, Section};
use crate::validate::ConfigError;

/// Generalized advantage estimation over an env-major rollout. `rewards` already include the
/// truncation bootstrap.
pub fn compute_gae(r: &mut Rollout, gamma: f64, lambda: f64) {
    let t_len = r.steps;
    for e in 0..r.envs {
        let mut last_gae = 0f64;
        for t in (0..t_len).rev() {
            let k = e * t_len + t;
            let next_value = if t + 1 == t_len {
                r.last_values[e]
            } else {
                r.values[k + 1]
            } as f64;
            let not_done = 1.0 - r.dones[k] as f64;
            let delta = r.rewards[k] as f64 + gamma * next_value * not_done - r.values[k] as f64;
            last_gae = delta + gamma * lambda * not_done * last_gae;
            r.advantages[k] = last_gae as f32;
            r.returns[k] = (last_gae + r.values[k] as f64) as f32;
        }
    }
}

/// One row of `metrics.csv`. Episode statistics are over the episodes that ended during the
/// update's rollout (`None` if none did).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Metrics {
    pub update: u64,
    pub steps: u64,
    pub wall_time_s: f64,
    pub mean_return: Option<f64>,
    pub success_rate: Option<f64>,
    pub collision_rate: Option<f64>,
    pub mean_episode_length: Option<f64>,
    pub policy_loss: f64,
    pub value_loss: f64,
    pub entropy: f64,
    pub approx_kl: f64,
    pub clip_fraction: f64,
    pub explained_variance: Option<f64>,
    pub learning_rate: f64,
    pub steps_per_s: f64,
    /// Mean squared difference from the teacher's actions (0 without a teacher; absent from
    /// checkpoints and metrics written before the teacher term).
    #[serde(default)]
    pub teacher_loss: f64,
    /// Episodes that ended during the update's rollout: what the episode statistics are
    /// over (absent, so 0, from metrics written before this column).
    #[serde(default)]
    pub episodes: u64,
}

/// Everything a checkpoint must hold to continue a run, besides weights and optimizer state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResumeState {
    pub updates: u64,
    pub steps: u64,
    pub update_rng: RngState,
    pub envs: Vec<EnvSlotState>,
}

/// The PPO trainer: model, optimizer, normalizers, envs, buffers and counters.
pub struct Ppo<E: Env> {
    pub cfg: PpoConfig,
    pub arch: Architecture,
    pub seed: u64,
    /// Resolved worker thread count.
    pub threads: usize,
    model: Option<ActorCritic>,
    pub optim: ModuleOptimizer,
    pub obs_norm: ObsNormalizer,
    pub reward_scaler: RewardScaler,
    slots: Vec<EnvSlot<E>>,
    update_rng: ChaCha8Rng,
    pub rollout: Rollout,
    minibatch: Minibatch,
    indices: Vec<usize>,
    /// Taught states of the last `ppo.teacher_memory` rollouts.
    teacher_memory: TeacherMemory,
    /// Updates done and env steps taken so far.
    pub updates: u64,
    pub steps: u64,
}

fn check_specs<E: Env>(envs: &[E]) -> Result<(ObservationSpec, usize), RlError> {
    let first = envs
        .first()
        .ok_or_else(|| RlError::Env("no environments".into()))?;
    let (spec, act) = (first.observation_spec(), first.action_size());
    for (i, e) in envs.iter().enumerate() {
        if e.observation_spec() != spec || e.action_size() != act {
            return Err(RlError::Env(format!(
                "env {i} has observation {:?} and action size {}, env 0 has {spec:?} and {act}",
                e.observation_spec(),
                e.action_size()
            )));
        }
    }
    if act == 0 || spec.size() == 0 {
        return Err(RlError::Env(format!(
            "empty observation {spec:?} or action size {act}"
        )));
    }
    Ok((spec, act))
}

impl<E: Env> Ppo<E> {
    /// A fresh trainer: weights initialized from `seed`, envs reset, the observation
    /// normalizer seeded with the first observations.
    pub fn new(
        policy: &PolicyConfig,
        cfg: &PpoConfig,
        seed: u64,
        envs: Vec<E>,
    ) -> Result<Self, RlError> {
        let mut ppo = Self::build(policy, cfg, seed, envs)?;
        ppo.reset_envs()?;
        let mut first = Moments::new(ppo.arch.observation.normalized());
        for slot in &ppo.slots {
            first.push(ppo.obs_norm.state(&slot.obs));
        }
        ppo.obs_norm.update(&first);
        Ok(ppo)
    }

    /// Everything but the env resets (shared by [`Ppo::new`] and resuming).
    pub(crate) fn build(
        policy: &PolicyConfig,
        cfg: &PpoConfig,
        seed: u64,
        envs: Vec<E>,
    ) -> Result<Self, RlError> {
        policy.validate()?;
        cfg.validate()?;
        let (spec, act) = check_specs(&envs)?;
        if cfg.teacher_mirror && !envs[0].mirror(&mut vec![0.0; spec.size()], &mut vec![0.0; act]) {
            return Err(RlError::Config(ConfigError {
                key: "ppo.teacher_mirror".into(),
                rule: "needs a mirror-symmetric task (a motion task with motion.mirror = true)"
                    .into(),
            }));
        }
        let model = policy.init(spec, act, seed, &backend::train_device())?;
        let optim = AdamConfig::new().with_epsilon(1e-5).init();
        let offset = spec.grid_len();
        let slots = envs
            .into_iter()
            .enumerate()
            .map(|(index, env)| EnvSlot {
                env,
                index,
                obs: vec![0.0; spec.size()],
                rng: rng_for(seed, 1 + index as u64),
                episodes: 0,
                discounted_return: 0.0,
            })
            .collect();
        Ok(Self {
            arch: Architecture {
                observation: spec,
                action_size: act,
                policy: policy.clone(),
            },
            threads: backend::resolve_threads(cfg.threads),
            model: Some(model),
            optim,
            obs_norm: ObsNormalizer::new(cfg.normalize_obs, offset, spec.normalized()),
            reward_scaler: RewardScaler::new(cfg.normalize_reward),
            slots,
            update_rng: rng_for(seed, 0),
            rollout: Rollout::new(
                cfg.num_envs,
                cfg.rollout_steps,
                spec.size(),
                act,
                cfg.teacher_mirror,
                if cfg.teacher_cost_temperature_m > 0.0 {
                    policy.mixture_components.max(1)
                } else {
                    0
                },
            ),
            minibatch: Minibatch::default(),
            indices: (0..cfg.batch_size()).collect(),
            teacher_memory: TeacherMemory::new(
                cfg.teacher_memory,
                cfg.batch_size(),
                spec.size(),
                act,
                cfg.teacher_mirror,
            ),
            updates: 0,
            steps: 0,
            cfg: cfg.clone(),
            seed,
        })
    }

    pub fn model(&self) -> &ActorCritic {
        self.model.as_ref().expect("model present between steps")
    }

    pub(crate) fn set_model(&mut self, model: ActorCritic) {
        self.model = Some(model);
    }

    pub fn resume_state(&self) -> ResumeState {
        ResumeState {
            updates: self.updates,
            steps: self.steps,
            update_rng: RngState::of(&self.update_rng),
            envs: self
                .slots
                .iter()
                .map(|s| EnvSlotState {
                    rng: RngState::of(&s.rng),
                    episodes: s.episodes,
                })
                .collect(),
        }
    }

    pub(crate) fn restore(&mut self, state: &ResumeState) -> Result<(), String> {
        if state.envs.len() != self.slots.len() {
            return Err(format!(
                "checkpoint has {} envs, ppo.num_envs is {}",
                state.envs.len(),
                self.slots.len()
            ));
        }
        self.updates = state.updates;
        self.steps = state.steps;
        self.update_rng = state.update_rng.restore()?;
        for (slot, s) in self.slots.iter_mut().zip(&state.envs) {
            slot.rng = s.rng.restore()?;
            slot.episodes = s.episodes;
        }
        Ok(())
    }

    /// Starts a new episode in every env (next seeds from each env's counter).
    pub fn reset_envs(&mut self) -> Result<(), RlError> {
        for slot in &mut self.slots {
            let seed = episode_seed(self.seed, slot.index, slot.episodes);
            slot.episodes += 1;
            slot.discounted_return = 0.0;
            slot.env.reset(seed, &mut slot.obs);
            non_finite("reset observation", slot.index, &slot.obs).map_err(|what| {
                RlError::NonFinite {
                    what,
                    update: self.updates + 1,
                }
            })?;
        }
        Ok(())
    }

    /// Learning rate of the next update: linear decay from `learning_rate` to 0 if annealed;
    /// `untaught_learning_rate` once a teacher has faded out.
    pub fn learning_rate(&self) -> f64 {
        if let Some(lr) = self.cfg.untaught_learning_rate {
            if self.cfg.teacher_faded(self.progress()) {
                return lr;
            }
        }
        if self.cfg.anneal_lr {
            let frac = 1.0 - self.updates as f64 / self.cfg.num_updates() as f64;
            self.cfg.learning_rate * frac.max(0.0)
        } else {
            self.cfg.learning_rate
        }
    }

    /// The teacher weight of the next update ([`PpoConfig::teacher_weight`]).
    pub fn teacher_coef(&self) -> f64 {
        self.cfg.teacher_weight(self.progress())
    }

    /// The share of training done before the next update.
    fn progress(&self) -> f64 {
        self.updates as f64 / self.cfg.num_updates().max(1) as f64
    }

    /// Steps 1-3: fills `self.rollout` (scaled rewards, advantages, returns) and returns the
    /// episodes that ended.
    pub fn collect_rollout(&mut self) -> Result<Vec<EpisodeInfo>, RlError> {
        let update = self.updates + 1;
        let model = self.model().valid();
        let log_std = model.policy.log_std_values();
        let ctx = RolloutCtx {
            model: &model,
            obs_norm: &self.obs_norm,
            std: log_std.iter().map(|l| l.exp()).collect(),
            inv_std: log_std.iter().map(|l| (-l).exp()).collect(),
            log_std_sum: log_std.iter().sum(),
            gamma: self.cfg.gamma,
            steps: self.cfg.rollout_steps,
            seed: self.seed,
            device: backend::device(),
            teach: self.teacher_coef() > 0.0,
            labelled: (0..self.slots.len())
                .map(|env| self.cfg.labels(env, self.updates))
                .collect(),
            mirror: self.teacher_coef() > 0.0 && self.cfg.teacher_mirror,
            teacher_follows: self.cfg.teacher_follows,
            cost_temperature: self.cfg.teacher_cost_temperature_m as f32,
        };
        let progress = self.updates as f32 / self.cfg.num_updates().max(1) as f32;
        for slot in &mut self.slots {
            slot.env.set_training_progress(progress);
        }
        let envs = self.slots.len();
        let workers = self.threads.min(envs).max(1);
        let counts: Vec<usize> = (0..workers)
            .map(|w| envs * (w + 1) / workers - envs * w / workers)
            .collect();
        let slices = self.rollout.split(&counts);
        let reports: Vec<Result<WorkerReport, String>> = if workers == 1 {
            slices
                .into_iter()
                .map(|out| run_worker(&ctx, &mut self.slots, out))
                .collect()
        } else {
            let mut slot_chunks = Vec::with_capacity(workers);
            let mut rest = &mut self.slots[..];
            for &c in &counts {
                let (head, tail) = rest.split_at_mut(c);
                slot_chunks.push(head);
                rest = tail;
            }
            std::thread::scope(|s| {
                let handles: Vec<_> = slot_chunks
                    .into_iter()
                    .zip(slices)
                    .map(|(slots, out)| {
                        let ctx = &ctx;
                        s.spawn(move || run_worker(ctx, slots, out))
                    })
                    .collect();
                handles
                    .into_iter()
                    .map(|h| h.join().expect("rollout worker panicked"))
                    .collect()
            })
        };
        let mut obs_moments = Moments::new(self.arch.observation.normalized());
        let mut return_moments = Moments::new(1);
        let mut episodes = Vec::new();
        for report in reports {
            let report = report.map_err(|what| RlError::NonFinite { what, update })?;
            obs_moments.merge(&report.obs_moments);
            return_moments.merge(&report.return_moments);
            episodes.extend(report.episodes);
        }
        self.obs_norm.update(&obs_moments);
        self.reward_scaler.update(&return_moments);
        self.steps += (envs * self.cfg.rollout_steps) as u64;

        // Scale rewards, then add the truncation bootstrap (already in value units).
        let scale = self.reward_scaler.scale();
        let r = &mut self.rollout;
        for k in 0..r.rewards.len() {
            let scaled = if self.reward_scaler.enabled {
                (r.rewards[k] * scale).clamp(-CLIP, CLIP)
            } else {
                r.rewards[k]
            };
            r.rewards[k] = scaled + self.cfg.gamma as f32 * r.bootstrap[k];
        }
        compute_gae(r, self.cfg.gamma, self.cfg.gae_lambda);
        Ok(episodes)
    }

    /// Step 4: the PPO update on the current rollout. Returns mean loss statistics.
    pub fn update(&mut self, lr: f64) -> Result<LossStats, RlError> {
        let coefs = LossCoefs::of(&self.cfg, self.teacher_coef());
        let mb_size = self.cfg.minibatch_size;
        let num_minibatches = self.indices.len() / mb_size;
        let mut total = LossStats::default();
        let mut count = 0usize;
        let mut model = self.model.take().expect("model present");
        // Shuffle from the identity each epoch: the order depends only on the RNG (resumable).
        for _epoch in 0..self.cfg.epochs {
            self.indices
                .iter_mut()
                .enumerate()
                .for_each(|(i, k)| *k = i);
            self.indices.shuffle(&mut self.update_rng);
            let mut epoch_kl = 0.0;
            for m in 0..num_minibatches {
                self.minibatch.gather(
                    &self.rollout,
                    &self.indices[m * mb_size..(m + 1) * mb_size],
                    coefs.teacher_coef > 0.0,
                    coefs.teacher_coef > 0.0 && self.cfg.teacher_mirror,
                );
                if coefs.teacher_coef > 0.0 {
                    self.teacher_memory.sample(
                        mb_size,
                        &mut self.update_rng,
                        &mut self.minibatch.memory,
                    );
                } else {
                    self.minibatch.memory.clear();
                }
                let step = minibatch_step(
                    model,
                    &mut self.optim,
                    &self.minibatch,
                    coefs,
                    self.cfg.max_grad_norm,
                    lr,
                    self.threads,
                );
                let (next, stats, _norm) = match step {
                    Ok(v) => v,
                    Err((model, what)) => {
                        self.model = Some(model);
                        return Err(RlError::NonFinite {
                            what,
                            update: self.updates + 1,
                        });
                    }
                };
                model = next;
                total += stats;
                epoch_kl += stats.approx_kl;
                count += 1;
            }
            if let Some(target) = self.cfg.target_kl {
                if epoch_kl / num_minibatches as f64 > target {
                    break;
                }
            }
        }
        self.model = Some(model);
        if coefs.teacher_coef > 0.0 {
            self.teacher_memory.push(&self.rollout);
        }
        let n = count.max(1) as f64;
        Ok(LossStats {
            loss: total.loss / n,
            policy_loss: total.policy_loss / n,
            value_loss: total.value_loss / n,
            entropy: total.entropy / n,
            approx_kl: total.approx_kl / n,
            clip_fraction: total.clip_fraction / n,
            teacher_loss: total.teacher_loss / n,
        })
    }

    /// One whole PPO iteration (rollout + update). `wall_time_s` of the returned row is the
    /// iteration's own duration; the driver replaces it with the run's total.
    pub fn iterate(&mut self) -> Result<Metrics, RlError> {
        let start = std::time::Instant::now();
        let lr = self.learning_rate();
        let episodes = self.collect_rollout()?;
        let stats = profile::time(Section::Update, || self.update(lr))?;
        self.updates += 1;
        let seconds = start.elapsed().as_secs_f64();
        let n = episodes.len() as f64;
        let mean = |f: &dyn Fn(&EpisodeInfo) -> f64| {
            (n > 0.0).then(|| episodes.iter().map(f).sum::<f64>() / n)
        };
        Ok(Metrics {
            update: self.updates,
            steps: self.steps,
            wall_time_s: seconds,
            mean_return: mean(&|e| e.episode_return as f64),
            success_rate: mean(&|e| e.success as u8 as f64),
            collision_rate: mean(&|e| e.collision as u8 as f64),
            mean_episode_length: mean(&|e| e.steps as f64),
            policy_loss: stats.policy_loss,
            value_loss: stats.value_loss,
            entropy: stats.entropy,
            approx_kl: stats.approx_kl,
            clip_fraction: stats.clip_fraction,
            teacher_loss: stats.teacher_loss,
            explained_variance: explained_variance(&self.rollout.values, &self.rollout.returns),
            learning_rate: lr,
            steps_per_s: self.rollout.values.len() as f64 / seconds,
            episodes: episodes.len() as u64,
        })
    }
}

/// `1 - Var(returns - values) / Var(returns)`; `None` if the returns are constant.
pub fn explained_variance(values: &[f32], returns: &[f32]) -> Option<f64> {
    let n = returns.len() as f64;
    let var = |it: &mut dyn Iterator<Item = f64>| {
        let v: Vec<f64> = it.collect();
        let m = v.iter().sum::<f64>() / n;
        v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n
    };
    let var_y = var(&mut returns.iter().map(|&r| r as f64));
    if var_y == 0.0 {
        return None;
    }
    let var_res = var(&mut returns.iter().zip(values).map(|(&r, &v)| (r - v) as f64));
    Some(1.0 - var_res / var_y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gae_bootstraps_truncation_but_not_termination() {
        // One env, 3 steps: step 0 terminated, step 1 ordinary, step 2 last of the rollout.
        let mut r = Rollout::new(1, 3, 1, 1, false, 0);
        r.values = vec![1.0, 2.0, 3.0];
        r.rewards = vec![1.0, 0.5, 0.25];
        r.dones = vec![1.0, 0.0, 0.0];
        r.last_values = vec![4.0];
        compute_gae(&mut r, 0.9, 1.0);
        // t=2: delta = 0.25 + 0.9*4 - 3 = 0.85
        // t=1: delta = 0.5 + 0.9*3 - 2 = 1.2; adv = 1.2 + 0.9*0.85 = 1.965
        // t=0: terminated: delta = 1 - 1 = 0, no carry.
        let want = [0.0f32, 1.965, 0.85];
        for (a, w) in r.advantages.iter().zip(want) {
            assert!((a - w).abs() < 1e-5, "{:?}", r.advantages);
        }
    }
}
