//! The learning commands: train, eval, inspect, and the training benchmarks.

use crate::cli::commands::{
    episode_count, given_paths, load_database, load_experiment, print_report, task_env, taught_env,
};
use crate::cli::{CliError, CliResult, ConfigArgs, TrainArgs};
use mmrl::config::Experiment;
use mmrl::policy::mixture::{draw_component, likeliest, nearest_component};
use mmrl::profile::{self, Section};
use mmrl::rl::env::{Done, Env, EpisodeInfo};
use mmrl::rl::{self, BenchPpoOptions, PointMass, RlError, TrainSetup, TrainSummary};
use mmrl::tasks::baseline::{episode_seed, run_episodes_on, EpisodeSummary};
use mmrl::tasks::play::{can_look_ahead, PlayChoice, PlayConfig, ProposalChooser};
use mmrl::tasks::TaskKind;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};

impl From<RlError> for CliError {
    fn from(e: RlError) -> Self {
        match e {
            RlError::Config(_)
            | RlError::NotACheckpoint { .. }
            | RlError::Checkpoint { .. }
            | RlError::RunInUse { .. } => CliError::input(e.to_string()),
            _ => CliError::runtime(e.to_string()),
        }
    }
}

pub(crate) fn task_name(kind: TaskKind) -> &'static str {
    match kind {
        TaskKind::Goal => "goal",
        TaskKind::Obstacles => "obstacles",
        TaskKind::Path => "path",
        TaskKind::PointMass => "point_mass",
    }
}

/// Trains `exp` into `out_dir` on the env its task names.
fn run_training(
    exp: &Experiment,
    out_dir: &Path,
    resume: bool,
    progress: bool,
) -> Result<TrainSummary, CliError> {
    let mut resolved = exp.clone();
    // The checkpoint must find its data from wherever it is evaluated.
    if let Some(dir) = &resolved.motion.bvh_dir {
        resolved.motion.bvh_dir = Some(dir.canonicalize().unwrap_or_else(|_| dir.clone()));
    }
    let config_toml = resolved.to_toml();
    let setup = TrainSetup {
        policy: &exp.policy,
        ppo: &exp.ppo,
        checkpoint: &exp.checkpoint,
        seed: exp.experiment.seed,
        out_dir,
        resume,
        experiment: &exp.experiment.name,
        task: task_name(exp.task.kind),
        resolved_config: &config_toml,
        progress,
    };
    let summary = match exp.task.kind {
        TaskKind::PointMass => rl::train(&setup, &|_| PointMass::new())?,
        TaskKind::Goal | TaskKind::Obstacles | TaskKind::Path => {
            let (db, search) = load_database(exp)?;
            rl::train(&setup, &|_| taught_env(exp, &db, &search))?
        }
    };
    Ok(summary)
}

pub fn train(args: &TrainArgs) -> CliResult {
    if args.config.config.is_none() {
        return Err(CliError::input(
            "training needs --config FILE (e.g. configs/goal.toml)",
        ));
    }
    let exp = load_experiment(&args.config)?;
    let out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("checkpoints").join(&exp.experiment.name));
    let summary = run_training(&exp, &out_dir, args.resume, !args.quiet)?;
    let curve = summary.run_dir.join("learning_curve.png");
    mmrl::output::png::plot_learning_curve(&summary.run_dir.join(rl::train::METRICS_FILE), &curve)
        .map_err(|e| CliError::runtime(e.to_string()))?;
    let m = summary.last_metrics.as_ref();
    eprintln!(
        "trained {} steps in {} updates, {:.1} s; success rate {}, mean return {}; checkpoint {}; learning curve {}",
        summary.steps,
        summary.updates,
        summary.wall_time_s,
        m.and_then(|m| m.success_rate)
            .map_or("-".into(), |v| format!("{v:.3}")),
        m.and_then(|m| m.mean_return)
            .map_or("-".into(), |v| format!("{v:.2}")),
        summary.checkpoint.display(),
        curve.display()
    );
    let run = summary.run_dir.display();
    let eval = format!("`mmrl eval --checkpoint {run} --episodes 200 --seed 7`");
    match exp.task.kind {
        TaskKind::Goal | TaskKind::Obstacles | TaskKind::Path => eprintln!("next: watch it with `mmrl play --checkpoint {run} --out {run}/play.html` (open the file in a browser), or measure it with {eval}"),
        TaskKind::PointMass => eprintln!("next: measure it with {eval}"),
    }
    Ok(())
}

pub fn inspect(dir: &Path, json: bool) -> CliResult {
    let report = rl::inspect(dir)?;
    if json {
        print_report(&report, true);
    } else {
        print!("{report}");
    }
    Ok(())
}

