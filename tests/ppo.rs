//! PPO end to end: learning, checkpoints, resume, determinism, validation, inspection, NaNs.

use std::path::Path;
use std::time::Instant;

use mmrl::rl::env::{Done, Env, EpisodeInfo, ObservationSpec, Step};
use mmrl::rl::{
    inspect, load_policy, train, CheckpointConfig, LoadedPolicy, PointMass, PointMassConfig,
    PolicyConfig, PpoConfig, RlError, TrainSetup, TrainSummary,
};
use rand::{Rng, SeedableRng};

struct Run {
    policy: PolicyConfig,
    ppo: PpoConfig,
    checkpoint: CheckpointConfig,
    seed: u64,
}

impl Run {
    fn point_mass(updates: u64, threads: usize) -> Self {
        let ppo = PpoConfig {
            num_envs: 8,
            rollout_steps: 128,
            minibatch_size: 256,
            epochs: 10,
            total_steps: updates * 8 * 128,
            learning_rate: 1e-3,
            threads,
            ..PpoConfig::default()
        };
        Run {
            policy: PolicyConfig::default(),
            ppo,
            checkpoint: CheckpointConfig {
                interval_updates: 0,
            },
            seed: 7,
        }
    }

    fn train<E: Env>(
        &self,
        dir: &Path,
        resume: bool,
        make_env: &(dyn Fn(usize) -> E + Sync),
    ) -> Result<TrainSummary, RlError> {
        let setup = TrainSetup {
            policy: &self.policy,
            ppo: &self.ppo,
            checkpoint: &self.checkpoint,
            seed: self.seed,
            out_dir: dir,
            resume,
            experiment: "test",
            task: "point_mass",
            resolved_config: "[ppo]\nseed = 7\n",
            progress: false,
        };
        train(&setup, make_env)
    }
}

fn point_mass(_: usize) -> PointMass {
    PointMass::new()
}

/// Mean return and success rate over 200 fixed episodes.
fn evaluate(mut act: impl FnMut(&[f32], &mut [f32])) -> (f64, f64) {
    let mut env = PointMass::new();
    let mut obs = vec![0.0; 4];
    let mut action = vec![0.0; 2];
    let (mut total, mut successes) = (0.0, 0);
    for episode in 0..200 {
        env.reset(1_000_000 + episode, &mut obs);
        loop {
            act(&obs, &mut action);
            let step = env.step(&action, &mut obs);
            if let Some(info) = step.episode {
                total += info.episode_return as f64;
                successes += info.success as usize;
                break;
            }
        }
    }
    (total / 200.0, successes as f64 / 200.0)
}

/// The metrics.csv rows without the wall-time columns (`wall_time_s`, `steps_per_s`).
fn metrics_without_time(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let skip: Vec<usize> = header
        .iter()
        .enumerate()
        .filter(|(_, h)| **h == "wall_time_s" || **h == "steps_per_s")
        .map(|(i, _)| i)
        .collect();
    text.lines()
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| !skip.contains(i))
                .map(|(_, v)| v)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect()
}

#[test]
fn ppo_learns_the_point_mass() {
    let dir = tempfile::tempdir().unwrap();
    let run = Run::point_mass(60, 0);
    let start = Instant::now();
    let mut summary = run.train(dir.path(), false, &point_mass).unwrap();
    let seconds = start.elapsed().as_secs_f64();

    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let (random_return, random_success) =
        evaluate(|_, a| a.iter_mut().for_each(|v| *v = rng.random_range(-1.0..1.0)));
    let (trained_return, trained_success) = evaluate(|o, a| summary.policy.act(o, a));
    println!(
        "point mass: {} steps in {seconds:.1} s; random return {random_return:.3} (success {random_success:.2}), \
         trained {trained_return:.3} (success {trained_success:.2})",
        summary.steps
    );
    assert!(trained_success >= 0.9, "success rate {trained_success}");
    assert!(
        trained_return > random_return + 3.0,
        "trained {trained_return} vs random {random_return}"
    );
    assert!(
        trained_return > 0.3 * random_return,
        "trained {trained_return} vs random {random_return}"
    );
}

/// Each state a teacher was asked in, and the policy's lean it was shown.
type Shown = std::sync::Arc<std::sync::Mutex<Vec<([f32; 4], [f32; 2])>>>;

/// The point mass with a teacher, `teach(observation, action)`.
struct TaughtPointMass<T> {
    env: PointMass,
    obs: [f32; 4],
    teach: T,
    /// When set, the teacher writes down each state and the lean it was shown.
    shown: Option<Shown>,
}

impl<T> TaughtPointMass<T> {
    fn new(teach: T) -> Self {
        Self {
            env: PointMass::new(),
            obs: [0.0; 4],
            teach,
            shown: None,
        }
    }
}

/// A PD controller on the observed offset and velocity.
fn pd_teacher(obs: &[f32], action: &mut [f32]) -> bool {
    for j in 0..2 {
        action[j] = (2.0 * obs[j] - 0.8 * obs[2 + j]).clamp(-1.0, 1.0);
    }
    true
}

