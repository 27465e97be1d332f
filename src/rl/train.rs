//! The training driver: run folder, progress bar, `metrics.csv`, checkpoints, resume.
//!
//! # Resume and reproducibility
//!
//! An env in mid-episode cannot be saved in general, so a checkpoint holds no env state;
//! instead **every env is reset right after every checkpoint** — in the uninterrupted run as
//! well as on resume. The rollout that precedes a checkpoint already bootstrapped its
//! unfinished episodes with `V(last obs)`, so this cut is the same as the rollout boundary the
//! GAE already handles (it only shortens those episodes). Everything else that determines the
//! future is in the checkpoint: weights, Adam state, normalizer statistics, the update and
//! step counters, the minibatch-shuffle RNG, each env's action-noise RNG and episode counter
//! (episode seeds derive from it). Hence, with the same seed, config and thread count, **a
//! resumed run reproduces the uninterrupted run's numbers exactly** (tested in
//! `tests/ppo.rs`), apart from the wall-time columns. The final checkpoint (end of training)
//! resets nothing, so resuming from it with a larger `ppo.total_steps` starts fresh episodes
//! where the uninterrupted longer run would not have.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};

use burn::module::Module;

use super::backend;
use super::checkpoint::{self, CheckpointData, CheckpointMeta, LoadedPolicy};
use super::env::Env;
use super::error::RlError;
use super::ppo::{Metrics, Ppo};
use super::run_lock::RunLock;
use crate::config::learning::{CheckpointConfig, PolicyConfig, PpoConfig};

/// What to train and where.
pub struct TrainSetup<'a> {
    pub policy: &'a PolicyConfig,
    pub ppo: &'a PpoConfig,
    pub checkpoint: &'a CheckpointConfig,
    pub seed: u64,
    /// The run folder (created if missing): `config.toml`, `metrics.csv`, `checkpoints/`.
    pub out_dir: &'a Path,
    /// Continue from the run folder's latest checkpoint instead of starting fresh.
    pub resume: bool,
    pub experiment: &'a str,
    pub task: &'a str,
    /// The whole resolved experiment config as TOML text; saved verbatim as config.toml in the run folder.
    pub resolved_config: &'a str,
    /// Show a progress bar on stderr.
    pub progress: bool,
}

/// The outcome of [`train`].
#[derive(Debug)]
pub struct TrainSummary {
    pub run_dir: PathBuf,
    /// The final checkpoint folder.
    pub checkpoint: PathBuf,
    pub steps: u64,
    pub updates: u64,
    /// Total training time, including before a resume.
    pub wall_time_s: f64,
    pub last_metrics: Option<Metrics>,
    /// The trained policy, in memory (acts exactly like `load_policy(checkpoint)`).
    pub policy: LoadedPolicy,
}

pub const METRICS_FILE: &str = "metrics.csv";
/// The header of `metrics.csv`: [`Metrics`]' field names, in order.
fn metrics_header() -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.serialize(Metrics::default()).expect("metrics serialize");
    let text = w.into_inner().expect("in memory");
    let end = text
        .iter()
        .position(|&b| b == b'\n')
        .map_or(text.len(), |i| i + 1);
    text[..end].to_vec()
}

/// Appends `row` to `metrics.csv` (open for appending) in one write, so that a run killed
/// mid-write leaves at most a torn last line, which a resume drops.
fn append_metrics(file: &mut fs::File, row: &Metrics) -> csv::Result<()> {
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    w.serialize(row)?;
    let line = w.into_inner().map_err(|e| e.into_error())?;
    file.write_all(&line)?;
    Ok(())
}

/// Keeps the header and the rows of updates `<= update` (after a resume). A last line
/// without its newline (the run was killed while writing it) is dropped.
fn truncate_metrics(path: &Path, update: u64) -> Result<(), RlError> {
    let mut out = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(metrics_header());
    if path.exists() {
        let text = fs::read(path).map_err(|e| RlError::io(path, e))?;
        let whole_lines = text.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        let mut reader = csv::Reader::from_reader(&text[..whole_lines]);
        for row in reader.deserialize::<Metrics>() {
            let row = row.map_err(|e| RlError::io(path, e))?;
            if row.update <= update {
                out.serialize(&row).map_err(|e| RlError::io(path, e))?;
            }
        }
    }
    let bytes = out
        .into_inner()
        .map_err(|e| RlError::io(path, e.to_string()))?;
    checkpoint::write_atomic(path, &bytes)
}