/// Point-mass episodes with the policy (no motion, so no foot sliding).
fn eval_point_mass(policy: &mut rl::LoadedPolicy, episodes: usize, seed: u64) -> EpisodeSummary {
    let mut env = PointMass::new();
    let mut obs = vec![0f32; env.observation_spec().size()];
    let mut action = vec![0f32; env.action_size()];
    let mut infos: Vec<EpisodeInfo> = Vec::with_capacity(episodes);
    for i in 0..episodes {
        env.reset(episode_seed(seed, i), &mut obs);
        loop {
            policy.act(&obs, &mut action);
            let step = env.step(&action, &mut obs);
            if step.done != Done::No {
                infos.push(step.episode.expect("a finished episode reports itself"));
                break;
            }
        }
    }
    EpisodeSummary::new(&infos, 0.0, 0.0)
}

/// Which component of a mixture policy `mmrl eval` plays. The checkpoint's policy is the
/// likeliest; the others measure what that choice costs
/// (docs/obstacle-experiments.md: "How much the component choice costs").
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ComponentChoice {
    /// The most probable component: the deterministic policy.
    Likeliest,
    /// A component drawn by its weight each step (seeded by --seed).
    Drawn,
    /// The component nearest the answer of the config's teacher (`[scripted]`, shown the
    /// likeliest component): a perfect choice among the policy's own means. Slow when the
    /// teacher plays its candidates out on the database.
    Teacher,
    /// The component the config's look-ahead planner, seeing every box, would pay least for
    /// as the next step (`play.choice = "lookahead"`, with `play.lookahead_margin_m`).
    /// Obstacle task only; slow.
    Planned,
}

/// Which episodes `mmrl eval` plays.
pub struct EvalRun<'a> {
    pub episodes: Option<usize>,
    pub seed: u64,
    /// Path task: the paths file to play instead of random paths.
    pub paths: Option<&'a Path>,
}

pub fn eval(
    checkpoint: &Path,
    run: &EvalRun,
    overrides: &[String],
    component: Option<ComponentChoice>,
    json: bool,
) -> CliResult {
    let mut policy = rl::load_policy(checkpoint)?;
    let origin = format!("{} (its config.toml)", checkpoint.display());
    let exp = Experiment::from_toml_str(&policy.config_toml, &origin, overrides)?;
    let given = given_paths(&exp, run.paths)?;
    let episodes = episode_count(run.episodes, given.as_deref())?;
    let seed = run.seed;
    let component = component.unwrap_or(match exp.play.choice {
        PlayChoice::Likeliest => ComponentChoice::Likeliest,
        PlayChoice::Lookahead => ComponentChoice::Planned,
    });
    if component == ComponentChoice::Planned && !can_look_ahead(&exp.task, &exp.scripted) {
        return Err(CliError::input(
            "--component planned: needs the obstacle task with a look-ahead planner \
             (scripted.lookahead_steps > 0)",
        ));
    }
    let look_ahead = PlayConfig {
        choice: PlayChoice::Lookahead,
        ..exp.play
    };
    let mut chooser = ProposalChooser::new(&look_ahead, &exp.scripted, policy.components());
    let summary = match exp.task.kind {
        TaskKind::PointMass if component != ComponentChoice::Likeliest => {
            return Err(CliError::input(
                "--component: the point-mass task is evaluated with its likeliest component only",
            ))
        }
        TaskKind::PointMass => eval_point_mass(&mut policy, episodes, seed),
        TaskKind::Goal | TaskKind::Obstacles | TaskKind::Path => {
            let (db, search) = load_database(&exp)?;
            let env = task_env(&exp, &db, &search, given);
            let size = env.observation_spec().size();
            if size != policy.observation_size() {
                return Err(CliError::input(format!(
                    "{}: the policy sees {} numbers but this task gives {size} (a --set changed the observation?)",
                    checkpoint.display(),
                    policy.observation_size()
                )));
            }
            let (k, a) = (policy.components(), policy.action_size());
            let (mut means, mut log_weights) = (vec![0f32; k * a], vec![0f32; k]);
            let mut answer = vec![0f32; a];
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            run_episodes_on(env, episodes, seed, |env, obs, action| {
                policy.act_components(obs, &mut means, &mut log_weights);
                let c = match component {
                    ComponentChoice::Likeliest => likeliest(&log_weights),
                    ComponentChoice::Drawn => draw_component(&log_weights, rng.random()),
                    ComponentChoice::Teacher => {
                        let lean = likeliest(&log_weights);
                        env.teacher_answer(&exp.scripted, &means[lean * a..][..a], &mut answer);
                        nearest_component(&means, &answer)
                    }
                    ComponentChoice::Planned => chooser.choose(env, &means, &log_weights),
                };
                action.copy_from_slice(&means[c * a..][..a]);
            })
        }
    };
    print_report(&summary, json);
    Ok(())
}