/// The point mass, taught by `T` (which writes its action and says whether it had one).
impl<T: FnMut(&[f32], &mut [f32]) -> bool + Send> Env for TaughtPointMass<T> {
    fn observation_spec(&self) -> ObservationSpec {
        self.env.observation_spec()
    }
    fn action_size(&self) -> usize {
        2
    }
    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        self.env.reset(seed, obs);
        self.obs.copy_from_slice(obs);
    }
    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step {
        let step = self.env.step(action, obs);
        self.obs.copy_from_slice(obs);
        step
    }
    fn teacher_action(&mut self, policy_mean: &[f32], action: &mut [f32]) -> bool {
        if let Some(shown) = &self.shown {
            let lean = [policy_mean[0], policy_mean[1]];
            shown.lock().unwrap().push((self.obs, lean));
        }
        (self.teach)(&self.obs, action)
    }
    /// The point mass is symmetric in x: the offset's and the velocity's x, and the push's.
    fn mirror(&self, obs: &mut [f32], action: &mut [f32]) -> bool {
        obs[0] = -obs[0];
        obs[2] = -obs[2];
        action[0] = -action[0];
        true
    }
}

#[test]
fn teacher_term_pulls_the_policy_mean_to_the_teacher() {
    let taught = |_: usize| TaughtPointMass::new(pd_teacher);
    // Mean squared difference from the teacher over states of 50 teacher-driven episodes.
    let gap = |policy: &mut LoadedPolicy| {
        let mut env = taught(0);
        let (mut obs, mut a, mut t) = ([0f32; 4], [0f32; 2], [0f32; 2]);
        let (mut sum, mut n) = (0.0, 0);
        for episode in 0..50 {
            env.reset(2_000_000 + episode, &mut obs);
            loop {
                policy.act(&obs, &mut a);
                pd_teacher(&obs, &mut t);
                sum += a
                    .iter()
                    .zip(&t)
                    .map(|(x, y)| (x - y) * (x - y))
                    .sum::<f32>() as f64
                    / 2.0;
                n += 1;
                if env.step(&t, &mut obs).done != Done::No {
                    break;
                }
            }
        }
        sum / n as f64
    };
    let mut run = Run::point_mass(15, 1);
    run.ppo.teacher_coef = 5.0;
    run.ppo.teacher_fraction = 1.0;
    let dir = tempfile::tempdir().unwrap();
    let mut with_teacher = run.train(dir.path(), false, &taught).unwrap();
    let rows = std::fs::read_to_string(dir.path().join("metrics.csv")).unwrap();
    let header: Vec<&str> = rows.lines().next().unwrap().split(',').collect();
    let column = header.iter().position(|c| *c == "teacher_loss").unwrap();
    let teacher_losses: Vec<f64> = rows
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(column).unwrap().parse().unwrap())
        .collect();

    run.ppo.teacher_coef = 0.0;
    let dir = tempfile::tempdir().unwrap();
    let mut without = run.train(dir.path(), false, &taught).unwrap();
    let (taught_gap, untaught_gap) = (gap(&mut with_teacher.policy), gap(&mut without.policy));
    println!("teacher loss per update {teacher_losses:?}; gap taught {taught_gap:.4}, untaught {untaught_gap:.4}");
    assert!(
        teacher_losses.last().unwrap() < &(0.2 * teacher_losses[0]),
        "{teacher_losses:?}"
    );
    assert!(
        taught_gap < 0.05 && taught_gap < 0.2 * untaught_gap,
        "taught {taught_gap}, untaught {untaught_gap}"
    );
}

#[test]
fn loaded_checkpoint_acts_bit_identically() {
    fn send<T: Send>() {}
    send::<LoadedPolicy>();
    let dir = tempfile::tempdir().unwrap();
    let mut summary = Run::point_mass(3, 2)
        .train(dir.path(), false, &point_mass)
        .unwrap();
    // From the run folder (latest checkpoint) and from the checkpoint folder itself.
    let mut from_run = load_policy(dir.path()).unwrap();
    let mut from_ckpt = load_policy(&summary.checkpoint).unwrap();
    // (Floats in meta.json may differ in the last ulp: serde_json parses without `float_roundtrip`.)
    let (m, n) = (&from_run.meta, &summary.policy.meta);
    assert_eq!(
        (m.updates, m.steps, &m.architecture, &m.resume),
        (n.updates, n.steps, &n.architecture, &n.resume)
    );
    assert_eq!(from_run.config_toml, "[ppo]\nseed = 7\n");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for _ in 0..50 {
        let obs: Vec<f32> = (0..4).map(|_| rng.random_range(-3.0..3.0)).collect();
        let (mut a, mut b, mut c) = ([0f32; 2], [0f32; 2], [0f32; 2]);
        summary.policy.act(&obs, &mut a);
        from_run.act(&obs, &mut b);
        from_ckpt.act(&obs, &mut c);
        assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits));
        assert_eq!(a.map(f32::to_bits), c.map(f32::to_bits));
    }
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