fn make_envs<E: Env>(n: usize, threads: usize, make_env: &(dyn Fn(usize) -> E + Sync)) -> Vec<E> {
    let workers = threads.min(n).max(1);
    if workers == 1 {
        return (0..n).map(make_env).collect();
    }
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..workers)
            .map(|w| {
                s.spawn(move || {
                    (n * w / workers..n * (w + 1) / workers)
                        .map(make_env)
                        .collect::<Vec<E>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("make_env panicked"))
            .collect()
    })
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| format!("{v:.3}"))
}

/// Trains a policy with PPO on envs from `make_env(index)`, writing the run folder.
///
/// Fails on a bad config, a run folder that already holds a run (unless `resume`), or a
/// non-finite value during training (the checkpoints written before stay intact).
pub fn train<E: Env>(
    setup: &TrainSetup,
    make_env: &(dyn Fn(usize) -> E + Sync),
) -> Result<TrainSummary, RlError> {
    backend::tune_allocator();
    setup.policy.validate()?;
    setup.ppo.validate()?;
    setup.checkpoint.validate()?;
    let dir = setup.out_dir;
    fs::create_dir_all(dir).map_err(|e| RlError::io(dir, e))?;
    let _lock = RunLock::acquire(dir)?;
    let metrics_path = dir.join(METRICS_FILE);

    let envs = make_envs(
        setup.ppo.num_envs,
        backend::resolve_threads(setup.ppo.threads),
        make_env,
    );
    let (mut ppo, mut wall_offset, mut last_saved, mut last_metrics) = if setup.resume {
        let ckpt = checkpoint::resolve(dir)?;
        let meta = checkpoint::read_meta(&ckpt)?;
        let mut ppo = Ppo::build(setup.policy, setup.ppo, setup.seed, envs)?;
        let meta_path = ckpt.join(checkpoint::META_FILE);
        if let Some(difference) = meta.architecture.difference(&ppo.arch) {
            return Err(RlError::checkpoint(
                &meta_path,
                format!("the network differs from the config's: {difference}"),
            ));
        }
        if meta.seed != setup.seed {
            return Err(RlError::checkpoint(
                &meta_path,
                format!(
                    "seed {} differs from the configured {}",
                    meta.seed, setup.seed
                ),
            ));
        }
        let model = checkpoint::load_model(&ckpt, &meta.architecture, &backend::train_device())?;
        ppo.set_model(model);
        let optim_path = ckpt.join(checkpoint::OPTIMIZER_FILE);
        ppo.optim = ppo
            .optim
            .clone()
            .load(&optim_path)
            .map_err(|e| RlError::checkpoint(&optim_path, e))?;
        let (obs_norm, reward_scaler) =
            checkpoint::load_normalizers(&ckpt.join(checkpoint::NORMALIZER_FILE))?;
        if obs_norm.offset != ppo.obs_norm.offset
            || obs_norm.stats.mean.len() != ppo.obs_norm.stats.mean.len()
        {
            return Err(RlError::checkpoint(
                &ckpt.join(checkpoint::NORMALIZER_FILE),
                "statistics do not match the observation",
            ));
        }
        ppo.obs_norm = obs_norm;
        ppo.reward_scaler = reward_scaler;
        ppo.restore(&meta.resume)
            .map_err(|e| RlError::checkpoint(&meta_path, e))?;
        ppo.reset_envs()?;
        truncate_metrics(&metrics_path, meta.updates)?;
        // Said once every check has passed, so that a refused resume is one line.
        eprintln!(
            "resuming {} from update {} ({} steps)",
            ckpt.display(),
            meta.updates,
            meta.steps
        );
        (ppo, meta.wall_time_s, meta.updates, meta.last_metrics)
    } else {
        if dir.join(checkpoint::CHECKPOINTS_DIR).exists() || metrics_path.exists() {
            return Err(RlError::io(dir, "already holds a run (metrics.csv or checkpoints/); resume it or pick another folder"));
        }
        let ppo = Ppo::new(setup.policy, setup.ppo, setup.seed, envs)?;
        checkpoint::write_atomic(&metrics_path, &metrics_header())?;
        (ppo, 0.0, u64::MAX, None)
    };
    checkpoint::write_atomic(
        &dir.join(checkpoint::CONFIG_FILE),
        setup.resolved_config.as_bytes(),
    )?;

    let meta_of = |ppo: &Ppo<E>, wall: f64, last: &Option<Metrics>| CheckpointMeta {
        format: checkpoint::FORMAT,
        experiment: setup.experiment.to_string(),
        task: setup.task.to_string(),
        crate_version: env!("CARGO_PKG_VERSION").to_string(),
        seed: setup.seed,
        threads: ppo.threads,
        steps: ppo.steps,
        updates: ppo.updates,
        wall_time_s: wall,
        last_metrics: last.clone(),
        architecture: ppo.arch.clone(),
        resume: ppo.resume_state(),
        files: Default::default(),
    };
    let save = |ppo: &Ppo<E>, meta: &CheckpointMeta| {
        let data = CheckpointData {
            meta,
            model: ppo.model(),
            optim: &ppo.optim,
            obs_norm: &ppo.obs_norm,
            reward_scaler: &ppo.reward_scaler,
            config_toml: setup.resolved_config,
        };
        checkpoint::write_checkpoint(dir, &format!("update_{:06}", ppo.updates), &data)
    };

    let num_updates = setup.ppo.num_updates();
    let total_steps = num_updates * setup.ppo.batch_size() as u64;
    let bar = if setup.progress {
        ProgressBar::new(total_steps)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{wide_bar}] {human_pos}/{human_len} steps, eta {eta} | {msg}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_position(ppo.steps);
    let mut csv = fs::OpenOptions::new()
        .append(true)
        .open(&metrics_path)
        .map_err(|e| RlError::io(&metrics_path, e))?;
    let start = Instant::now();
    let mut checkpoint_dir = None;
    let interval = setup.checkpoint.interval_updates;

    while ppo.updates < num_updates {
        let mut row = match ppo.iterate() {
            Ok(row) => row,
            Err(e) => {
                bar.abandon_with_message(format!("stopped: {e}"));
                return Err(e);
            }
        };
        row.wall_time_s = wall_offset + start.elapsed().as_secs_f64();
        append_metrics(&mut csv, &row).map_err(|e| RlError::io(&metrics_path, e))?;
        bar.set_position(ppo.steps);
        bar.set_message(format!(
            "{:.0} steps/s, return {}, success {}",
            row.steps_per_s,
            fmt_opt(row.mean_return),
            fmt_opt(row.success_rate)
        ));
        last_metrics = Some(row);
        if interval > 0 && ppo.updates % interval == 0 && ppo.updates < num_updates {
            let meta = meta_of(
                &ppo,
                wall_offset + start.elapsed().as_secs_f64(),
                &last_metrics,
            );
            checkpoint_dir = Some(save(&ppo, &meta)?);
            last_saved = ppo.updates;
            // See the module docs: envs restart after every checkpoint, so resuming is exact.
            ppo.reset_envs()?;
        }
    }
    let wall = wall_offset + start.elapsed().as_secs_f64();
    wall_offset = wall;
    let meta = meta_of(&ppo, wall, &last_metrics);
    let checkpoint = match checkpoint_dir {
        Some(d) if last_saved == ppo.updates => d,
        _ if last_saved == ppo.updates => checkpoint::resolve(dir)?,
        _ => save(&ppo, &meta)?,
    };
    bar.finish();
    let policy = LoadedPolicy::new(
        meta,
        setup.resolved_config.to_string(),
        ppo.model().valid().policy,
        ppo.obs_norm.clone(),
    );
    Ok(TrainSummary {
        run_dir: dir.to_path_buf(),
        checkpoint,
        steps: ppo.steps,
        updates: ppo.updates,
        wall_time_s: wall_offset,
        last_metrics,
        policy,
    })
}
