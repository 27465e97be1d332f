//! Throughput of rollouts and of one PPO minibatch update: forward, log-prob, clipped loss, backward, global
//! gradient-norm clipping, Adam step — the same code path training uses
//! ([`minibatch_step`]).
//!
//! Two networks: the default 2x32 tanh MLP on a 17-d observation with a 12-d action (the goal
//! task), and the same with the conv encoder on a 2x16x16 grid + 17-d state. Threads: burn-flex
//! is built without its rayon feature, so every tensor op is single-threaded; "threads" is the
//! number of our gradient workers, each computing one chunk of the minibatch.

use std::fmt;
use std::sync::{Barrier, Mutex};
use std::time::{Duration, Instant};

use burn::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::Serialize;

use super::backend;
use super::env::{Done, Env, ObservationSpec, Step};
use super::gradients::minibatch_step;
use super::loss::{LossCoefs, Minibatch};
use super::point_mass::PointMass;
use super::ppo::Ppo;
use crate::config::learning::{PolicyConfig, PpoConfig};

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

/// One rollout measurement: [`Ppo::collect_rollout`] on point-mass envs (16 envs x 128
/// steps, 2x32 MLP), optionally with each env step made to cost `env_step_us` of busy work
/// (a stand-in for an expensive task such as motion matching).
#[derive(Debug, Clone, Serialize)]
pub struct RolloutEntry {
    /// `per-worker` (what training uses: each worker runs inference for its own envs) or
    /// `central` (the alternative: one forward for all envs, then parallel env steps).
    pub design: String,
    pub env_step_us: f64,
    pub num_envs: usize,
    pub threads: usize,
    pub env_steps_per_s: f64,
}

/// Result of [`bench_ppo`].
#[derive(Debug, Clone, Serialize)]
pub struct BenchPpoReport {
    pub entries: Vec<BenchEntry>,
    pub rollouts: Vec<RolloutEntry>,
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
        writeln!(f, "rollout (16 point-mass envs, 2x32 MLP)")?;
        writeln!(
            f,
            "{:<11} {:>12} {:>8} {:>14}",
            "design", "env step us", "threads", "env steps/s"
        )?;
        for r in &self.rollouts {
            writeln!(
                f,
                "{:<11} {:>12.0} {:>8} {:>14.0}",
                r.design, r.env_step_us, r.threads, r.env_steps_per_s
            )?;
        }
        Ok(())
    }
}

/// An env whose steps also burn `cost` of CPU time.
struct Costly {
    env: PointMass,
    cost: Duration,
}

impl Env for Costly {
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
        let start = Instant::now();
        while start.elapsed() < self.cost {
            std::hint::spin_loop();
        }
        self.env.step(action, obs)
    }
}

fn bench_rollout(env_step_us: f64, threads: usize) -> RolloutEntry {
    let cfg = PpoConfig {
        num_envs: 16,
        rollout_steps: 128,
        threads,
        ..PpoConfig::default()
    };
    let cost = Duration::from_secs_f64(env_step_us * 1e-6);
    let envs = (0..cfg.num_envs)
        .map(|_| Costly {
            env: PointMass::new(),
            cost,
        })
        .collect();
    let mut ppo = Ppo::new(&PolicyConfig::default(), &cfg, 0, envs).expect("valid bench config");
    ppo.collect_rollout().expect("finite rollout"); // warm-up
    let rollouts = 3;
    let start = Instant::now();
    for _ in 0..rollouts {
        ppo.collect_rollout().expect("finite rollout");
    }
    let steps = (rollouts * cfg.batch_size()) as f64;
    RolloutEntry {
        design: "per-worker".into(),
        env_step_us,
        num_envs: cfg.num_envs,
        threads,
        env_steps_per_s: steps / start.elapsed().as_secs_f64(),
    }
}