#[test]
fn resume_continues_and_reproduces_the_uninterrupted_run() {
    let root = tempfile::tempdir().unwrap();
    let (full, resumed) = (root.path().join("full"), root.path().join("resumed"));
    let mut run = Run::point_mass(6, 2);
    run.checkpoint.interval_updates = 2;
    let mut a = run.train(&full, false, &point_mass).unwrap();
    assert_eq!(a.updates, 6);
    let ckpts = full.join("checkpoints");
    for name in ["update_000002", "update_000004", "update_000006"] {
        assert!(ckpts.join(name).join("model.bpk").is_file(), "{name}");
    }
    assert_eq!(
        std::fs::read_to_string(ckpts.join("latest.txt"))
            .unwrap()
            .trim(),
        "update_000006"
    );

    // "Interrupt" after the checkpoint of update 4: the run folder as it was then, except that
    // metrics.csv already has the rows of updates 5 and 6 (they must be dropped on resume).
    copy_dir(&full, &resumed);
    std::fs::remove_dir_all(resumed.join("checkpoints/update_000006")).unwrap();
    std::fs::write(resumed.join("checkpoints/latest.txt"), "update_000004\n").unwrap();
    assert_eq!(load_policy(&resumed).unwrap().meta.updates, 4);

    let mut b = run.train(&resumed, true, &point_mass).unwrap();
    assert_eq!((b.updates, b.steps), (6, 6 * 1024));
    assert!(
        b.wall_time_s
            >= load_policy(&resumed.join("checkpoints/update_000004"))
                .unwrap()
                .meta
                .wall_time_s
    );
    let rows = metrics_without_time(&resumed);
    assert_eq!(rows.len(), 1 + 6, "header + one row per update");
    assert_eq!(
        rows,
        metrics_without_time(&full),
        "resumed metrics equal the uninterrupted run's"
    );
    let mut obs = [0.3f32, -0.2, 0.1, 0.05];
    let (mut x, mut y) = ([0f32; 2], [0f32; 2]);
    a.policy.act(&obs, &mut x);
    b.policy.act(&obs, &mut y);
    assert_eq!(x, y, "same final weights");
    obs[0] = 1.5;
    a.policy.act(&obs, &mut x);
    load_policy(&resumed).unwrap().act(&obs, &mut y);
    assert_eq!(x, y);
    assert!(inspect(&resumed).is_ok());

    // A fresh (non-resume) run refuses to overwrite an existing run.
    assert!(matches!(
        run.train(&resumed, false, &point_mass),
        Err(RlError::Io { .. })
    ));
}

#[test]
fn same_seed_and_threads_give_identical_metrics() {
    let root = tempfile::tempdir().unwrap();
    let run = Run::point_mass(3, 2);
    run.train(&root.path().join("a"), false, &point_mass)
        .unwrap();
    run.train(&root.path().join("b"), false, &point_mass)
        .unwrap();
    let (a, b) = (
        metrics_without_time(&root.path().join("a")),
        metrics_without_time(&root.path().join("b")),
    );
    assert_eq!(a.len(), 4);
    assert_eq!(a, b);
    let mut other = Run::point_mass(3, 2);
    other.seed = 8;
    other
        .train(&root.path().join("c"), false, &point_mass)
        .unwrap();
    assert_ne!(
        a,
        metrics_without_time(&root.path().join("c")),
        "a different seed differs"
    );
}

#[test]
fn config_validation_names_keys() {
    let ppo = PpoConfig {
        gamma: 1.5,
        ..PpoConfig::default()
    };
    assert_eq!(
        ppo.validate().unwrap_err().to_string(),
        "ppo.gamma must be in (0, 1], got 1.5"
    );
    let ppo = PpoConfig {
        minibatch_size: 5000,
        ..PpoConfig::default()
    };
    assert!(ppo
        .validate()
        .unwrap_err()
        .to_string()
        .starts_with("ppo.minibatch_size must be <="));
    let ppo = PpoConfig {
        learning_rate: -1.0,
        ..PpoConfig::default()
    };
    assert_eq!(
        ppo.validate().unwrap_err().to_string(),
        "ppo.learning_rate must be in (0, 1], got -1"
    );
    let ppo = PpoConfig {
        target_kl: Some(0.0),
        ..PpoConfig::default()
    };
    assert!(ppo
        .validate()
        .unwrap_err()
        .to_string()
        .starts_with("ppo.target_kl"));
    let ppo = PpoConfig {
        teacher_fraction: -1.0,
        ..PpoConfig::default()
    };
    assert_eq!(
        ppo.validate().unwrap_err().to_string(),
        "ppo.teacher_fraction must be in [0, 100], got -1"
    );
    let policy = PolicyConfig {
        hidden_sizes: vec![32, 0],
        ..PolicyConfig::default()
    };
    assert_eq!(
        policy.validate().unwrap_err().to_string(),
        "policy.hidden_sizes[1] must be in [1, 4096], got 0"
    );
    let policy = PolicyConfig {
        mixture_components: 0,
        ..PolicyConfig::default()
    };
    assert_eq!(
        policy.validate().unwrap_err().to_string(),
        "policy.mixture_components must be in [1, 16], got 0"
    );
    let mut policy = PolicyConfig::default();
    policy.encoder.conv2_stride = 0;
    assert_eq!(
        policy.validate().unwrap_err().to_string(),
        "policy.encoder.conv2_stride must be in [1, 16], got 0"
    );
    assert!(PpoConfig::default().validate().is_ok());
    assert!(PolicyConfig::default().validate().is_ok());
    assert!(CheckpointConfig::default().validate().is_ok());

    // Sections parse with defaults and reject unknown keys.
    let ppo: PpoConfig = toml::from_str("gamma = 0.95\nthreads = 1").unwrap();
    assert_eq!(
        (ppo.gamma, ppo.threads, ppo.num_envs),
        (0.95, 1, PpoConfig::default().num_envs)
    );
    let err = toml::from_str::<PpoConfig>("gama = 0.95")
        .unwrap_err()
        .to_string();
    assert!(err.contains("gama"), "{err}");
    let policy: PolicyConfig =
        toml::from_str("hidden_sizes = [64]\nactivation = \"relu\"\n[encoder]\ndense = 8").unwrap();
    assert_eq!((policy.hidden_sizes, policy.encoder.dense), (vec![64], 8));

    // train() reports the key too, before touching the folder.
    let dir = tempfile::tempdir().unwrap();
    let mut run = Run::point_mass(1, 1);
    run.ppo.gae_lambda = 2.0;
    let err = run
        .train(&dir.path().join("x"), false, &point_mass)
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "invalid config: ppo.gae_lambda must be in [0, 1], got 2"
    );
    assert!(!dir.path().join("x").exists());
}

