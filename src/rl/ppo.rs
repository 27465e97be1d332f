//! Proximal Policy Optimization, in the order CleanRL's `ppo_continuous_action.py` runs it:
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
//!    own states, with `coef` annealed linearly to 0 at `ppo.teacher_fraction` of training
//!    (0: constant). A mixture policy (`policy.mixture_components` > 1) fits it
//!    winner-takes-all: the nearest component's squared difference plus the cross-entropy of
//!    the weights on that component; its teacher is shown the drawn component's mean, or the
//!    most probable one's (`ppo.teacher_follows`). With `ppo.teacher_mirror` the rollout also
//!    stores each state's mirror image ([`Env::mirror`]) with the mirrored teacher action, and
//!    the term is the mean over both. With `ppo.teacher_memory` = M > 0 the taught states of
//!    the last M rollouts are kept ([`TeacherMemory`]); each minibatch draws as many of them
//!    as it has rows, and the term is the mean of this rollout's part and theirs.
//!
//! Anything non-finite (observation, reward, loss, gradient) stops training with
//! [`RlError::NonFinite`]. With the same seed and thread count, runs are bit-identical.

use std::ops::Range;

use burn::module::{ModuleVisitor, Param};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::backend;
use super::config::{PolicyConfig, PpoConfig, TeacherFollows};
use super::env::{Done, Env, EpisodeInfo, ObservationSpec};
use super::error::RlError;
use super::mixture::{draw_component, likeliest};
use super::networks::{ActorCritic, Architecture};
use super::normalizer::{Moments, ObsNormalizer, RewardScaler, CLIP};
use super::teacher_memory::{TaughtStates, TeacherMemory};
use crate::profile::{self, Section};

const LOG_2PI: f32 = 1.837_877_1; // ln(2 pi)

// ---------------------------------------------------------------------------------------------
// Seeds and RNG state
// ---------------------------------------------------------------------------------------------

fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Seed of episode number `episode` of env `env` in a run seeded `seed`.
pub fn episode_seed(seed: u64, env: usize, episode: u64) -> u64 {
    splitmix64(splitmix64(seed ^ 0x5EED_0000_E715_0DE5) ^ splitmix64((env as u64) << 40 ^ episode))
}

/// The RNG of purpose `stream` (0 = minibatch shuffling, 1 + i = action noise of env i).
fn rng_for(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(splitmix64(seed));
    rng.set_stream(stream);
    rng
}

/// A ChaCha8 RNG's exact position, for checkpoints.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RngState {
    /// 32-byte seed, hex.
    pub seed: String,
    pub stream: u64,
    /// Word position (u128), decimal.
    pub word_pos: String,
}

impl RngState {
    pub fn of(rng: &ChaCha8Rng) -> Self {
        let seed = rng.get_seed().iter().map(|b| format!("{b:02x}")).collect();
        Self {
            seed,
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos().to_string(),
        }
    }

    pub fn restore(&self) -> Result<ChaCha8Rng, String> {
        let bad = || format!("bad RNG state {self:?}");
        if self.seed.len() != 64 {
            return Err(bad());
        }
        let mut seed = [0u8; 32];
        for (i, b) in seed.iter_mut().enumerate() {
            *b = u8::from_str_radix(&self.seed[2 * i..2 * i + 2], 16).map_err(|_| bad())?;
        }
        let mut rng = ChaCha8Rng::from_seed(seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(self.word_pos.parse().map_err(|_| bad())?);
        Ok(rng)
    }
}

// ---------------------------------------------------------------------------------------------
// Per-env state and the rollout buffer
// ---------------------------------------------------------------------------------------------

/// One environment and what the trainer keeps for it.
pub struct EnvSlot<E> {
    pub env: E,
    pub index: usize,
    /// The current raw observation.
    pub obs: Vec<f32>,
    /// Action noise.
    pub rng: ChaCha8Rng,
    /// Episodes started so far (the next episode's seed index).
    pub episodes: u64,
    /// Running discounted return, for reward scaling.
    discounted_return: f64,
}

/// Resumable per-env state (the env itself is reset on resume).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvSlotState {
    pub rng: RngState,
    pub episodes: u64,
}

/// One rollout, env-major: sample `k = env * steps + t`.
pub struct Rollout {
    pub envs: usize,
    pub steps: usize,
    pub obs_dim: usize,
    pub act_dim: usize,
    /// Normalized observations the policy acted on, `[k, obs_dim]`.
    pub obs: Vec<f32>,
    /// Sampled (unclipped) actions, `[k, act_dim]`.
    pub actions: Vec<f32>,
    pub logprobs: Vec<f32>,
    pub values: Vec<f32>,
    /// Raw env rewards, then (after [`Ppo::collect_rollout`]) scaled ones.
    pub rewards: Vec<f32>,
    /// 1 if the episode ended at this step.
    pub dones: Vec<f32>,
    /// `V(final obs)` on `Truncated` steps, else 0.
    pub bootstrap: Vec<f32>,
    /// `V(obs after the last step)`, `[env]`.
    pub last_values: Vec<f32>,
    pub advantages: Vec<f32>,
    pub returns: Vec<f32>,
    /// The env's teacher action in each state, `[k, act_dim]` (only with `ppo.teacher_coef`).
    pub teacher_actions: Vec<f32>,
    /// 1 where the env had a teacher action.
    pub teacher_mask: Vec<f32>,
    /// With `ppo.teacher_mirror` (else empty): each state's mirror image (normalized),
    /// `[k, obs_dim]`, and the mirror of its teacher action, `[k, act_dim]`.
    pub mirrored_obs: Vec<f32>,
    pub mirrored_teacher_actions: Vec<f32>,
}

