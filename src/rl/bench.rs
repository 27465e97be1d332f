//! Throughput of one PPO minibatch update: forward, log-prob, clipped loss, backward, global
//! gradient-norm clipping, Adam step — the same code path training uses
//! ([`minibatch_step`]).
//!
//! Two networks: the default 2x32 tanh MLP on a 17-d observation with a 12-d action (the goal
//! task), and the same with the conv encoder on a 2x16x16 grid + 17-d state. Threads: burn-flex
//! is built without its rayon feature, so every tensor op is single-threaded; "threads" is the
//! number of our gradient workers, each computing one chunk of the minibatch.

use std::fmt;
use std::time::Instant;

use burn::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::Serialize;

use super::backend;
use super::config::{PolicyConfig, PpoConfig};
use super::env::ObservationSpec;
use super::ppo::{minibatch_step, LossCoefs, Minibatch};

/// What to measure.
#[derive(Debug, Clone, Serialize)]
pub struct BenchPpoOptions {
    pub minibatch_sizes: Vec<usize>,
    /// Timed updates per measurement (after 3 warm-up updates).
    pub iterations: usize,
    /// The "all threads" setting (0 = all cores); one thread is always measured too.
    pub threads: usize,
}

impl Default for BenchPpoOptions {
    fn default() -> Self {
        Self {
            minibatch_sizes: vec![PpoConfig::default().minibatch_size],
            iterations: 20,
            threads: 0,
        }
    }
}

/// One measurement.
#[derive(Debug, Clone, Serialize)]
pub struct BenchEntry {
    /// `mlp` or `conv`.
    pub network: String,
    pub observation: ObservationSpec,
    pub action_size: usize,
    /// Trainable parameters (policy + value).
    pub params: usize,
    pub threads: usize,
    pub minibatch_size: usize,
    pub ms_per_update: f64,
    pub samples_per_s: f64,
}

/// Result of [`bench_ppo`].
#[derive(Debug, Clone, Serialize)]
pub struct BenchPpoReport {
    pub entries: Vec<BenchEntry>,
}

impl fmt::Display for BenchPpoReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "PPO minibatch update (forward + loss + backward + clip + Adam)"
        )?;
        writeln!(
            f,
            "{:<6} {:>8} {:>8} {:>10} {:>12} {:>14}",
            "net", "params", "threads", "minibatch", "ms/update", "samples/s"
        )?;
        for e in &self.entries {
            writeln!(
                f,
                "{:<6} {:>8} {:>8} {:>10} {:>12.3} {:>14.0}",
                e.network, e.params, e.threads, e.minibatch_size, e.ms_per_update, e.samples_per_s
            )?;
        }
        Ok(())
    }
}

/// A synthetic minibatch whose actions were sampled from the current policy.
fn synthetic_minibatch(
    model: &super::networks::ActorCritic,
    spec: ObservationSpec,
    act: usize,
    n: usize,
    rng: &mut ChaCha8Rng,
) -> Minibatch {
    let od = spec.size();
    let grid = od - spec.state;
    let mut obs = Vec::with_capacity(n * od);
    for _ in 0..n {
        obs.extend((0..grid).map(|_| if rng.random::<f32>() < 0.2 { 1.0 } else { 0.0 }));
        obs.extend((0..spec.state).map(|_| rng.sample::<f32, _>(StandardNormal)));
    }
    let valid = model.valid();
    let x = Tensor::<2>::from_data(TensorData::new(obs.clone(), [n, od]), &backend::device());
    let mean = valid
        .policy
        .forward(x)
        .into_data()
        .try_into_vec::<f32>()
        .expect("f32");
    let log_std = valid
        .policy
        .log_std
        .val()
        .into_data()
        .try_into_vec::<f32>()
        .expect("f32");
    let (mut actions, mut logprobs) = (Vec::with_capacity(n * act), Vec::with_capacity(n));
    for i in 0..n {
        let mut lp = 0.0;
        for j in 0..act {
            let eps: f32 = rng.sample(StandardNormal);
            actions.push(mean[i * act + j] + log_std[j].exp() * eps);
            lp += -0.5 * eps * eps - log_std[j] - 0.918_938_5;
        }
        logprobs.push(lp);
    }
    let normal = |rng: &mut ChaCha8Rng| {
        (0..n)
            .map(|_| rng.sample::<f32, _>(StandardNormal))
            .collect::<Vec<f32>>()
    };
    Minibatch {
        obs_dim: od,
        act_dim: act,
        obs,
        actions,
        logprobs,
        advantages: normal(rng),
        returns: normal(rng),
        values: normal(rng),
    }
}

/// Measures update throughput for the MLP and the conv net, on one thread and on all.
pub fn bench_ppo(opts: &BenchPpoOptions) -> BenchPpoReport {
    backend::tune_allocator();
    let all = backend::resolve_threads(opts.threads);
    let mut thread_counts = vec![1];
    if all > 1 {
        thread_counts.push(all);
    }
    let nets = [
        (
            "mlp",
            ObservationSpec {
                state: 17,
                grid: None,
            },
        ),
        (
            "conv",
            ObservationSpec {
                state: 17,
                grid: Some([2, 16, 16]),
            },
        ),
    ];
    let cfg = PpoConfig::default();
    let coefs = LossCoefs::of(&cfg);
    let mut entries = Vec::new();
    for (name, spec) in nets {
        for &mb_size in &opts.minibatch_sizes {
            for &threads in &thread_counts {
                let act = 12;
                let mut model = PolicyConfig::default()
                    .init(spec, act, 0, &backend::train_device())
                    .expect("valid network");
                let mut optim = burn::optim::AdamConfig::new().with_epsilon(1e-5).init();
                let mut rng = ChaCha8Rng::seed_from_u64(1);
                let mb = synthetic_minibatch(&model, spec, act, mb_size.max(2), &mut rng);
                let params = model.num_params();
                let mut start = Instant::now();
                for it in 0..opts.iterations + 3 {
                    if it == 3 {
                        start = Instant::now();
                    }
                    let (next, _, _) = minibatch_step(
                        model,
                        &mut optim,
                        &mb,
                        coefs,
                        cfg.max_grad_norm,
                        3e-4,
                        threads,
                    )
                    .expect("finite synthetic update");
                    model = next;
                }
                // Make sure the last step has been applied before stopping the clock.
                let _ = model.policy.log_std.val().into_data();
                let seconds = start.elapsed().as_secs_f64() / opts.iterations.max(1) as f64;
                entries.push(BenchEntry {
                    network: name.to_string(),
                    observation: spec,
                    action_size: act,
                    params,
                    threads,
                    minibatch_size: mb.len(),
                    ms_per_update: seconds * 1e3,
                    samples_per_s: mb.len() as f64 / seconds,
                });
            }
        }
    }
    BenchPpoReport { entries }
}