/// 17-d observation, 12-d action (the goal task's sizes); optionally emits a NaN observation.
struct TestEnv {
    steps: u32,
    total_steps: u32,
    nan_at: Option<u32>,
}

impl Env for TestEnv {
    fn observation_spec(&self) -> ObservationSpec {
        ObservationSpec {
            state: 17,
            grid: None,
            critic: 0,
        }
    }
    fn action_size(&self) -> usize {
        12
    }
    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        self.steps = 0;
        obs.iter_mut()
            .enumerate()
            .for_each(|(i, o)| *o = ((seed % 97) as f32 + i as f32) * 0.01);
    }
    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step {
        self.steps += 1;
        self.total_steps += 1;
        obs[0] = action[0];
        if Some(self.total_steps) == self.nan_at {
            obs[3] = f32::NAN;
        }
        let done = if self.steps >= 10 {
            Done::Truncated
        } else {
            Done::No
        };
        let episode = (done != Done::No).then(|| EpisodeInfo {
            steps: 10,
            timeout: true,
            ..Default::default()
        });
        Step {
            reward: -action[1].abs(),
            done,
            episode,
        }
    }
}

fn small_run() -> Run {
    let ppo = PpoConfig {
        num_envs: 2,
        rollout_steps: 8,
        minibatch_size: 16,
        epochs: 2,
        total_steps: 16,
        threads: 1,
        ..PpoConfig::default()
    };
    Run {
        policy: PolicyConfig::default(),
        ppo,
        checkpoint: CheckpointConfig {
            interval_updates: 1,
        },
        seed: 1,
    }
}

#[test]
fn inspect_lists_layers_with_parameter_counts() {
    let dir = tempfile::tempdir().unwrap();
    small_run()
        .train(dir.path(), false, &|_| TestEnv {
            steps: 0,
            total_steps: 0,
            nan_at: None,
        })
        .unwrap();
    let report = inspect(dir.path()).unwrap();
    let count = |name: &str| {
        report
            .layers
            .iter()
            .find(|l| l.name == name)
            .unwrap_or_else(|| panic!("{name}"))
            .params
    };
    assert_eq!(count("policy.trunk.layers.0"), 17 * 32 + 32);
    assert_eq!(count("policy.trunk.layers.1"), 32 * 32 + 32);
    assert_eq!(count("policy.mean"), 32 * 12 + 12);
    assert_eq!(count("policy.log_std"), 12);
    let policy: usize = report
        .layers
        .iter()
        .filter(|l| l.name.starts_with("policy."))
        .map(|l| l.params)
        .sum();
    assert_eq!(policy, 17 * 32 + 32 + 32 * 32 + 32 + 32 * 12 + 12 + 12);
    let value = 17 * 32 + 32 + 32 * 32 + 32 + 32 + 1;
    assert_eq!(report.total_params, policy + value);
    assert_eq!(
        (report.experiment.as_str(), report.steps, report.updates),
        ("test", 16, 1)
    );
    assert_eq!(report.normalizer.dims, 17);
    let text = report.to_string();
    println!("{text}");
    assert!(
        text.contains("policy.trunk.layers.0") && text.contains("[17, 32]"),
        "{text}"
    );
    serde_json::to_string(&report).unwrap();

    // Not a checkpoint: a clear one-line error naming the folder.
    let empty = tempfile::tempdir().unwrap();
    let err = inspect(empty.path()).unwrap_err();
    assert!(matches!(err, RlError::NotACheckpoint { .. }));
    let msg = err.to_string();
    assert!(
        msg.contains(&empty.path().display().to_string()) && !msg.contains('\n'),
        "{msg}"
    );
    assert!(load_policy(empty.path()).is_err());

    // Weights that do not match meta.json's architecture: the error names model.bpk.
    let ckpt = dir.path().join("checkpoints/update_000001");
    let meta = std::fs::read_to_string(ckpt.join("meta.json")).unwrap();
    let meta = meta.replacen(
        "\"hidden_sizes\": [\n        32,",
        "\"hidden_sizes\": [\n        64,",
        1,
    );
    std::fs::write(ckpt.join("meta.json"), meta).unwrap();
    let msg = load_policy(dir.path()).unwrap_err().to_string();
    assert!(
        msg.contains("model.bpk") && msg.contains("do not match") && !msg.contains('\n'),
        "{msg}"
    );
    assert!(inspect(dir.path()).is_err());
}