impl Rollout {
    pub fn new(envs: usize, steps: usize, obs_dim: usize, act_dim: usize, mirror: bool) -> Self {
        let n = envs * steps;
        let mirrored = if mirror { n } else { 0 };
        Self {
            envs,
            steps,
            obs_dim,
            act_dim,
            obs: vec![0.0; n * obs_dim],
            actions: vec![0.0; n * act_dim],
            logprobs: vec![0.0; n],
            values: vec![0.0; n],
            rewards: vec![0.0; n],
            dones: vec![0.0; n],
            bootstrap: vec![0.0; n],
            last_values: vec![0.0; envs],
            advantages: vec![0.0; n],
            returns: vec![0.0; n],
            teacher_actions: vec![0.0; n * act_dim],
            teacher_mask: vec![0.0; n],
            mirrored_obs: vec![0.0; mirrored * obs_dim],
            mirrored_teacher_actions: vec![0.0; mirrored * act_dim],
        }
    }

    /// Splits the buffers into disjoint per-worker views, `counts[w]` envs each.
    fn split(&mut self, counts: &[usize]) -> Vec<RolloutSlice<'_>> {
        let (t, od, ad) = (self.steps, self.obs_dim, self.act_dim);
        let (mut obs, mut act, mut lp, mut val) = (
            &mut self.obs[..],
            &mut self.actions[..],
            &mut self.logprobs[..],
            &mut self.values[..],
        );
        let (mut rew, mut done, mut boot, mut last) = (
            &mut self.rewards[..],
            &mut self.dones[..],
            &mut self.bootstrap[..],
            &mut self.last_values[..],
        );
        let (mut teach, mut mask) = (&mut self.teacher_actions[..], &mut self.teacher_mask[..]);
        let (mut m_obs, mut m_teach) = (
            &mut self.mirrored_obs[..],
            &mut self.mirrored_teacher_actions[..],
        );
        // Rows per sample of the mirror buffers: as the others, or 0 when they are empty.
        let (mirror_od, mirror_ad) = if m_obs.is_empty() { (0, 0) } else { (od, ad) };
        let mut out = Vec::with_capacity(counts.len());
        for &n in counts {
            let (o, o_rest) = obs.split_at_mut(n * t * od);
            let (a, a_rest) = act.split_at_mut(n * t * ad);
            let (l, l_rest) = lp.split_at_mut(n * t);
            let (v, v_rest) = val.split_at_mut(n * t);
            let (r, r_rest) = rew.split_at_mut(n * t);
            let (d, d_rest) = done.split_at_mut(n * t);
            let (b, b_rest) = boot.split_at_mut(n * t);
            let (lv, lv_rest) = last.split_at_mut(n);
            let (ta, ta_rest) = teach.split_at_mut(n * t * ad);
            let (tm, tm_rest) = mask.split_at_mut(n * t);
            (teach, mask) = (ta_rest, tm_rest);
            let (mo, mo_rest) = m_obs.split_at_mut(n * t * mirror_od);
            let (mt, mt_rest) = m_teach.split_at_mut(n * t * mirror_ad);
            (m_obs, m_teach) = (mo_rest, mt_rest);
            out.push(RolloutSlice {
                obs: o,
                actions: a,
                logprobs: l,
                values: v,
                rewards: r,
                dones: d,
                bootstrap: b,
                last_values: lv,
                teacher_actions: ta,
                teacher_mask: tm,
                mirrored_obs: mo,
                mirrored_teacher_actions: mt,
            });
            (obs, act, lp, val, rew, done, boot, last) = (
                o_rest, a_rest, l_rest, v_rest, r_rest, d_rest, b_rest, lv_rest,
            );
        }
        out
    }
}

/// A worker's part of the rollout buffer.
struct RolloutSlice<'a> {
    obs: &'a mut [f32],
    actions: &'a mut [f32],
    logprobs: &'a mut [f32],
    values: &'a mut [f32],
    rewards: &'a mut [f32],
    dones: &'a mut [f32],
    bootstrap: &'a mut [f32],
    last_values: &'a mut [f32],
    teacher_actions: &'a mut [f32],
    teacher_mask: &'a mut [f32],
    mirrored_obs: &'a mut [f32],
    mirrored_teacher_actions: &'a mut [f32],
}

/// What a worker reports besides the buffer contents.
struct WorkerReport {
    /// Raw state observations seen (for the observation normalizer).
    obs_moments: Moments,
    /// Discounted returns seen (for the reward scaler).
    return_moments: Moments,
    episodes: Vec<EpisodeInfo>,
}

/// Settings shared by all workers of one rollout.
struct RolloutCtx<'a> {
    model: &'a ActorCritic,
    obs_norm: &'a ObsNormalizer,
    std: Vec<f32>,
    inv_std: Vec<f32>,
    log_std_sum: f32,
    gamma: f64,
    steps: usize,
    seed: u64,
    device: Device,
    /// Ask the envs for teacher actions...
    teach: bool,
    /// ... of these envs (by index) in this rollout (`ppo.teacher_label_fraction`).
    labelled: Vec<bool>,
    /// ... and mirror each state and its teacher action.
    mirror: bool,
    /// Which component's mean a mixture shows its teacher.
    teacher_follows: TeacherFollows,
}

