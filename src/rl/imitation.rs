//! How closely a policy network can fit its teacher, apart from PPO.
//!
//! Training imitates the teacher on the policy's own states while PPO pulls on the same
//! weights, so a `teacher_loss` that stays high does not say which is to blame: the network,
//! the data, or a teacher whose answers its observation cannot explain (a teacher that sees
//! more than the policy). This experiment takes PPO out:
//!
//! 1. **Collect.** The teacher drives every env (each answer following its own previous one,
//!    as [`Env::teacher_action`] allows), its actions perturbed by Gaussian noise of
//!    `noise_std` so the states spread as a policy's exploring rollouts do. Each state keeps
//!    its observation and the teacher's answer there. Every `held_out_every`-th episode of an
//!    env is held out.
//! 2. **Fit.** The network of `[policy]` is trained on the other states by the training's own
//!    minibatch step ([`minibatch_step`]) with only the teacher term (PPO's and the value's
//!    coefficients at zero), for `epochs` passes, observations normalized with the statistics
//!    of all collected states.
//!    With `mirror`, every training state's mirror image ([`Env::mirror`]) is added too.
//! 3. **Measure**, after every epoch, the mean squared difference per action number on
//!    training states and on held-out ones, of the deterministic action (as `teacher_loss`)
//!    and, for a mixture, of the component nearest the teacher.
//!
//! A low training loss with a high held-out one points at too little data; both high, at
//! answers the observation does not determine.

use burn::prelude::*;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::Serialize;
use std::fmt;
use std::time::Instant;

use super::backend;
use super::env::{Done, Env};
use super::gradients::minibatch_step;
use super::loss::{LossCoefs, Minibatch};
use super::networks::GaussianPolicy;
use super::normalizer::{Moments, ObsNormalizer, RunningMeanStd};
use super::rollout::host;
use super::seeding::episode_seed;
use crate::config::learning::PolicyConfig;

/// What to collect and how to fit.
#[derive(Debug, Clone, Serialize)]
pub struct FitTeacherOptions {
    /// Steps to take, over all envs (states where the teacher has no answer are not kept).
    pub states: usize,
    pub epochs: usize,
    pub minibatch_size: usize,
    pub learning_rate: f64,
    pub max_grad_norm: f64,
    /// Standard deviation of the noise added to the teacher's actions while it drives.
    pub noise_std: f32,
    /// Every this-many-th episode of each env is held out (>= 2).
    pub held_out_every: usize,
    pub seed: u64,
    /// Gradient workers (0: every core); collection uses one thread per env group.
    pub threads: usize,
    /// Normalize the state part of observations (as `ppo.normalize_obs`).
    pub normalize_obs: bool,
    /// Add the mirror ([`Env::mirror`]) of every training state, with the mirrored answer.
    pub mirror: bool,
}

impl Default for FitTeacherOptions {
    fn default() -> Self {
        Self {
            states: 50_000,
            epochs: 20,
            minibatch_size: 1024,
            learning_rate: 1e-3,
            max_grad_norm: 0.5,
            noise_std: 0.6,
            held_out_every: 5,
            seed: 0,
            threads: 0,
            normalize_obs: true,
            mirror: false,
        }
    }
}

/// Losses after one epoch (mean squared difference per action number).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct FitTeacherEpoch {
    pub epoch: usize,
    pub train_loss: f64,
    pub held_out_loss: f64,
    /// Of the component nearest the teacher (equal to the above for one Gaussian).
    pub train_nearest_loss: f64,
    pub held_out_nearest_loss: f64,
}

/// Result of [`fit_teacher`].
#[derive(Debug, Clone, Serialize)]
pub struct FitTeacherReport {
    pub options: FitTeacherOptions,
    pub mixture_components: usize,
    /// Training states, mirrored copies included.
    pub train_states: usize,
    pub mirrored_states: usize,
    pub held_out_states: usize,
    /// Episodes the noisy teacher finished while collecting, and the share it reached the goal.
    pub episodes: usize,
    pub success_rate: f64,
    /// The same losses of the untrained network, for scale.
    pub initial: FitTeacherEpoch,
    pub epochs: Vec<FitTeacherEpoch>,
    pub collect_s: f64,
    pub fit_s: f64,
}

