//! Command-line interface: parses arguments and wires motion, tasks and RL together.

pub mod bench;
pub mod bench_chooser;
pub mod bench_level;
pub mod bench_runtime;
pub mod commands;
pub mod export;
pub mod play;
pub mod serve;
pub mod train;

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// An error for the user: one line, and the process exit code.
#[derive(Debug)]
pub struct CliError {
    pub message: String,
    pub code: i32,
}

impl CliError {
    /// Bad input: a config, a file, an argument (exit code 2).
    pub fn input(message: impl Into<String>) -> Self {
        Self {
            message: message.into(),
            code: 2,
        }
    }

    /// Something failed while running (exit code 1).
    pub fn runtime(message: impl Into<String>) -> Self {
        Self {
            message: message.into(),
            code: 1,
        }
    }
}

impl From<String> for CliError {
    fn from(message: String) -> Self {
        Self::input(message)
    }
}

pub type CliResult = Result<(), CliError>;

#[derive(Parser, Debug)]
#[command(
    name = "mmrl",
    version,
    about = "A deep-RL policy steering motion matching"
)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Without a subcommand: train (same as `mmrl train ...`).
    #[command(flatten)]
    pub train: TrainArgs,
}

/// An experiment config file and overrides of its keys.
#[derive(Args, Debug, Clone, Default)]
pub struct ConfigArgs {
    /// Experiment TOML file (defaults are used for keys it leaves out).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Override a config key, e.g. `--set motion.bvh_dir=PATH` (repeatable; the value is read
    /// as TOML, or as a plain string when it is not TOML).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
}