pub fn bench_ppo(json: bool) -> CliResult {
    let report = rl::bench_ppo(&BenchPpoOptions::default());
    if json {
        print_report(&report, true);
    } else {
        print!("{report}");
    }
    Ok(())
}

#[derive(serde::Serialize)]
struct TrainBench {
    task: &'static str,
    steps: u64,
    updates: u64,
    wall_time_s: f64,
    /// Environment steps per second of training, rollouts and updates together.
    steps_per_s: f64,
    threads: usize,
    /// Thread-microseconds per env step in each part of training (rollout parts run on every
    /// worker thread at once, so they add up to about `threads` x their share of the wall).
    per_step_us: StepCost,
    /// The teacher's database searches per env step.
    teacher_searches_per_step: f64,
    /// Wall seconds in rollouts and in updates.
    rollout_wall_s: f64,
    update_wall_s: f64,
    /// The process's peak resident memory (VmHWM), MB.
    peak_resident_mb: Option<f64>,
}

#[derive(serde::Serialize)]
struct StepCost {
    env: EnvCost,
    teacher: TeacherCost,
    inference: f64,
    /// Wall time of the updates per env step (the update splits its minibatches over the
    /// threads itself).
    update_wall: f64,
}

#[derive(serde::Serialize)]
struct EnvCost {
    total: f64,
    /// Playback and its searches.
    matching: f64,
    /// Boxes moving and collision checks, every frame.
    boxes: f64,
    sensor: f64,
    /// The progress reward's path distances.
    path_field: f64,
    /// New episodes: box layouts drawn and checked (not in `total`).
    reset: f64,
}

#[derive(serde::Serialize)]
struct TeacherCost {
    total: f64,
    /// The database searches of its play-outs.
    searches: f64,
    /// The time-to-goal field among the moving boxes.
    space_time: f64,
    /// The path distances around every box.
    paths: f64,
    /// The rest: play-outs, probes of the boxes, scoring.
    planning: f64,
}

pub fn bench_train(config: &ConfigArgs, steps: u64, json: bool) -> CliResult {
    let mut exp = load_experiment(config)?;
    exp.ppo.total_steps = steps;
    exp.checkpoint.interval_updates = 0;
    let dir = tempfile_dir()?;
    profile::enable(true);
    profile::take();
    let summary = run_training(&exp, &dir, false, false);
    let t = profile::take();
    profile::enable(false);
    let _ = std::fs::remove_dir_all(&dir);
    let summary = summary?;
    let n = summary.steps.max(1) as f64;
    let us = |s: Section| t.seconds(s) * 1e6 / n;
    let matching = us(Section::Matching) - us(Section::Boxes);
    let teacher = us(Section::Teacher);
    let (searches, space_time, paths) = (
        us(Section::TeacherSearch),
        us(Section::SpaceTime),
        us(Section::TeacherPaths),
    );
    print_report(
        &TrainBench {
            task: task_name(exp.task.kind),
            steps: summary.steps,
            updates: summary.updates,
            wall_time_s: summary.wall_time_s,
            steps_per_s: summary.steps as f64 / summary.wall_time_s.max(1e-9),
            threads: rl::backend::resolve_threads(exp.ppo.threads),
            per_step_us: StepCost {
                env: EnvCost {
                    total: us(Section::EnvStep),
                    matching,
                    boxes: us(Section::Boxes),
                    sensor: us(Section::Sensor),
                    path_field: us(Section::PathField),
                    reset: us(Section::EnvReset),
                },
                teacher: TeacherCost {
                    total: teacher,
                    searches,
                    space_time,
                    paths,
                    planning: teacher - searches - space_time - paths,
                },
                inference: us(Section::Inference),
                update_wall: us(Section::Update),
            },
            teacher_searches_per_step: t.calls(Section::TeacherSearch) as f64 / n,
            rollout_wall_s: summary.wall_time_s - t.seconds(Section::Update),
            update_wall_s: t.seconds(Section::Update),
            peak_resident_mb: peak_resident_mb(),
        },
        json,
    );
    Ok(())
}

/// The peak resident memory of this process (Linux's VmHWM), MB.
fn peak_resident_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// A fresh folder under the system temp dir for a throwaway run.
fn tempfile_dir() -> Result<PathBuf, CliError> {
    let dir = std::env::temp_dir().join(format!("mmrl-bench-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir)
        .map_err(|e| CliError::runtime(format!("{}: {e}", dir.display())))?;
    Ok(dir)
}