#[test]
fn nan_observation_stops_training_and_keeps_the_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let mut run = small_run();
    run.ppo.total_steps = 16 * 4;
    // Env 1 emits NaN on its 20th step: during the third update (8 steps per env per update).
    let err = run
        .train(dir.path(), false, &|i| TestEnv {
            steps: 0,
            total_steps: 0,
            nan_at: (i == 1).then_some(20),
        })
        .unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, RlError::NonFinite { update: 3, .. }), "{msg}");
    assert!(
        msg.contains("observation of env 1") && msg.contains("last good checkpoint kept"),
        "{msg}"
    );
    let mut policy: LoadedPolicy = load_policy(dir.path()).unwrap();
    assert_eq!(policy.meta.updates, 2);
    let mut action = [0f32; 12];
    policy.act(&[0.1; 17], &mut action);
    assert!(action.iter().all(|a| a.is_finite()));
    let rows = std::fs::read_to_string(dir.path().join("metrics.csv")).unwrap();
    assert_eq!(rows.lines().count(), 1 + 2);
}

/// A teacher of two minds: each state it pushes to +0.8 or -0.8 on both axes, at random.
fn coin_teacher(seed: u64) -> TaughtPointMass<impl FnMut(&[f32], &mut [f32]) -> bool + Send> {
    let mut coin = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    TaughtPointMass::new(move |_: &[f32], action: &mut [f32]| {
        action.fill(if coin.random::<bool>() { 0.8 } else { -0.8 });
        true
    })
}

#[test]
fn a_mixture_policy_holds_both_answers_of_a_two_way_teacher() {
    let make = |i: usize| coin_teacher(i as u64);
    // The deterministic action's mean distance (per number, squared) to the teacher's nearer
    // answer, and its mean absolute value, over 200 observations.
    let probe = |policy: &mut LoadedPolicy| {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (mut to_answer, mut size, mut a) = (0.0, 0.0, [0f32; 2]);
        for _ in 0..200 {
            let obs: [f32; 4] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
            policy.act(&obs, &mut a);
            let gap = |side: f32| a.iter().map(|x| (x - side).powi(2)).sum::<f32>() / 2.0;
            to_answer += gap(0.8).min(gap(-0.8)) as f64 / 200.0;
            size += a.iter().map(|x| x.abs()).sum::<f32>() as f64 / 400.0;
        }
        (to_answer, size)
    };
    let mut run = Run::point_mass(15, 1);
    // Strong enough that the teacher, not the reward, sets the policy's means.
    run.ppo.teacher_coef = 20.0;
    let mut single = run
        .train(tempfile::tempdir().unwrap().path(), false, &make)
        .unwrap();
    run.policy.mixture_components = 2;
    let dir = tempfile::tempdir().unwrap();
    let mut mixture = run.train(dir.path(), false, &make).unwrap();
    let (single_gap, single_size) = probe(&mut single.policy);
    let (mixture_gap, mixture_size) = probe(&mut mixture.policy);
    println!(
        "two-way teacher: single Gaussian {single_gap:.3} from an answer (|a| {single_size:.3}); \
         mixture of 2 {mixture_gap:.3} (|a| {mixture_size:.3})"
    );
    // One Gaussian learns the average of the answers, 0; the mixture one of them (the
    // reward still pulls each a little toward the goal). Measured: 0.56 and 0.061.
    assert!(single_size < 0.25, "single Gaussian |a| {single_size}");
    assert!(mixture_size > 0.6, "mixture |a| {mixture_size}");
    assert!(
        mixture_gap < 0.15 && mixture_gap < 0.3 * single_gap,
        "from an answer: mixture {mixture_gap}, single {single_gap}"
    );
    // A mixture checkpoint acts as the trained policy does.
    let mut loaded = load_policy(dir.path()).unwrap();
    assert_eq!(loaded.meta.architecture.policy.mixture_components, 2);
    let (mut a, mut b) = ([0f32; 2], [0f32; 2]);
    mixture.policy.act(&[0.3, -0.2, 0.1, 0.0], &mut a);
    loaded.act(&[0.3, -0.2, 0.1, 0.0], &mut b);
    assert_eq!(a, b);
}