impl fmt::Display for FitTeacherReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{} training ({} of them mirrored) and {} held-out states from {} episodes of the teacher with noise {} \
             (success {:.3}); collected in {:.0} s, fitted in {:.0} s",
            self.train_states,
            self.mirrored_states,
            self.held_out_states,
            self.episodes,
            self.options.noise_std,
            self.success_rate,
            self.collect_s,
            self.fit_s
        )?;
        writeln!(
            f,
            "mean squared difference per action number ({} component(s); nearest: the \
             component nearest the teacher)",
            self.mixture_components
        )?;
        writeln!(
            f,
            "{:>5} {:>10} {:>10} {:>16} {:>16}",
            "epoch", "train", "held-out", "train nearest", "held-out nearest"
        )?;
        for e in std::iter::once(&self.initial).chain(&self.epochs) {
            writeln!(
                f,
                "{:>5} {:>10.4} {:>10.4} {:>16.4} {:>16.4}",
                e.epoch,
                e.train_loss,
                e.held_out_loss,
                e.train_nearest_loss,
                e.held_out_nearest_loss
            )?;
        }
        Ok(())
    }
}

/// Collected states: raw observations, the teacher's answers, and which are held out.
struct Dataset {
    obs_dim: usize,
    act_dim: usize,
    obs: Vec<f32>,
    teacher: Vec<f32>,
    held_out: Vec<bool>,
    mirrored: usize,
    episodes: usize,
    successes: usize,
}

impl Dataset {
    fn new(obs_dim: usize, act_dim: usize) -> Self {
        Self {
            obs_dim,
            act_dim,
            obs: vec![],
            teacher: vec![],
            held_out: vec![],
            mirrored: 0,
            episodes: 0,
            successes: 0,
        }
    }

    fn len(&self) -> usize {
        self.held_out.len()
    }

    fn append(&mut self, other: Dataset) {
        self.obs.extend_from_slice(&other.obs);
        self.teacher.extend_from_slice(&other.teacher);
        self.held_out.extend_from_slice(&other.held_out);
        self.mirrored += other.mirrored;
        self.episodes += other.episodes;
        self.successes += other.successes;
    }
}

