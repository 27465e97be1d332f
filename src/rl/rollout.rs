//! The rollout: per-env state, the rollout buffer, and the worker that steps a slice of the
//! envs for a whole rollout (one batched forward per step, actions sampled, the teacher asked).

use burn::prelude::*;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::env::{Done, Env, EpisodeInfo};
use super::networks::ActorCritic;
use super::normalizer::{Moments, ObsNormalizer};
use super::seeding::{episode_seed, RngState};
use crate::config::learning::TeacherFollows;
use crate::policy::mixture::{likeliest, Mixture};
use crate::profile::{self, Section};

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
    pub(crate) discounted_return: f64,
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
    /// With `ppo.teacher_cost_temperature_m` (else empty): in each labelled state, the share
    /// of a mixture's weight the teacher's costs give each component, `[k, components]`
    /// (a row of zeros where the teacher could not judge them).
    pub teacher_weights: Vec<f32>,
    /// Components per row of `teacher_weights` (0 when it is empty).
    pub weight_components: usize,
}

impl Rollout {
    /// Buffers for `envs` x `steps` samples; `mirror`: room for mirror images;
    /// `weight_components`: room for the teacher's weight targets over that many components
    /// (0: none).
    pub fn new(
        envs: usize,
        steps: usize,
        obs_dim: usize,
        act_dim: usize,
        mirror: bool,
        weight_components: usize,
    ) -> Self {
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
            teacher_weights: vec![0.0; n * weight_components],
            weight_components,
        }
    }

    /// Splits the buffers into disjoint per-worker views, `counts[w]` envs each.
    pub(crate) fn split(&mut self, counts: &[usize]) -> Vec<RolloutSlice<'_>> {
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
        let mut weights = &mut self.teacher_weights[..];
        let kc = self.weight_components;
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
            let (tw, tw_rest) = weights.split_at_mut(n * t * kc);
            weights = tw_rest;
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
                teacher_weights: tw,
            });
            (obs, act, lp, val, rew, done, boot, last) = (
                o_rest, a_rest, l_rest, v_rest, r_rest, d_rest, b_rest, lv_rest,
            );
        }
        out
    }
}

/// A worker's part of the rollout buffer.
pub(crate) struct RolloutSlice<'a> {
    pub(crate) obs: &'a mut [f32],
    pub(crate) actions: &'a mut [f32],
    pub(crate) logprobs: &'a mut [f32],
    pub(crate) values: &'a mut [f32],
    pub(crate) rewards: &'a mut [f32],
    pub(crate) dones: &'a mut [f32],
    pub(crate) bootstrap: &'a mut [f32],
    pub(crate) last_values: &'a mut [f32],
    pub(crate) teacher_actions: &'a mut [f32],
    pub(crate) teacher_mask: &'a mut [f32],
    pub(crate) mirrored_obs: &'a mut [f32],
    pub(crate) mirrored_teacher_actions: &'a mut [f32],
    pub(crate) teacher_weights: &'a mut [f32],
}

/// What a worker reports besides the buffer contents.
pub(crate) struct WorkerReport {
    /// Raw state observations seen (for the observation normalizer).
    pub(crate) obs_moments: Moments,
    /// Discounted returns seen (for the reward scaler).
    pub(crate) return_moments: Moments,
    pub(crate) episodes: Vec<EpisodeInfo>,
}

/// Settings shared by all workers of one rollout.
pub(crate) struct RolloutCtx<'a> {
    pub(crate) model: &'a ActorCritic,
    pub(crate) obs_norm: &'a ObsNormalizer,
    pub(crate) std: Vec<f32>,
    pub(crate) inv_std: Vec<f32>,
    pub(crate) log_std_sum: f32,
    pub(crate) gamma: f64,
    pub(crate) steps: usize,
    pub(crate) seed: u64,
    pub(crate) device: Device,
    /// Ask the envs for teacher actions...
    pub(crate) teach: bool,
    /// ... of these envs (by index) in this rollout (`ppo.teacher_label_fraction`).
    pub(crate) labelled: Vec<bool>,
    /// ... and mirror each state and its teacher action.
    pub(crate) mirror: bool,
    /// Which component's mean a mixture shows its teacher.
    pub(crate) teacher_follows: TeacherFollows,
    /// Ask the teacher what each component would cost, and turn the costs into weight
    /// targets at this temperature (`ppo.teacher_cost_temperature_m`; 0: no).
    pub(crate) cost_temperature: f32,
}

/// Turns the teacher's costs of a mixture's components into the weights it would give them,
/// in place: a softmax of minus cost over `temperature`. Costs that are not finite get none.
pub(crate) fn weights_from_costs(costs: &mut [f32], temperature: f32) {
    let least = costs.iter().copied().fold(f32::INFINITY, f32::min);
    if !least.is_finite() {
        costs.fill(0.0);
        return;
    }
    let mut sum = 0.0;
    for c in costs.iter_mut() {
        *c = if c.is_finite() {
            (-(*c - least) / temperature).exp()
        } else {
            0.0
        };
        sum += *c;
    }
    for c in costs.iter_mut() {
        *c /= sum;
    }
}

pub(crate) fn non_finite(what: &str, env: usize, values: &[f32]) -> Result<(), String> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(format!("{what} of env {env} (element {i} = {})", values[i])),
    }
}

/// A tensor's values, row-major, on the host.
pub(crate) fn host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_into_vec::<f32>().expect("f32")
}

/// Steps one worker's envs for a whole rollout.
pub(crate) fn run_worker<E: Env>(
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
            let means_i = &means[i * kc * ad..(i + 1) * kc * ad];
            let log_weights_i = if kc == 1 {
                &[][..]
            } else {
                &log_weights[i * kc..(i + 1) * kc]
            };
            let policy = Mixture {
                means: means_i,
                log_weights: log_weights_i,
                std: &ctx.std,
                inv_std: &ctx.inv_std,
                log_std_sum: ctx.log_std_sum,
            };
            let action = &mut out.actions[k * ad..(k + 1) * ad];
            let (c, log_prob) = policy.sample(&mut slot.rng, action);
            let mean = &means_i[c * ad..(c + 1) * ad];
            out.logprobs[k] = log_prob;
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
                if ctx.cost_temperature > 0.0 && has && kc > 1 {
                    let target = &mut out.teacher_weights[k * kc..(k + 1) * kc];
                    if slot.env.teacher_costs(means_i, target) {
                        weights_from_costs(target, ctx.cost_temperature);
                    } else {
                        target.fill(0.0);
                    }
                }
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

#[cfg(test)]
mod tests {
    use super::weights_from_costs;

    #[test]
    fn the_teachers_costs_become_weights_that_share_ties_and_drop_hits() {
        // Two dodges a centimetre apart, one a metre worse, one into a box.
        let mut costs = [5.0, 5.01, 6.0, 1005.0];
        weights_from_costs(&mut costs, 0.5);
        assert!((costs.iter().sum::<f32>() - 1.0).abs() < 1e-6, "{costs:?}");
        assert!((costs[0] - costs[1]).abs() < 0.01, "{costs:?}");
        assert!(
            (costs[2] / costs[0] - (-2.0f32).exp()).abs() < 1e-4,
            "{costs:?}"
        );
        assert_eq!(costs[3], 0.0);
        // Nothing judged: no target.
        let mut unknown = [f32::INFINITY; 3];
        weights_from_costs(&mut unknown, 0.5);
        assert_eq!(unknown, [0.0; 3]);
    }
}