#[test]
fn a_mixture_policy_rates_its_own_actions_as_the_rollout_did() {
    // One epoch, one minibatch: the loss sees the rollout's parameters, so the probability
    // ratio of every action is 1 if the loss's log-density matches the one the rollout wrote.
    let dir = tempfile::tempdir().unwrap();
    let mut run = Run::point_mass(1, 1);
    run.ppo.epochs = 1;
    run.ppo.minibatch_size = run.ppo.batch_size();
    run.policy.mixture_components = 3;
    run.policy.init_log_std = -1.5; // narrow components, so they overlap little
    run.train(dir.path(), false, &point_mass).unwrap();
    let text = std::fs::read_to_string(dir.path().join("metrics.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let row: Vec<&str> = text.lines().nth(1).unwrap().split(',').collect();
    let column = |name: &str| -> f64 {
        row[header.iter().position(|h| *h == name).unwrap()]
            .parse()
            .unwrap()
    };
    assert!(column("approx_kl").abs() < 1e-6, "{text}");
    assert_eq!(column("clip_fraction"), 0.0, "{text}");
}

#[test]
fn conv_policy_trains_on_grid_observations() {
    let dir = tempfile::tempdir().unwrap();
    let ppo = PpoConfig {
        num_envs: 4,
        rollout_steps: 32,
        minibatch_size: 64,
        epochs: 2,
        total_steps: 256,
        threads: 2,
        ..PpoConfig::default()
    };
    let run = Run {
        policy: PolicyConfig::default(),
        ppo,
        checkpoint: CheckpointConfig::default(),
        seed: 3,
    };
    let make = |_| {
        PointMass::with_config(PointMassConfig {
            grid: true,
            ..PointMassConfig::default()
        })
    };
    let mut summary = run.train(dir.path(), false, &make).unwrap();
    assert_eq!(summary.updates, 2);
    let report = inspect(dir.path()).unwrap();
    let count = |name: &str| {
        report
            .layers
            .iter()
            .find(|l| l.name == name)
            .unwrap()
            .params
    };
    assert_eq!(count("policy.encoder.conv1"), 4 * 4 * 16 + 16);
    assert_eq!(count("policy.encoder.conv2"), 3 * 3 * 16 * 16 + 16);
    assert_eq!(count("policy.encoder.dense"), 3 * 3 * 16 * 32 + 32);
    assert_eq!(count("policy.trunk.layers.0"), (32 + 4) * 32 + 32);
    let mut loaded = load_policy(dir.path()).unwrap();
    let mut obs = vec![0f32; 256 + 4];
    obs[37] = 1.0;
    obs[256] = 0.5;
    let (mut a, mut b) = ([0f32; 2], [0f32; 2]);
    summary.policy.act(&obs, &mut a);
    loaded.act(&obs, &mut b);
    assert_eq!(a, b);
}

/// `cargo test --release --test ppo bench_update_throughput -- --ignored --nocapture`
#[test]
#[ignore]
fn bench_update_throughput() {
    let opts = mmrl::rl::BenchPpoOptions {
        minibatch_sizes: std::env::var("BENCH_MB").map_or(vec![256, 512, 1024, 4096], |v| {
            v.split(',').map(|s| s.parse().unwrap()).collect()
        }),
        iterations: 20,
        threads: 0,
    };
    let report = mmrl::rl::bench_ppo(&opts);
    println!("{report}");
    println!("{}", serde_json::to_string(&report).unwrap());
}

#[test]
fn fitting_the_teacher_tells_a_learnable_teacher_from_one_its_observation_cannot_explain() {
    use mmrl::rl::imitation::{fit_teacher, FitTeacherOptions};
    let opts = FitTeacherOptions {
        states: 8_000,
        epochs: 15,
        minibatch_size: 256,
        noise_std: 0.3,
        threads: 1,
        ..FitTeacherOptions::default()
    };
    let envs = |n: usize| (0..n).map(|_| TaughtPointMass::new(pd_teacher)).collect();
    let pd = fit_teacher::<TaughtPointMass<_>>(envs(4), &PolicyConfig::default(), &opts).unwrap();
    let last = *pd.epochs.last().unwrap();
    println!(
        "PD teacher: held-out loss {:.4} -> {:.4} (train {:.4}), {} / {} states",
        pd.initial.held_out_loss,
        last.held_out_loss,
        last.train_loss,
        pd.train_states,
        pd.held_out_states
    );
    assert_eq!(pd.epochs.len(), 15);
    // Every 5th episode is held out.
    let share = pd.held_out_states as f64 / (pd.train_states + pd.held_out_states) as f64;
    assert!((0.1..0.3).contains(&share), "held-out share {share}");
    // A teacher that is a function of the observation is fitted, on unseen episodes too.
    assert!(
        last.held_out_loss < 0.1 * pd.initial.held_out_loss,
        "PD teacher: held-out {} from {}",
        last.held_out_loss,
        pd.initial.held_out_loss
    );

    // A coin-flipping teacher (+0.8 or -0.8 on both axes): no network can predict it, so the
    // deterministic action stays at least the average's 0.64 away, while a mixture of 2 holds
    // both answers (its nearest component near one of them).
    let coins = |n: usize| (0..n as u64).map(coin_teacher).collect::<Vec<_>>();
    let single = fit_teacher(coins(4), &PolicyConfig::default(), &opts).unwrap();
    let mixture_cfg = PolicyConfig {
        mixture_components: 2,
        ..PolicyConfig::default()
    };
    let mixture = fit_teacher(coins(4), &mixture_cfg, &opts).unwrap();
    let (s, m) = (
        *single.epochs.last().unwrap(),
        *mixture.epochs.last().unwrap(),
    );
    println!(
        "coin teacher: single held-out {:.3}; mixture held-out {:.3}, nearest component {:.3}",
        s.held_out_loss, m.held_out_loss, m.held_out_nearest_loss
    );
    assert!(s.held_out_loss > 0.6, "single Gaussian {}", s.held_out_loss);
    assert!(
        m.held_out_loss > 0.6,
        "mixture's likeliest {}",
        m.held_out_loss
    );
    assert!(
        m.held_out_nearest_loss < 0.1,
        "mixture's nearest component {}",
        m.held_out_nearest_loss
    );
}

#[test]
fn a_mirrored_teacher_term_teaches_the_side_the_teacher_never_answered() {
    // The teacher answers only right of the goal (x offset > 0): push (2 x, 0.6), a rule
    // that is its own mirror image.
    fn rule(obs: &[f32], action: &mut [f32]) {
        action[0] = (2.0 * obs[0]).clamp(-1.0, 1.0);
        action[1] = 0.6;
    }
    let half = |_: usize| {
        TaughtPointMass::new(|obs: &[f32], action: &mut [f32]| {
            rule(obs, action);
            obs[0] > 0.0
        })
    };
    // Mean squared difference per number from the rule, left of the goal.
    let gap_left = |policy: &mut LoadedPolicy| {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut sum, mut a, mut t) = (0.0, [0f32; 2], [0f32; 2]);
        for _ in 0..200 {
            let obs = [
                rng.random_range(-1.0..-0.05),
                rng.random_range(-1.0..1.0),
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.5..0.5),
            ];
            policy.act(&obs, &mut a);
            rule(&obs, &mut t);
            sum += a.iter().zip(&t).map(|(x, y)| (x - y).powi(2)).sum::<f32>() as f64 / 400.0;
        }
        sum
    };
    let mut run = Run::point_mass(15, 1);
    run.ppo.teacher_coef = 20.0;
    let mut plain = run
        .train(tempfile::tempdir().unwrap().path(), false, &half)
        .unwrap();
    run.ppo.teacher_mirror = true;
    let mut mirrored = run
        .train(tempfile::tempdir().unwrap().path(), false, &half)
        .unwrap();
    let (plain_gap, mirrored_gap) = (gap_left(&mut plain.policy), gap_left(&mut mirrored.policy));
    println!("left of the goal, from the rule: plain {plain_gap:.4}, mirrored {mirrored_gap:.4}");
    assert!(
        mirrored_gap < 0.3 * plain_gap,
        "mirrored {mirrored_gap}, plain {plain_gap}"
    );

    // A task with no mirror is refused up front, naming the key.
    let Err(err) = run.train(tempfile::tempdir().unwrap().path(), false, &point_mass) else {
        panic!("a task with no mirror trained with ppo.teacher_mirror");
    };
    let err = err.to_string();
    assert!(err.contains("ppo.teacher_mirror"), "{err}");
}