#[derive(Args, Debug, Clone, Default)]
pub struct TrainArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Run folder (default `checkpoints/<experiment name>`).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Continue from the run folder's latest checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Train a policy with PPO.
    Train(TrainArgs),
    /// Run the scripted (gamepad-like) controller on the task.
    Baseline {
        #[command(flatten)]
        config: ConfigArgs,
        /// Episodes [default: 100; with --paths, one per path].
        #[arg(long)]
        episodes: Option<usize>,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Path task: play the paths of this JSON file in turn instead of random ones.
        #[arg(long, value_name = "FILE")]
        paths: Option<PathBuf>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Describe the motion database.
    Db {
        #[command(flatten)]
        config: ConfigArgs,
        #[arg(long)]
        json: bool,
    },
    /// Benchmarks.
    Bench {
        #[command(subcommand)]
        which: BenchCommand,
    },
    /// Write the built-in synthetic database as BVH files, one per clip.
    Synth {
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
    /// Describe a checkpoint: experiment, training, layers, normalizer.
    Inspect {
        /// A run folder (its latest checkpoint) or a checkpoint folder.
        dir: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Evaluate a checkpoint's deterministic policy (mean action; of a mixture, the
    /// component its config's `[play]` picks, or the one `--component` names) on its task.
    Eval {
        #[arg(long, value_name = "DIR")]
        checkpoint: PathBuf,
        /// Episodes [default: 100; with --paths, one per path].
        #[arg(long)]
        episodes: Option<usize>,
        #[arg(long, default_value_t = 1000)]
        seed: u64,
        /// Path task: play the paths of this JSON file in turn instead of random ones.
        #[arg(long, value_name = "FILE")]
        paths: Option<PathBuf>,
        /// Override a key of the checkpoint's config (e.g. `task.obstacle_max_speed=1.0`).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
        /// Which component of a mixture policy to play (a single Gaussian has one)
        /// [default: the config's `play.choice`: likeliest, or planned for "lookahead"].
        #[arg(long, value_enum)]
        component: Option<train::ComponentChoice>,
        #[arg(long)]
        json: bool,
    },
    /// Play the task with a controller and write .bvh, .glb, .json, .html or .png files of it.
    Play(play::PlayArgs),
    /// Plot a run's learning curve: DIR/metrics.csv into DIR/learning_curve.png.
    Plot { dir: PathBuf },
    /// Write a checkpoint as a bundle an engine loads: policy.onnx, the motion, a manifest
    /// and golden pairs (see docs/engine.md).
    Export {
        #[arg(long, value_name = "DIR")]
        checkpoint: PathBuf,
        /// The bundle folder to write (a new folder, or a bundle to replace).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Golden pairs: observations from episodes and the actions mmrl plays for them.
        #[arg(long, default_value_t = 1000)]
        golden: usize,
        /// Seeds the episodes the golden observations come from.
        #[arg(long, default_value_t = 7)]
        seed: u64,
    },
    /// Run the task live and serve it to the browser: click the ground to set a goal.
    Serve(serve::ServeArgs),
}

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// k-d tree against brute-force search: speed and agreement.
    Search {
        #[command(flatten)]
        config: ConfigArgs,
        #[arg(long, default_value_t = 2000)]
        queries: usize,
        #[arg(long)]
        json: bool,
    },
    /// PPO minibatch update throughput (MLP and conv nets, one thread and all).
    Ppo {
        #[arg(long)]
        json: bool,
    },
    /// End-to-end training throughput (rollouts + updates) on a short run.
    Train {
        #[command(flatten)]
        config: ConfigArgs,
        #[arg(long, default_value_t = 100_000)]
        steps: u64,
        #[arg(long)]
        json: bool,
    },
    /// Obstacle task: how many episodes' goals a point of top speed SPEED that sees every box
    /// could reach in time (an upper bound on any controller), and how soon.
    Reach {
        #[command(flatten)]
        config: ConfigArgs,
        #[arg(long, default_value_t = 200)]
        episodes: usize,
        #[arg(long, default_value_t = 7)]
        seed: u64,
        /// Top speed (m/s) of the point.
        #[arg(long, default_value_t = 3.5)]
        speed: f32,
        #[arg(long)]
        json: bool,
    },
    /// Obstacle task: the scripted controller's sampled planner when it sees the boxes exactly
    /// (true places and velocities) instead of through the sensor's cells: what sight is worth
    /// to it on this character. Prints what `mmrl baseline` prints.
    Oracle {
        #[command(flatten)]
        config: ConfigArgs,
        /// `all`: every box in the area; `range`: those overlapping the sensor's square
        /// (as `scripted.teacher_sight`).
        #[arg(long, default_value = "all", value_parser = ["all", "range"])]
        sight: String,
        #[arg(long, default_value_t = 200)]
        episodes: usize,
        #[arg(long, default_value_t = 7)]
        seed: u64,
        #[arg(long)]
        json: bool,
    },
    /// How closely the config's policy network fits its teacher without PPO: states
    /// collected with the (noisy) teacher driving, a regression onto its answers, and the
    /// loss on training and held-out episodes after every epoch.
    Imitation {
        #[command(flatten)]
        config: ConfigArgs,
        /// States to collect (every 5th episode held out).
        #[arg(long, default_value_t = 50_000)]
        states: usize,
        #[arg(long, default_value_t = 20)]
        epochs: usize,
        /// Noise added to the teacher's actions while it drives (default: the config's
        /// initial policy std, `exp(policy.init_log_std)`).
        #[arg(long)]
        noise: Option<f32>,
        /// Also train on the mirror image of every training state (left and right swapped).
        #[arg(long)]
        mirror: bool,
        #[arg(long)]
        json: bool,
    },
    /// Can a network learn the teacher's choice among a policy's proposals? Collects states
    /// with the policy driving and the config's look-ahead teacher judging each of its
    /// components, fits a scorer of [state, proposal], and plays the evaluation goals with the
    /// components it picks beside the policy's own likeliest.
    Chooser {
        /// A training run or checkpoint folder of a mixture policy of the obstacle task.
        #[arg(long)]
        checkpoint: std::path::PathBuf,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
        /// Episodes to collect states from (every 5th held out).
        #[arg(long, default_value_t = 500)]
        train_episodes: usize,
        #[arg(long, default_value_t = 10)]
        epochs: usize,
        /// What the scorer learns: the teacher's cheapest proposal (it chooses), or which
        /// proposals hit (it vetoes them; the policy's weights choose among the rest).
        #[arg(long, value_enum, default_value_t = ChooserTargetArg::Cheapest)]
        target: ChooserTargetArg,
        /// Of the teacher's shares, in its cost unit (m).
        #[arg(long, default_value_t = 0.3)]
        temperature: f32,
        /// Also show the scorer this many boxes nearest the character exactly (centre, axis,
        /// half size, velocity and distance in its frame), as a game could.
        #[arg(long, default_value_t = 0)]
        near_boxes: usize,
        /// Evaluation episodes, and their seed.
        #[arg(long, default_value_t = 1000)]
        episodes: usize,
        #[arg(long, default_value_t = 7)]
        seed: u64,
        #[arg(long)]
        json: bool,
    },
    /// Goals set one after another in the live simulation of `mmrl serve`, each 3-15 m from
    /// the last, as clicks would: the share a trained policy reaches within the limit, how
    /// soon and how long it stands, against the scripted planner that sees every box on the
    /// same goals.
    Live {
        /// A training run or checkpoint folder (its config is the experiment).
        #[arg(long, default_value = "checkpoints/pretrained/obstacles")]
        checkpoint: std::path::PathBuf,
        /// Overrides of the checkpoint's config, e.g. `--set motion.bvh_dir=PATH`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
        #[arg(long, default_value_t = 100)]
        goals: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Seconds each goal is given.
        #[arg(long, default_value_t = 60.0)]
        limit_s: f32,
        #[arg(long)]
        json: bool,
    },
    /// A bundle (`mmrl export`) played through the runtime the C library wraps, on the
    /// episodes `mmrl eval` plays: success, load time, cost per control step; then a crowd
    /// of characters sharing one load of it.
    Runtime {
        #[arg(long, value_name = "DIR")]
        bundle: PathBuf,
        #[arg(long, default_value_t = 200)]
        episodes: usize,
        #[arg(long, default_value_t = 7)]
        seed: u64,
        /// Characters of one shared load, each walking to its own goal for 10 s (0: none).
        #[arg(long, default_value_t = 50)]
        crowd: usize,
        /// Instead: a game's level, 200 x 200 m far from the origin, 5,000 still boxes handed
        /// over once and 200 moving ones every control step, `--characters` characters of one
        /// load walking to `--goals` goals 20-60 m away each (60 s each).
        #[arg(long)]
        level: bool,
        #[arg(long, default_value_t = 100)]
        characters: usize,
        #[arg(long, default_value_t = 2)]
        goals: usize,
        #[arg(long, default_value_t = 5000)]
        still_boxes: usize,
        #[arg(long, default_value_t = 200)]
        moving_boxes: usize,
        #[arg(long)]
        json: bool,
    },
    /// Task steps per second with the scripted controller, one thread, search included.
    Env {
        #[command(flatten)]
        config: ConfigArgs,
        #[arg(long, default_value_t = 3.0)]
        seconds: f32,
        /// Uniformly random actions within the database's trajectory bounds (the action
        /// space of the Python env) instead of the scripted controller's.
        #[arg(long)]
        random_actions: bool,
        #[arg(long)]
        json: bool,
    },
}

/// `mmrl bench chooser --target`: what the scorer learns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ChooserTargetArg {
    Cheapest,
    Hits,
}

impl From<ChooserTargetArg> for mmrl::rl::chooser::ChooserTarget {
    fn from(t: ChooserTargetArg) -> Self {
        match t {
            ChooserTargetArg::Cheapest => Self::Cheapest,
            ChooserTargetArg::Hits => Self::Hits,
        }
    }
}