fn non_finite(what: &str, env: usize, values: &[f32]) -> Result<(), String> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(format!("{what} of env {env} (element {i} = {})", values[i])),
    }
}

/// A tensor's values, row-major, on the host.
pub(crate) fn host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_into_vec::<f32>().expect("f32")
}

/// `log sum_k w_k exp(-|(a - mean_k) / std|^2 / 2)`: a mixture's log-density of `action`
/// without the `- sum(log std) - d/2 ln(2 pi)` its components share. `means` is
/// `[K * act]`, `log_weights` `[K]`. A running log-sum-exp, so no buffer.
fn mixture_log_prob(action: &[f32], means: &[f32], log_weights: &[f32], inv_std: &[f32]) -> f32 {
    let ad = action.len();
    let (mut max, mut sum) = (f32::NEG_INFINITY, 0f32);
    for (c, lw) in log_weights.iter().enumerate() {
        let sq: f32 = (0..ad)
            .map(|j| ((action[j] - means[c * ad + j]) * inv_std[j]).powi(2))
            .sum();
        let term = lw - 0.5 * sq;
        if term > max {
            sum = sum * (max - term).exp() + 1.0;
            max = term;
        } else {
            sum += (term - max).exp();
        }
    }
    max + sum.ln()
}

/// Steps one worker's envs for a whole rollout.
fn run_worker<E: Env>(
    ctx: &RolloutCtx<'_>,
    slots: &mut [EnvSlot<E>],
    out: RolloutSlice<'_>,
) -> Result<WorkerReport, String> {
    let n = slots.len();
    let (od, ad) = (slots[0].obs.len(), ctx.std.len());
    let state_dim = od - ctx.obs_norm.offset;
    let mut report = WorkerReport {
        obs_moments: Moments::new(state_dim),
        return_moments: Moments::new(1),
        episodes: Vec::new(),
    };
    let mut batch = vec![0f32; n * od];
    let mut truncated: Vec<usize> = Vec::new(); // sample indices k
    let mut final_obs: Vec<f32> = Vec::new();
    let mut mirrored_raw = vec![0f32; if ctx.mirror { od } else { 0 }];
    let kc = ctx.model.policy.components();
    // -> the components' means `[rows, K * act]`, log mixture weights `[rows, K]` (empty for
    // one Gaussian) and values `[rows]`.
    let forward = |rows: &[f32], rows_n: usize| -> (Vec<f32>, Vec<f32>, Vec<f32>) {
        let _inference = profile::Span::start(Section::Inference);
        let x = Tensor::<2>::from_data(TensorData::new(rows.to_vec(), [rows_n, od]), &ctx.device);
        let (means, log_weights) = ctx.model.policy.heads(x.clone());
        let log_weights = log_weights.map(host).unwrap_or_default();
        (host(means), log_weights, host(ctx.model.value.forward(x)))
    };
    let value_only = |rows: Vec<f32>, rows_n: usize| -> Vec<f32> {
        let _inference = profile::Span::start(Section::Inference);
        let x = Tensor::<2>::from_data(TensorData::new(rows, [rows_n, od]), &ctx.device);
        host(ctx.model.value.forward(x))
    };

    for t in 0..ctx.steps {
        // Normalize the current observations (frozen statistics) and record them.
        for (i, slot) in slots.iter().enumerate() {
            let k = i * ctx.steps + t;
            let row = &mut out.obs[k * od..(k + 1) * od];
            ctx.obs_norm.normalize(&slot.obs, row);
            batch[i * od..(i + 1) * od].copy_from_slice(row);
            report.obs_moments.push(ctx.obs_norm.state(&slot.obs));
        }
        let (means, log_weights, value) = forward(&batch, n);

        truncated.clear();
        final_obs.clear();
        for (i, slot) in slots.iter_mut().enumerate() {
            let k = i * ctx.steps + t;
            // A mixture first draws its component c ~ w; then a = mean_c + std * eps.
            let means_i = &means[i * kc * ad..(i + 1) * kc * ad];
            let (log_weights_i, c) = if kc == 1 {
                (&[][..], 0)
            } else {
                let lw = &log_weights[i * kc..(i + 1) * kc];
                (lw, draw_component(lw, slot.rng.random()))
            };
            let mean = &means_i[c * ad..(c + 1) * ad];
            let action = &mut out.actions[k * ad..(k + 1) * ad];
            let mut sq = 0f32;
            for j in 0..ad {
                let eps: f32 = slot.rng.sample(StandardNormal);
                action[j] = mean[j] + ctx.std[j] * eps;
                sq += eps * eps;
            }
            // log pi(a) = -|eps|^2/2 - sum(log std) - d/2 ln(2 pi) for one Gaussian.
            let density = if kc == 1 {
                -0.5 * sq
            } else {
                mixture_log_prob(action, means_i, log_weights_i, &ctx.inv_std)
            };
            out.logprobs[k] = density - ctx.log_std_sum - 0.5 * ad as f32 * LOG_2PI;
            out.values[k] = value[i];
            if ctx.teach && !ctx.labelled[slot.index] {
                out.teacher_mask[k] = 0.0;
            } else if ctx.teach {
                // The teacher sees where the policy leans: the drawn component's mean, or
                // the most probable one's (`ppo.teacher_follows`).
                let lean = match ctx.teacher_follows {
                    TeacherFollows::Likeliest if kc > 1 => {
                        let best = likeliest(log_weights_i);
                        &means_i[best * ad..(best + 1) * ad]
                    }
                    _ => mean,
                };
                let _teacher = profile::Span::start(Section::Teacher);
                let teacher = &mut out.teacher_actions[k * ad..(k + 1) * ad];
                let has = slot.env.teacher_action(lean, teacher);
                out.teacher_mask[k] = if has { 1.0 } else { 0.0 };
                if ctx.mirror && has {
                    mirrored_raw.copy_from_slice(&slot.obs);
                    let answer = &mut out.mirrored_teacher_actions[k * ad..(k + 1) * ad];
                    answer.copy_from_slice(teacher);
                    // (An env that cannot mirror this state gives the state itself.)
                    if !slot.env.mirror(&mut mirrored_raw, answer) {
                        mirrored_raw.copy_from_slice(&slot.obs);
                        answer.copy_from_slice(teacher);
                    }
                    let row = &mut out.mirrored_obs[k * od..(k + 1) * od];
                    ctx.obs_norm.normalize(&mirrored_raw, row);
                }
            }

            let step = profile::time(Section::EnvStep, || slot.env.step(action, &mut slot.obs));
            non_finite("observation", slot.index, &slot.obs)?;
            non_finite("reward", slot.index, &[step.reward])?;
            out.rewards[k] = step.reward;
            out.bootstrap[k] = 0.0;
            slot.discounted_return = slot.discounted_return * ctx.gamma + step.reward as f64;
            report.return_moments.push(&[slot.discounted_return as f32]);

            out.dones[k] = if step.done == Done::No { 0.0 } else { 1.0 };
            if step.done == Done::No {
                continue;
            }
            report.episodes.extend(step.episode);
            if step.done == Done::Truncated {
                // Bootstrap from the final observation (normalized like the others).
                let start = final_obs.len();
                final_obs.resize(start + od, 0.0);
                ctx.obs_norm.normalize(&slot.obs, &mut final_obs[start..]);
                truncated.push(k);
            }
            slot.discounted_return = 0.0;
            let seed = episode_seed(ctx.seed, slot.index, slot.episodes);
            slot.episodes += 1;
            profile::time(Section::EnvReset, || slot.env.reset(seed, &mut slot.obs));
            non_finite("reset observation", slot.index, &slot.obs)?;
        }
        if !truncated.is_empty() {
            let v = value_only(std::mem::take(&mut final_obs), truncated.len());
            for (&k, v) in truncated.iter().zip(v) {
                out.bootstrap[k] = v;
            }
        }
    }

    // Values of the observations after the last step, to bootstrap the rollout's end.
    for (i, slot) in slots.iter().enumerate() {
        ctx.obs_norm
            .normalize(&slot.obs, &mut batch[i * od..(i + 1) * od]);
    }
    let v = value_only(batch, n);
    out.last_values.copy_from_slice(&v);
    Ok(report)
}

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