#[test]
fn a_teacher_memory_keeps_imitating_states_taught_only_once() {
    // The teacher answers a constant push only in the first rollout (128 steps per env);
    // afterwards the reward alone trains. With a memory of earlier rollouts the teacher term
    // keeps fitting those states, so the policy stays near the push; without, PPO pulls it
    // toward the goal. The gap: mean squared difference from the push over random states.
    const PUSH: [f32; 2] = [0.6, -0.6];
    let make = |_: usize| {
        let mut calls = 0;
        TaughtPointMass::new(move |_: &[f32], action: &mut [f32]| {
            calls += 1;
            action.copy_from_slice(&PUSH);
            calls <= 128
        })
    };
    let gap = |policy: &mut LoadedPolicy| {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut sum, mut a) = (0.0, [0f32; 2]);
        for _ in 0..200 {
            let obs: [f32; 4] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
            policy.act(&obs, &mut a);
            sum += a
                .iter()
                .zip(&PUSH)
                .map(|(x, y)| (x - y).powi(2))
                .sum::<f32>() as f64
                / 400.0;
        }
        sum
    };
    let mut run = Run::point_mass(15, 1);
    run.ppo.teacher_coef = 20.0;
    let mut forgetting = run
        .train(tempfile::tempdir().unwrap().path(), false, &make)
        .unwrap();
    run.ppo.teacher_memory = 15;
    let mut remembering = run
        .train(tempfile::tempdir().unwrap().path(), false, &make)
        .unwrap();
    let (forgot, remembered) = (gap(&mut forgetting.policy), gap(&mut remembering.policy));
    println!(
        "from the push taught in the first rollout: no memory {forgot:.4}, memory {remembered:.4}"
    );
    assert!(
        remembered < 0.3 * forgot,
        "memory {remembered}, no memory {forgot}"
    );
}