/// Runs the experiment on `envs` (which must have a teacher) with the network of `policy`.
pub fn fit_teacher<E: Env>(
    envs: Vec<E>,
    policy: &PolicyConfig,
    opts: &FitTeacherOptions,
) -> Result<FitTeacherReport, String> {
    if envs.is_empty() || opts.states == 0 || opts.epochs == 0 || opts.minibatch_size == 0 {
        return Err("fit_teacher needs envs, states, epochs and a minibatch size".into());
    }
    if opts.held_out_every < 2 {
        return Err("held_out_every must be >= 2".into());
    }
    let spec = envs[0].observation_spec();
    let act_dim = envs[0].action_size();
    let threads = backend::resolve_threads(opts.threads).min(envs.len());

    // 1. Collect, one thread per group of envs.
    let start = Instant::now();
    let per_env = opts.states.div_ceil(envs.len());
    let mut groups: Vec<Vec<(usize, E)>> = (0..threads).map(|_| vec![]).collect();
    for (i, env) in envs.into_iter().enumerate() {
        groups[i % threads].push((i, env));
    }
    let parts: Vec<Result<Dataset, String>> = std::thread::scope(|s| {
        let handles: Vec<_> = groups
            .into_iter()
            .map(|group| s.spawn(move || collect(group, per_env, spec.size(), act_dim, opts)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("collector thread"))
            .collect()
    });
    let mut data = Dataset::new(spec.size(), act_dim);
    for part in parts {
        data.append(part?);
    }
    let collect_s = start.elapsed().as_secs_f64();

    // Observation statistics of every collected state, frozen.
    let offset = spec.grid_len();
    let mut moments = Moments::new(spec.normalized());
    for row in data.obs.chunks(data.obs_dim) {
        moments.push(&row[offset..]);
    }
    let mut stats = RunningMeanStd::new(spec.normalized());
    stats.update(&moments);
    let norm = ObsNormalizer::from_stats(opts.normalize_obs, offset, stats);
    // Normalized in place: the raw observations are not needed again.
    let mut obs = std::mem::take(&mut data.obs);
    let mut raw = vec![0f32; data.obs_dim];
    for row in obs.chunks_mut(data.obs_dim) {
        raw.copy_from_slice(row);
        norm.normalize(&raw, row);
    }
    let (train, held_out): (Vec<usize>, Vec<usize>) =
        (0..data.len()).partition(|&i| !data.held_out[i]);
    if data.len() == 0 {
        return Err(format!(
            "the teacher answered in none of {} steps",
            opts.states
        ));
    }
    if train.is_empty() || held_out.is_empty() {
        return Err(format!(
            "{} states gave {} training and {} held-out states: collect more states",
            data.len(),
            train.len(),
            held_out.len()
        ));
    }
    // Training states measured: as many as are held out, spread over all of them, so both
    // losses are alike in noise.
    let stride = (train.len() / held_out.len()).max(1);
    let train_probe: Vec<usize> = train
        .iter()
        .copied()
        .step_by(stride)
        .take(held_out.len())
        .collect();

    // 2. Fit with the teacher term alone.
    let start = Instant::now();
    let mut model = policy
        .init(spec, act_dim, opts.seed, &backend::train_device())
        .map_err(|e| e.to_string())?;
    let mut optim = burn::optim::AdamConfig::new().with_epsilon(1e-5).init();
    let coefs = LossCoefs {
        clip_coef: 0.2,
        clip_vloss: false,
        ent_coef: 0.0,
        vf_coef: 0.0,
        policy_coef: 1.0,
        teacher_coef: 1.0,
    };
    let measure = |policy: &GaussianPolicy, epoch: usize| {
        let (train_loss, train_nearest_loss) = losses(policy, &obs, &data, &train_probe);
        let (held_out_loss, held_out_nearest_loss) = losses(policy, &obs, &data, &held_out);
        FitTeacherEpoch {
            epoch,
            train_loss,
            held_out_loss,
            train_nearest_loss,
            held_out_nearest_loss,
        }
    };
    let initial = measure(&model.valid().policy, 0);
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed ^ 0xF17);
    let mut order = train.clone();
    let mut mb = Minibatch {
        obs_dim: data.obs_dim,
        act_dim,
        ..Minibatch::default()
    };
    let mut epochs = Vec::with_capacity(opts.epochs);
    for epoch in 1..=opts.epochs {
        order.shuffle(&mut rng);
        for rows in order.chunks(opts.minibatch_size) {
            fill(&mut mb, &obs, &data, rows);
            model = minibatch_step(
                model,
                &mut optim,
                &mb,
                coefs,
                opts.max_grad_norm,
                opts.learning_rate,
                backend::resolve_threads(opts.threads),
            )
            .map_err(|(_, why)| format!("epoch {epoch}: {why}"))?
            .0;
        }
        epochs.push(measure(&model.valid().policy, epoch));
    }
    Ok(FitTeacherReport {
        options: opts.clone(),
        mixture_components: policy.mixture_components,
        train_states: train.len(),
        mirrored_states: data.mirrored,
        held_out_states: held_out.len(),
        episodes: data.episodes,
        success_rate: data.successes as f64 / data.episodes.max(1) as f64,
        initial,
        epochs,
        collect_s,
        fit_s: start.elapsed().as_secs_f64(),
    })
}

