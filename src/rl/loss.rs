//! The PPO loss of one chunk of a minibatch, top to bottom: log-probabilities of the taken
//! actions, the ratio, the clipped surrogate, the (clipped) value loss, the entropy bonus and
//! the teacher term.

use std::ops::Range;

use burn::optim::GradientsParams;
use burn::prelude::*;

use super::networks::ActorCritic;
use super::rollout::Rollout;
use super::teacher_memory::TaughtStates;
use crate::config::learning::PpoConfig;
use crate::policy::mixture::LOG_2PI;

/// Coefficients of the PPO loss.
#[derive(Debug, Clone, Copy)]
pub struct LossCoefs {
    pub clip_coef: f32,
    pub clip_vloss: bool,
    pub ent_coef: f32,
    pub vf_coef: f32,
    /// Weight of the clipped surrogate (1; `ppo.taught_policy_gradient` while the teacher
    /// is at full weight).
    pub policy_coef: f32,
    /// This update's teacher weight (see [`Ppo::teacher_coef`]).
    pub teacher_coef: f32,
}

impl LossCoefs {
    pub fn of(cfg: &PpoConfig, teacher_coef: f64) -> Self {
        let fully_taught = cfg.teacher_coef > 0.0 && teacher_coef >= cfg.teacher_coef;
        Self {
            clip_coef: cfg.clip_coef as f32,
            clip_vloss: cfg.clip_vloss,
            ent_coef: cfg.ent_coef as f32,
            vf_coef: cfg.vf_coef as f32,
            policy_coef: if fully_taught {
                cfg.taught_policy_gradient as f32
            } else {
                1.0
            },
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
    /// Empty unless the teacher judges the components (`ppo.teacher_cost_temperature_m`):
    /// each row's weight targets, `[rows, components]` (zeros: none for that row).
    pub teacher_weights: Vec<f32>,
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
    pub(crate) fn gather(&mut self, r: &Rollout, idx: &[usize], teach: bool, mirror: bool) {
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
        self.teacher_weights.clear();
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
                let kc = r.weight_components;
                self.teacher_weights
                    .extend_from_slice(&r.teacher_weights[k * kc..(k + 1) * kc]);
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

    let mut loss = policy_loss.clone() * c.policy_coef - entropy_term.clone() * c.ent_coef
        + value_loss.clone() * c.vf_coef;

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
            teacher_fit(means.reshape([n, kc, ad]), log_weights, teacher, None).0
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
        // The teacher's judgement of the components, where it gave one.
        let judged = (!mb.teacher_weights.is_empty()).then(|| {
            tensor2(
                &mb.teacher_weights[rows.start * kc..rows.end * kc],
                kc,
                device,
            )
        });
        let (fit, reported) = teacher_fit(means, log_weights, teacher, judged);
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
/// squared difference of the most probable component `[n, 1]` (no gradient). With `judged`
/// (`[n, K]`, rows summing to 1 or all 0) the weights learn a row's judged shares instead of
/// the nearest component, where it has them.
fn teacher_fit(
    means: Tensor<3>,
    log_weights: Option<Tensor<2>>,
    teacher: Tensor<2>,
    judged: Option<Tensor<2>>,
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
            let nearest_entropy = -lw.clone().gather(1, winner);
            let cross_entropy = match judged {
                None => nearest_entropy,
                Some(shares) => {
                    let unjudged = shares.clone().sum_dim(1).neg().add_scalar(1.0);
                    -(lw.clone() * shares).sum_dim(1) + nearest_entropy * unjudged
                }
            };
            let reported = sq.detach().gather(1, lw.detach().argmax(1));
            (nearest + cross_entropy, reported)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn judged_weights_replace_the_nearest_components_cross_entropy_where_given() {
        let device = Device::default();
        // Two states, two components of one number: component 0 nearest the teacher in both.
        let means = Tensor::<3>::from_data(
            TensorData::new(vec![0.0, 2.0, 0.0, 2.0], [2, 2, 1]),
            &device,
        );
        let log_weights = [0.2f32.ln(), 0.8f32.ln()];
        let lw = tensor2(&[log_weights, log_weights].concat(), 2, &device);
        let teacher = tensor2(&[0.1, 0.1], 1, &device);
        // The first state judged all for component 1, the second not judged.
        let judged = tensor2(&[0.0, 1.0, 0.0, 0.0], 2, &device);
        let (fit, _) = teacher_fit(means, Some(lw), teacher, Some(judged));
        let fit = host(fit);
        let nearest_sq = 0.1f32 * 0.1;
        assert!(
            (fit[0] - (nearest_sq - log_weights[1])).abs() < 1e-5,
            "{fit:?}"
        );
        assert!(
            (fit[1] - (nearest_sq - log_weights[0])).abs() < 1e-5,
            "{fit:?}"
        );
    }

    fn host(t: Tensor<2>) -> Vec<f32> {
        t.into_data().try_into_vec::<f32>().unwrap()
    }
}