/// The design training does not use, for comparison: per step, one batched forward for all
/// envs on the calling thread, then the env steps split over `threads` persistent workers
/// (the caller being one), synchronized by two barriers. Same envs, model and sampling.
fn bench_rollout_central(env_step_us: f64, threads: usize) -> RolloutEntry {
    struct Slot {
        env: Costly,
        obs: Vec<f32>,
        action: Vec<f32>,
        rng: ChaCha8Rng,
        episodes: u64,
    }
    let (n, steps, rollouts) = (16usize, 128usize, 4usize);
    let cost = Duration::from_secs_f64(env_step_us * 1e-6);
    let spec = ObservationSpec {
        state: 4,
        grid: None,
        critic: 0,
    };
    let model = PolicyConfig::default()
        .init(spec, 2, 0, &backend::device())
        .expect("valid network");
    let slots: Vec<Mutex<Slot>> = (0..n)
        .map(|i| {
            let mut env = Costly {
                env: PointMass::new(),
                cost,
            };
            let mut obs = vec![0.0; 4];
            env.reset(i as u64, &mut obs);
            let rng = ChaCha8Rng::seed_from_u64(i as u64);
            Mutex::new(Slot {
                env,
                obs,
                action: vec![0.0; 2],
                rng,
                episodes: 1,
            })
        })
        .collect();
    let step_slice = |w: usize| {
        for slot in &slots[n * w / threads..n * (w + 1) / threads] {
            let mut s = slot.lock().expect("slot");
            let Slot {
                env,
                obs,
                action,
                episodes,
                ..
            } = &mut *s;
            if env.step(action, obs).done != Done::No {
                env.reset(*episodes, obs);
                *episodes += 1;
            }
        }
    };
    let total_steps = rollouts * steps;
    let (start_barrier, end_barrier) = (Barrier::new(threads), Barrier::new(threads));
    let start = Instant::now();
    std::thread::scope(|s| {
        for w in 1..threads {
            let (step_slice, start_barrier, end_barrier) =
                (&step_slice, &start_barrier, &end_barrier);
            s.spawn(move || {
                for _ in 0..total_steps {
                    start_barrier.wait();
                    step_slice(w);
                    end_barrier.wait();
                }
            });
        }
        let mut batch = vec![0f32; n * 4];
        for _ in 0..total_steps {
            for (i, slot) in slots.iter().enumerate() {
                batch[i * 4..(i + 1) * 4].copy_from_slice(&slot.lock().expect("slot").obs);
            }
            let x =
                Tensor::<2>::from_data(TensorData::new(batch.clone(), [n, 4]), &backend::device());
            let mean = model
                .policy
                .forward(x.clone())
                .into_data()
                .try_into_vec::<f32>()
                .expect("f32");
            let _value = model.value.forward(x).into_data();
            for (i, slot) in slots.iter().enumerate() {
                let mut s = slot.lock().expect("slot");
                let Slot { action, rng, .. } = &mut *s;
                for (j, a) in action.iter_mut().enumerate() {
                    *a = mean[i * 2 + j] + 0.6 * rng.sample::<f32, _>(StandardNormal);
                }
            }
            start_barrier.wait();
            step_slice(0);
            end_barrier.wait();
        }
    });
    RolloutEntry {
        design: "central".into(),
        env_step_us,
        num_envs: n,
        threads,
        env_steps_per_s: (total_steps * n) as f64 / start.elapsed().as_secs_f64(),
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
    let grid = spec.grid_len();
    let mut obs = Vec::with_capacity(n * od);
    for _ in 0..n {
        obs.extend((0..grid).map(|_| if rng.random::<f32>() < 0.2 { 1.0 } else { 0.0 }));
        obs.extend((0..spec.normalized()).map(|_| rng.sample::<f32, _>(StandardNormal)));
    }
    let valid = model.valid();
    let x = Tensor::<2>::from_data(TensorData::new(obs.clone(), [n, od]), &backend::device());
    let mean = valid
        .policy
        .forward(x)
        .into_data()
        .try_into_vec::<f32>()
        .expect("f32");
    let log_std = valid.policy.log_std_values();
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
        ..Minibatch::default()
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
                critic: 0,
            },
        ),
        (
            "conv",
            ObservationSpec {
                state: 17,
                grid: Some([2, 16, 16]),
                critic: 0,
            },
        ),
    ];
    let cfg = PpoConfig::default();
    let coefs = LossCoefs::of(&cfg, 0.0);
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
                    .unwrap_or_else(|(_, what)| panic!("non-finite {what} in the benchmark"));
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
    let mut rollouts = Vec::new();
    for env_step_us in [0.0, 50.0] {
        for &threads in &thread_counts {
            rollouts.push(bench_rollout(env_step_us, threads));
            rollouts.push(bench_rollout_central(env_step_us, threads));
        }
    }
    BenchPpoReport { entries, rollouts }
}