/// Steps each env of `group` for `per_env` states with the noisy teacher driving.
fn collect<E: Env>(
    group: Vec<(usize, E)>,
    per_env: usize,
    obs_dim: usize,
    act_dim: usize,
    opts: &FitTeacherOptions,
) -> Result<Dataset, String> {
    let mut data = Dataset::new(obs_dim, act_dim);
    let (mut obs, mut mirrored_obs) = (vec![0f32; obs_dim], vec![0f32; obs_dim]);
    let (mut answer, mut previous, mut action) = (
        vec![0f32; act_dim],
        vec![0f32; act_dim],
        vec![0f32; act_dim],
    );
    for (i, mut env) in group {
        let mut rng = ChaCha8Rng::seed_from_u64(episode_seed(opts.seed, i, u64::MAX));
        let mut episode = 0u64;
        env.reset(episode_seed(opts.seed, i, episode), &mut obs);
        previous.fill(0.0);
        for _ in 0..per_env {
            let held_out = episode % opts.held_out_every as u64 == opts.held_out_every as u64 - 1;
            if env.teacher_action(&previous, &mut answer) {
                data.obs.extend_from_slice(&obs);
                data.teacher.extend_from_slice(&answer);
                data.held_out.push(held_out);
                if opts.mirror && !held_out {
                    mirrored_obs.copy_from_slice(&obs);
                    action.copy_from_slice(&answer);
                    if !env.mirror(&mut mirrored_obs, &mut action) {
                        return Err(
                            "the task is not mirror-symmetric (`motion.mirror` off?)".into()
                        );
                    }
                    data.obs.extend_from_slice(&mirrored_obs);
                    data.teacher.extend_from_slice(&action);
                    data.held_out.push(false);
                    data.mirrored += 1;
                }
            } else {
                // A state without an answer is not kept; the character drifts on noise.
                answer.fill(0.0);
            }
            drive(&mut action, &answer, opts.noise_std, &mut rng);
            previous.copy_from_slice(&answer);
            let step = env.step(&action, &mut obs);
            if step.done != Done::No {
                data.episodes += 1;
                data.successes += step.episode.is_some_and(|e| e.success) as usize;
                episode += 1;
                env.reset(episode_seed(opts.seed, i, episode), &mut obs);
                previous.fill(0.0);
            }
        }
    }
    Ok(data)
}

/// The teacher's answer with exploration noise.
fn drive(action: &mut [f32], answer: &[f32], noise_std: f32, rng: &mut ChaCha8Rng) {
    for (a, &t) in action.iter_mut().zip(answer) {
        *a = t + noise_std * rng.sample::<f32, _>(StandardNormal);
    }
}

/// The minibatch of `rows`: observations and teacher actions; PPO's fields are zero, so its
/// terms have no gradient.
fn fill(mb: &mut Minibatch, obs: &[f32], data: &Dataset, rows: &[usize]) {
    let (od, ad) = (data.obs_dim, data.act_dim);
    mb.obs.clear();
    mb.teacher_actions.clear();
    for &r in rows {
        mb.obs.extend_from_slice(&obs[r * od..(r + 1) * od]);
        mb.teacher_actions
            .extend_from_slice(&data.teacher[r * ad..(r + 1) * ad]);
    }
    let n = rows.len();
    for v in [
        &mut mb.logprobs,
        &mut mb.advantages,
        &mut mb.returns,
        &mut mb.values,
    ] {
        v.clear();
        v.resize(n, 0.0);
    }
    mb.actions.clear();
    mb.actions.resize(n * ad, 0.0);
    mb.teacher_mask.clear();
    mb.teacher_mask.resize(n, 1.0);
    mb.labelled = n;
}

/// Mean squared difference per action number on `rows`: of the deterministic action, and of
/// the component nearest the teacher.
fn losses(policy: &GaussianPolicy, obs: &[f32], data: &Dataset, rows: &[usize]) -> (f64, f64) {
    let (od, ad) = (data.obs_dim, data.act_dim);
    let k = policy.components();
    let device = backend::device();
    let (mut deterministic, mut nearest) = (0.0f64, 0.0f64);
    let mut batch = Vec::new();
    for chunk in rows.chunks(1024) {
        batch.clear();
        for &r in chunk {
            batch.extend_from_slice(&obs[r * od..(r + 1) * od]);
        }
        let x = Tensor::<2>::from_data(TensorData::new(batch.clone(), [chunk.len(), od]), &device);
        let (means, log_weights) = policy.heads(x);
        let means = host(means);
        let best: Vec<f32> = match log_weights {
            Some(lw) => host(lw.argmax(1).float()),
            None => vec![0.0; chunk.len()],
        };
        for (j, &r) in chunk.iter().enumerate() {
            let teacher = &data.teacher[r * ad..(r + 1) * ad];
            let sq = |c: usize| {
                let m = &means[(j * k + c) * ad..(j * k + c + 1) * ad];
                m.iter()
                    .zip(teacher)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f32>()
                    / ad as f32
            };
            deterministic += sq(best[j] as usize) as f64;
            nearest += (0..k).map(sq).fold(f32::INFINITY, f32::min) as f64;
        }
    }
    let n = rows.len() as f64;
    (deterministic / n, nearest / n)
}