// ---------------------------------------------------------------------------------------------
// The loss
// ---------------------------------------------------------------------------------------------

/// Coefficients of the PPO loss.
#[derive(Debug, Clone, Copy)]
pub struct LossCoefs {
    pub clip_coef: f32,
    pub clip_vloss: bool,
    pub ent_coef: f32,
    pub vf_coef: f32,
    /// This update's teacher weight (see [`Ppo::teacher_coef`]).
    pub teacher_coef: f32,
}

impl LossCoefs {
    pub fn of(cfg: &PpoConfig, teacher_coef: f64) -> Self {
        Self {
            clip_coef: cfg.clip_coef as f32,
            clip_vloss: cfg.clip_vloss,
            ent_coef: cfg.ent_coef as f32,
            vf_coef: cfg.vf_coef as f32,
            teacher_coef: teacher_coef as f32,
        }
    }
}

/// A minibatch on the host. Advantages are normalized over the whole minibatch.
#[derive(Debug, Clone, Default)]
pub struct Minibatch {
    pub obs_dim: usize,
    pub act_dim: usize,
    pub obs: Vec<f32>,
    pub actions: Vec<f32>,
    pub logprobs: Vec<f32>,
    pub advantages: Vec<f32>,
    pub returns: Vec<f32>,
    pub values: Vec<f32>,
    /// Empty unless the update has a teacher term.
    pub teacher_actions: Vec<f32>,
    pub teacher_mask: Vec<f32>,
    /// Rows the teacher labelled (`teacher_mask` 1).
    pub labelled: usize,
    /// Empty unless the teacher term also fits mirror images (`ppo.teacher_mirror`): the
    /// mirror of each labelled row, in row order...
    pub mirrored_obs: Vec<f32>,
    pub mirrored_teacher_actions: Vec<f32>,
    /// ... and, for each row, how many labelled rows come before it (one more entry for the
    /// end), so that rows `a..b` have mirrors `mirrored_before[a]..mirrored_before[b]`.
    pub mirrored_before: Vec<usize>,
    /// Taught states of earlier rollouts (`ppo.teacher_memory`), as many rows as the
    /// minibatch, or empty.
    pub memory: TaughtStates,
}

impl Minibatch {
    pub fn len(&self) -> usize {
        self.logprobs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.logprobs.is_empty()
    }