#[test]
fn the_teacher_is_shown_the_drawn_or_the_likeliest_component() {
    use mmrl::rl::TeacherFollows;
    // Of the rollout's states, the share in which the teacher was shown the deterministic
    // action (the most probable component's mean). A tiny learning rate and raw observations
    // keep the saved policy the rollout's, so it can be asked again.
    let share_shown_likeliest = |follows: TeacherFollows| {
        let shown = Shown::default();
        let make = |_: usize| TaughtPointMass {
            shown: Some(shown.clone()),
            ..TaughtPointMass::new(pd_teacher)
        };
        let mut run = Run::point_mass(1, 1);
        run.ppo.teacher_coef = 1.0;
        run.ppo.teacher_follows = follows;
        run.ppo.learning_rate = 1e-30;
        run.ppo.normalize_obs = false;
        run.policy.mixture_components = 4;
        run.policy.init_log_std = -1.0;
        let mut trained = run
            .train(tempfile::tempdir().unwrap().path(), false, &make)
            .unwrap();
        let shown = shown.lock().unwrap();
        assert_eq!(shown.len(), run.ppo.batch_size());
        let mut a = [0f32; 2];
        let same = shown.iter().filter(|(obs, lean)| {
            trained.policy.act(obs, &mut a);
            a.iter().zip(lean).all(|(x, y)| (x - y).abs() < 1e-4)
        });
        same.count() as f64 / shown.len() as f64
    };
    let drawn = share_shown_likeliest(TeacherFollows::Drawn);
    let likeliest = share_shown_likeliest(TeacherFollows::Likeliest);
    println!("shown the likeliest component: drawn {drawn:.3}, likeliest {likeliest:.3}");
    assert_eq!(likeliest, 1.0);
    // Four components of about equal weight at the start: the drawn one is the likeliest
    // about a quarter of the time.
    assert!((0.1..0.6).contains(&drawn), "drawn {drawn}");
}

#[test]
fn a_teacher_that_fades_late_leaves_ppo_alone_at_the_untaught_learning_rate() {
    let taught = |_: usize| TaughtPointMass::new(pd_teacher);
    let mut run = Run::point_mass(8, 1);
    run.ppo.epochs = 2;
    run.ppo.teacher_coef = 1.0;
    run.ppo.teacher_fade_start = 0.5;
    run.ppo.teacher_fraction = 0.001;
    run.ppo.untaught_learning_rate = Some(1e-4);
    let dir = tempfile::tempdir().unwrap();
    run.train(dir.path(), false, &taught).unwrap();
    let rows = std::fs::read_to_string(dir.path().join("metrics.csv")).unwrap();
    let mut lines = rows.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let column = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (lr, teacher) = (column("learning_rate"), column("teacher_loss"));
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    assert_eq!(rows.len(), 8);
    for (update, row) in rows.iter().enumerate() {
        let rate: f64 = row[lr].parse().unwrap();
        let teacher_loss = row[teacher].parse::<f64>().ok();
        if update <= 4 {
            // Taught (up to and including half way), on the annealed schedule from 1e-3.
            let annealed = 1e-3 * (1.0 - update as f64 / 8.0);
            assert!((rate - annealed).abs() < 1e-9, "update {update}: {rate}");
            assert!(
                teacher_loss.is_some_and(|t| t > 0.0),
                "update {update}: {row:?}"
            );
        } else {
            assert_eq!(rate, 1e-4, "update {update}");
            assert!(
                teacher_loss.is_none_or(|t| t == 0.0),
                "update {update}: {row:?}"
            );
        }
    }
}

/// A teacher as a plain function.
type TeacherFn = fn(&[f32], &mut [f32]) -> bool;

/// The point mass taught by the PD controller, its reward multiplied by `scale`.
struct ScaledReward {
    taught: TaughtPointMass<TeacherFn>,
    scale: f32,
}

impl Env for ScaledReward {
    fn observation_spec(&self) -> ObservationSpec {
        self.taught.observation_spec()
    }
    fn action_size(&self) -> usize {
        2
    }
    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        self.taught.reset(seed, obs);
    }
    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step {
        let mut step = self.taught.step(action, obs);
        step.reward *= self.scale;
        step
    }
    fn teacher_action(&mut self, policy_mean: &[f32], action: &mut [f32]) -> bool {
        self.taught.teacher_action(policy_mean, action)
    }
}

#[test]
fn without_the_policy_gradient_while_taught_the_reward_cannot_move_the_policy() {
    // Trained on the reward and on its negation, with the teacher at full weight throughout:
    // PPO's surrogate pulls the two apart, imitation alone (DAgger) gives the same policy.
    let actions = |policy_gradient: f64, scale: f32| {
        let mut run = Run::point_mass(4, 1);
        run.ppo.epochs = 2;
        run.ppo.teacher_coef = 1.0;
        run.ppo.teacher_fraction = 0.0;
        run.ppo.taught_policy_gradient = policy_gradient;
        // The gradient is clipped by the norm over both networks, so the value loss (which
        // the reward's sign changes) could still scale the policy's step: no clipping here.
        run.ppo.max_grad_norm = 1e5;
        let make = |_: usize| ScaledReward {
            taught: TaughtPointMass::new(pd_teacher as TeacherFn),
            scale,
        };
        let dir = tempfile::tempdir().unwrap();
        let mut summary = run.train(dir.path(), false, &make).unwrap();
        let mut out = Vec::new();
        for probe in [[0.5f32, -0.2, 0.1, 0.0], [-1.0, 0.7, 0.0, -0.3]] {
            let mut a = [0.0f32; 2];
            summary.policy.act(&probe, &mut a);
            out.extend(a);
        }
        out
    };
    assert_eq!(actions(0.0, 1.0), actions(0.0, -1.0));
    assert_ne!(actions(1.0, 1.0), actions(1.0, -1.0));
}