    /// Gathers rows `idx` of the rollout (buffers are reused), the teacher's actions only
    /// with `teach`, and the mirror images only with `mirror` too.
    fn gather(&mut self, r: &Rollout, idx: &[usize], teach: bool, mirror: bool) {
        let (od, ad) = (r.obs_dim, r.act_dim);
        self.obs_dim = od;
        self.act_dim = ad;
        self.obs.clear();
        self.actions.clear();
        self.logprobs.clear();
        self.advantages.clear();
        self.returns.clear();
        self.values.clear();
        self.teacher_actions.clear();
        self.teacher_mask.clear();
        self.mirrored_obs.clear();
        self.mirrored_teacher_actions.clear();
        self.mirrored_before.clear();
        self.labelled = 0;
        for &k in idx {
            self.obs.extend_from_slice(&r.obs[k * od..(k + 1) * od]);
            self.actions
                .extend_from_slice(&r.actions[k * ad..(k + 1) * ad]);
            self.logprobs.push(r.logprobs[k]);
            self.advantages.push(r.advantages[k]);
            self.returns.push(r.returns[k]);
            self.values.push(r.values[k]);
            if teach {
                self.teacher_actions
                    .extend_from_slice(&r.teacher_actions[k * ad..(k + 1) * ad]);
                self.teacher_mask.push(r.teacher_mask[k]);
            }
            let labelled = teach && r.teacher_mask[k] > 0.0;
            if teach && mirror {
                self.mirrored_before.push(self.labelled);
            }
            if labelled && mirror {
                self.mirrored_obs
                    .extend_from_slice(&r.mirrored_obs[k * od..(k + 1) * od]);
                self.mirrored_teacher_actions
                    .extend_from_slice(&r.mirrored_teacher_actions[k * ad..(k + 1) * ad]);
            }
            self.labelled += labelled as usize;
        }
        if teach && mirror {
            self.mirrored_before.push(self.labelled);
        }
        // Advantage normalization (unbiased std, as torch's `.std()`).
        let n = idx.len() as f64;
        let mean = self.advantages.iter().map(|&a| a as f64).sum::<f64>() / n;
        let var = self
            .advantages
            .iter()
            .map(|&a| (a as f64 - mean).powi(2))
            .sum::<f64>()
            / (n - 1.0).max(1.0);
        let inv = 1.0 / (var.sqrt() + 1e-8);
        self.advantages
            .iter_mut()
            .for_each(|a| *a = ((*a as f64 - mean) * inv) as f32);
    }
}

/// Sums over a chunk, each already divided by the minibatch size (so chunks add up to means).
#[derive(Debug, Clone, Copy, Default)]
pub struct LossStats {
    pub loss: f64,
    pub policy_loss: f64,
    pub value_loss: f64,
    pub entropy: f64,
    pub approx_kl: f64,
    pub clip_fraction: f64,
    /// Mean squared difference from the teacher's actions (0 without a teacher).
    pub teacher_loss: f64,
}

impl std::ops::AddAssign for LossStats {
    fn add_assign(&mut self, o: Self) {
        self.loss += o.loss;
        self.policy_loss += o.policy_loss;
        self.value_loss += o.value_loss;
        self.entropy += o.entropy;
        self.approx_kl += o.approx_kl;
        self.clip_fraction += o.clip_fraction;
        self.teacher_loss += o.teacher_loss;
    }
}

fn tensor1(v: &[f32], device: &Device) -> Tensor<1> {
    Tensor::from_data(TensorData::new(v.to_vec(), [v.len()]), device)
}

fn tensor2(v: &[f32], cols: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(v.to_vec(), [v.len() / cols, cols]), device)
}

/// The PPO loss of rows `rows` of the minibatch, as a sum divided by the minibatch size
/// (so the chunks of a minibatch add up to its mean loss), and its gradient.
pub fn chunk_gradients(
    model: &ActorCritic,
    mb: &Minibatch,
    rows: Range<usize>,
    c: LossCoefs,
    device: &Device,
) -> (GradientsParams, LossStats) {
    let (od, ad) = (mb.obs_dim, mb.act_dim);
    let n = rows.len();
    let scale = 1.0 / mb.len() as f32;
    let obs = tensor2(&mb.obs[rows.start * od..rows.end * od], od, device);
    let actions = tensor2(&mb.actions[rows.start * ad..rows.end * ad], ad, device);
    let old_logprob = tensor1(&mb.logprobs[rows.clone()], device);
    let advantages = tensor1(&mb.advantages[rows.clone()], device);
    let returns = tensor1(&mb.returns[rows.clone()], device);
    let old_values = tensor1(&mb.values[rows.clone()], device);

    // New log-probabilities of the taken actions, and the entropy, of N(mean, exp(log_std)^2)
    // or of the mixture sum_k w_k N(mean_k, exp(log_std)^2).
    let kc = model.policy.components();
    let (means, log_weights) = model.policy.heads(obs.clone());
    let means = means.reshape([n, kc, ad]);
    let log_std = model.policy.log_std.val();
    let z = (actions.unsqueeze_dim::<3>(1) - means.clone())
        * log_std.clone().neg().exp().unsqueeze::<3>();
    // -|z_k|^2 / 2 per component, `[n, K]`.
    let half_sq = z.square().sum_dim(2).reshape([n, kc]).mul_scalar(-0.5);
    let shared = log_std.clone().sum() + 0.5 * ad as f32 * LOG_2PI;
    let gaussian_entropy = (log_std + 0.5 * (1.0 + LOG_2PI)).sum(); // the same for every state
    let mut entropy_term = gaussian_entropy * (n as f32 * scale);
    let density = match &log_weights {
        None => half_sq,
        Some(lw) => {
            // log sum_k exp(log w_k - |z_k|^2 / 2), shifted by its (constant) max.
            let terms = half_sq + lw.clone();
            let max = terms.clone().max_dim(1).detach();
            // The mixture's entropy has no closed form: this is its upper bound, the
            // components' entropy plus the mixture weights' (the state's mean).
            entropy_term = entropy_term - (lw.clone().exp() * lw.clone()).sum() * scale;
            (terms - max.clone()).exp().sum_dim(1).log() + max
        }
    };
    let new_logprob = density.reshape([n]) - shared;

    // Clipped surrogate objective.
    let log_ratio = new_logprob - old_logprob;
    let ratio = log_ratio.clone().exp();
    let pg_loss1 = -advantages.clone() * ratio.clone();
    let pg_loss2 = -advantages * ratio.clone().clamp(1.0 - c.clip_coef, 1.0 + c.clip_coef);
    let policy_loss = pg_loss1.max_pair(pg_loss2).sum() * scale;

    // Value loss, optionally clipped around the rollout's predictions.
    let new_values = model.value.forward(obs);
    let v_loss_unclipped = (new_values.clone() - returns.clone()).square();
    let v_loss = if c.clip_vloss {
        let v_clipped =
            old_values.clone() + (new_values - old_values).clamp(-c.clip_coef, c.clip_coef);
        v_loss_unclipped.max_pair((v_clipped - returns).square())
    } else {
        v_loss_unclipped
    };
    let value_loss = v_loss.sum() * (0.5 * scale);

    let mut loss =
        policy_loss.clone() - entropy_term.clone() * c.ent_coef + value_loss.clone() * c.vf_coef;

    // Teacher term: squared difference between the policy's mean and the teacher's action,
    // averaged over the minibatch and the action's dimensions (states without a teacher
    // action add 0). A mixture learns it winner-takes-all: only the component nearest the
    // teacher moves to it, and the weights learn (cross-entropy) which component that was,
    // so a teacher that dodges left in some states and right in others like them trains two
    // components instead of their average. The reported `teacher_loss` is, in both cases, the
    // deterministic action's squared difference (the most probable component's).
    // With mirror images (`ppo.teacher_mirror`), the term is the mean over the states and
    // their mirrors.
    let teacher_loss = if c.teacher_coef > 0.0 {
        // The fit of rows `rows` of `obs` (and `teacher`, the answers).
        let fit_on = |obs: &[f32], teacher: &[f32], rows: Range<usize>| {
            let n = rows.len();
            let obs = tensor2(&obs[rows.start * od..rows.end * od], od, device);
            let teacher = tensor2(&teacher[rows.start * ad..rows.end * ad], ad, device);
            let (means, log_weights) = model.policy.heads(obs);
            teacher_fit(means.reshape([n, kc, ad]), log_weights, teacher).0
        };
        // A mean over the labelled rows (`ppo.teacher_label_fraction`: all of them at 1).
        let taught_scale = 1.0 / mb.labelled.max(1) as f32;
        let mask = tensor1(&mb.teacher_mask[rows.clone()], device);
        let masked = |t: Tensor<2>| (t.reshape([n]) * mask.clone()).sum() * taught_scale;
        let teacher = tensor2(
            &mb.teacher_actions[rows.start * ad..rows.end * ad],
            ad,
            device,
        );
        let (fit, reported) = teacher_fit(means, log_weights, teacher);
        let mut term = masked(fit);
        if !mb.mirrored_before.is_empty() {
            let mirrored = mb.mirrored_before[rows.start]..mb.mirrored_before[rows.end];
            let mirrored_sum = if mirrored.is_empty() {
                Tensor::zeros([1], device)
            } else {
                let fit = fit_on(&mb.mirrored_obs, &mb.mirrored_teacher_actions, mirrored);
                fit.sum() * taught_scale
            };
            term = (term + mirrored_sum) * 0.5;
        }
        // Earlier rollouts' states (every one taught), weighted as much as this rollout's.
        let memory = &mb.memory;
        if !memory.is_empty() {
            let fit_all = |obs: &[f32], teacher: &[f32]| fit_on(obs, teacher, rows.clone());
            let mut remembered = fit_all(&memory.obs, &memory.teacher_actions).sum() * scale;
            if !memory.mirrored_obs.is_empty() {
                let mirrored = fit_all(&memory.mirrored_obs, &memory.mirrored_teacher_actions);
                remembered = (remembered + mirrored.sum() * scale) * 0.5;
            }
            term = (term + remembered) * 0.5;
        }
        loss = loss + term * c.teacher_coef;
        masked(reported)
    } else {
        Tensor::zeros([1], device)
    };

    // Diagnostics (no gradient): approx KL (k3 estimator) and the fraction of clipped ratios.
    let approx_kl = ((ratio.clone().detach() - 1.0) - log_ratio.detach()).sum() * scale;
    let clipped = (ratio.detach() - 1.0)
        .abs()
        .greater_elem(c.clip_coef)
        .float()
        .sum()
        * scale;
    let stats = Tensor::cat(
        vec![
            loss.clone().detach(),
            policy_loss.detach(),
            value_loss.detach(),
            entropy_term.detach(),
            approx_kl,
            clipped,
            teacher_loss,
        ],
        0,
    )
    .into_data()
    .try_into_vec::<f32>()
    .expect("f32 stats");
    let stats = LossStats {
        loss: stats[0] as f64,
        policy_loss: stats[1] as f64,
        value_loss: stats[2] as f64,
        entropy: stats[3] as f64,
        approx_kl: stats[4] as f64,
        clip_fraction: stats[5] as f64,
        teacher_loss: stats[6] as f64,
    };
    (GradientsParams::from_grads(loss.backward(), model), stats)
}

/// The teacher term's per-state fit `[n, 1]` of the components' means `[n, K, act]` to the
/// teacher's actions `[n, act]` (one Gaussian: the squared difference per action number; a
/// mixture: the nearest component's plus the weights' cross-entropy on it), and the reported
/// squared difference of the most probable component `[n, 1]` (no gradient).
fn teacher_fit(
    means: Tensor<3>,
    log_weights: Option<Tensor<2>>,
    teacher: Tensor<2>,
) -> (Tensor<2>, Tensor<2>) {
    let [n, kc, ad] = means.dims();
    let sq = (means - teacher.unsqueeze_dim::<3>(1))
        .square()
        .sum_dim(2)
        .reshape([n, kc])
        .div_scalar(ad as f32);
    match log_weights {
        None => (sq.clone(), sq.detach()),
        Some(lw) => {
            let (nearest, winner) = sq.clone().min_dim_with_indices(1);
            let cross_entropy = -lw.clone().gather(1, winner);
            let reported = sq.detach().gather(1, lw.detach().argmax(1));
            (nearest + cross_entropy, reported)
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Gradient plumbing: sum the chunks, global-norm clipping
// ---------------------------------------------------------------------------------------------

/// Sums every parameter's gradient over the chunks (in chunk order) and its squared L2 norm.
struct SumGradients<'a> {
    parts: &'a mut [GradientsParams],
    sum: GradientsParams,
    squared_norm: f64,
}

impl ModuleVisitor for SumGradients<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let mut total: Option<Tensor<D>> = None;
        for part in self.parts.iter_mut() {
            if let Some(g) = part.remove::<D>(param.id) {
                total = Some(match total {
                    None => g,
                    Some(t) => t + g,
                });
            }
        }
        if let Some(t) = total {
            self.squared_norm += t.clone().square().sum().into_scalar::<f32>() as f64;
            self.sum.register(param.id, t);
        }
    }
}

/// Multiplies every gradient by `factor`.
struct ScaleGradients<'a> {
    grads: &'a mut GradientsParams,
    factor: f32,
}

impl ModuleVisitor for ScaleGradients<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.remove::<D>(param.id) {
            self.grads.register(param.id, g.mul_scalar(self.factor));
        }
    }
}

/// How a minibatch is cut into chunks. Conv nets: chunks of <= 256 rows (measured: larger
/// chunks fall out of cache and run 1.4x slower per sample). MLPs: one chunk up to 4096 rows
/// (each chunk has a fixed overhead). Chunks are spread over the threads only when each gets
/// enough rows to pay for the thread (measured: >= 128 rows for the conv net, >= 2048 for the
/// 2x32 MLP, below which two threads were slower than one).
pub fn chunk_ranges(rows: usize, has_encoder: bool, threads: usize) -> Vec<Range<usize>> {
    let (max_rows, min_rows_per_thread) = if has_encoder {
        (256, 128)
    } else {
        (4096, 2048)
    };
    let parallel = threads.min(rows / min_rows_per_thread);
    let chunks = rows.div_ceil(max_rows).max(parallel).max(1);
    (0..chunks)
        .map(|c| rows * c / chunks..rows * (c + 1) / chunks)
        .collect()
}

/// One gradient step on a minibatch: chunked (parallel) gradients, their sum, global-norm
/// clipping to `max_grad_norm`, an Adam step. Returns the updated model, the loss stats and
/// the gradient norm before clipping; on a non-finite loss or gradient, the untouched model
/// and what was non-finite.
#[allow(clippy::result_large_err)]
pub fn minibatch_step(
    model: ActorCritic,
    optim: &mut ModuleOptimizer,
    mb: &Minibatch,
    coefs: LossCoefs,
    max_grad_norm: f64,
    lr: f64,
    threads: usize,
) -> Result<(ActorCritic, LossStats, f64), (ActorCritic, String)> {
    let device = backend::train_device();
    let chunks = chunk_ranges(mb.len(), model.policy.encoder.is_some(), threads);
    let workers = threads.min(chunks.len()).max(1);
    let mut results: Vec<Option<(GradientsParams, LossStats)>> =
        (0..chunks.len()).map(|_| None).collect();
    if workers == 1 {
        for (c, range) in chunks.iter().enumerate() {
            results[c] = Some(chunk_gradients(&model, mb, range.clone(), coefs, &device));
        }
    } else {
        std::thread::scope(|s| {
            let handles: Vec<_> = (0..workers)
                .map(|w| {
                    // Each worker gets its own autodiff leaves (same ParamIds): burn-autodiff
                    // deadlocks when two threads record graphs on shared leaves.
                    let (model, chunks, device) = (model.valid().train(), &chunks, device.clone());
                    s.spawn(move || {
                        (w..chunks.len())
                            .step_by(workers)
                            .map(|c| {
                                (
                                    c,
                                    chunk_gradients(&model, mb, chunks[c].clone(), coefs, &device),
                                )
                            })
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            for h in handles {
                for (c, r) in h.join().expect("gradient worker panicked") {
                    results[c] = Some(r);
                }
            }
        });
    }
    let mut stats = LossStats::default();
    let mut parts = Vec::with_capacity(results.len());
    for (g, s) in results.into_iter().flatten() {
        stats += s;
        parts.push(g);
    }
    if !stats.loss.is_finite() {
        return Err((model, format!("loss ({})", stats.loss)));
    }
    let mut sum = SumGradients {
        parts: &mut parts,
        sum: GradientsParams::new(),
        squared_norm: 0.0,
    };
    model.visit(&mut sum);
    let (mut grads, norm) = (sum.sum, sum.squared_norm.sqrt());
    if !norm.is_finite() {
        return Err((model, format!("gradient (norm {norm})")));
    }
    // torch.nn.utils.clip_grad_norm_: scale by max_norm / (norm + 1e-6) when that is < 1.
    let clip = max_grad_norm / (norm + 1e-6);
    if clip < 1.0 {
        model.visit(&mut ScaleGradients {
            grads: &mut grads,
            factor: clip as f32,
        });
    }
    Ok((optim.step(lr, model, grads), stats, norm))
}

// ---------------------------------------------------------------------------------------------
// The trainer
// ---------------------------------------------------------------------------------------------

/// One row of `metrics.csv`. Episode statistics are over the episodes that ended during the
/// update's rollout (`None` if none did).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
    /// Mean squared difference from the teacher's actions (0 without a teacher; absent from
    /// checkpoints written before the teacher term).
    #[serde(default)]
    pub teacher_loss: f64,
    pub explained_variance: Option<f64>,
    pub learning_rate: f64,
    pub steps_per_s: f64,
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
        let mut first = Moments::new(ppo.arch.observation.state);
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
        policy.validate().map_err(RlError::Config)?;
        cfg.validate().map_err(RlError::Config)?;
        let (spec, act) = check_specs(&envs)?;
        if cfg.teacher_mirror && !envs[0].mirror(&mut vec![0.0; spec.size()], &mut vec![0.0; act]) {
            return Err(RlError::Config(
                "ppo.teacher_mirror needs a mirror-symmetric task (a motion task with motion.mirror = true)".into(),
            ));
        }
        let model = policy
            .init(spec, act, seed, &backend::train_device())
            .map_err(RlError::Config)?;
        let optim = AdamConfig::new().with_epsilon(1e-5).init();
        let offset = spec.size() - spec.state;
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
            obs_norm: ObsNormalizer::new(cfg.normalize_obs, offset, spec.state),
            reward_scaler: RewardScaler::new(cfg.normalize_reward),
            slots,
            update_rng: rng_for(seed, 0),
            rollout: Rollout::new(
                cfg.num_envs,
                cfg.rollout_steps,
                spec.size(),
                act,
                cfg.teacher_mirror,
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

    /// Learning rate of the next update: linear decay from `learning_rate` to 0 if annealed.
    pub fn learning_rate(&self) -> f64 {
        if self.cfg.anneal_lr {
            let frac = 1.0 - self.updates as f64 / self.cfg.num_updates() as f64;
            self.cfg.learning_rate * frac.max(0.0)
        } else {
            self.cfg.learning_rate
        }
    }

    /// The teacher weight of the next update: `teacher_coef`, falling linearly to 0 at
    /// `teacher_fraction` of training (constant when that is 0).
    pub fn teacher_coef(&self) -> f64 {
        if self.cfg.teacher_fraction == 0.0 {
            return self.cfg.teacher_coef;
        }
        let progress = self.updates as f64 / self.cfg.num_updates().max(1) as f64;
        self.cfg.teacher_coef * (1.0 - progress / self.cfg.teacher_fraction).max(0.0)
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
        let mut obs_moments = Moments::new(self.arch.observation.state);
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
    fn mixture_density_and_draws() {
        // Two components in 1-D, weights 0.25 / 0.75, std 0.5, at a = 1:
        // z = (1 - 0) / 0.5 = 2 and (1 - 1) / 0.5 = 0.
        let (w, inv_std) = ([0.25f32.ln(), 0.75f32.ln()], [2.0]);
        let got = mixture_log_prob(&[1.0], &[0.0, 1.0], &w, &inv_std);
        let want = (0.25 * (-2.0f32).exp() + 0.75).ln();
        assert!((got - want).abs() < 1e-6, "{got} vs {want}");
        // Either order of the components gives the same density.
        let swapped = mixture_log_prob(&[1.0], &[1.0, 0.0], &[w[1], w[0]], &inv_std);
        assert!((swapped - want).abs() < 1e-6);
        // One component: the Gaussian's -z^2/2.
        assert!((mixture_log_prob(&[1.0], &[0.0], &[0.0], &inv_std) + 2.0).abs() < 1e-6);
    }

    #[test]
    fn gae_bootstraps_truncation_but_not_termination() {
        // One env, 3 steps: step 0 terminated, step 1 ordinary, step 2 last of the rollout.
        let mut r = Rollout::new(1, 3, 1, 1, false);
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

    #[test]
    fn rng_state_round_trips() {
        let mut rng = rng_for(3, 7);
        let _: u64 = rng.random();
        let state = RngState::of(&rng);
        let mut back = state.restore().unwrap();
        assert_eq!(rng.random::<u64>(), back.random::<u64>());
    }

    #[test]
    fn chunks_cover_the_minibatch() {
        for (rows, enc, threads) in [
            (512, false, 2),
            (1024, true, 1),
            (100, false, 8),
            (4096, false, 1),
        ] {
            let c = chunk_ranges(rows, enc, threads);
            assert_eq!(c.first().unwrap().start, 0);
            assert_eq!(c.last().unwrap().end, rows);
            assert!(c.windows(2).all(|w| w[0].end == w[1].start));
        }
    }
}
