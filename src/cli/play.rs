//! `mmrl play`: roll out a controller on the task and write what happened; `mmrl plot`: the
//! learning curve of a training run.

use crate::cli::commands::{
    given_paths, load_database, load_experiment, needs_motion_task, task_env,
};
use crate::cli::{CliError, CliResult, ConfigArgs};
use clap::{ArgGroup, Args};
use mmrl::config::Experiment;
use mmrl::output::{self, png::plot_learning_curve};
use mmrl::rl::env::Env;
use mmrl::tasks::recording::{
    parse_goals, record, scripted_controller, End, GoalPlan, RecordOptions,
};
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
#[command(group(ArgGroup::new("controller").required(true).args(["scripted", "checkpoint"])))]
pub struct PlayArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Steer with the scripted (gamepad-like) controller.
    #[arg(long)]
    pub scripted: bool,
    /// Steer with the policy of this run folder.
    #[arg(long, value_name = "DIR")]
    pub checkpoint: Option<PathBuf>,
    /// Where to write: .bvh (motion), .glb (motion and a skinned body, glTF), .json (everything
    /// recorded), .html (3-D viewer) or .png (top-down plot); repeat for several files of one
    /// rollout.
    #[arg(long, value_name = "FILE", required = true)]
    pub out: Vec<PathBuf>,
    #[arg(long, default_value_t = 20.0)]
    pub seconds: f32,
    /// Draws the start, the boxes and the random goals [default: experiment.seed].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Goals in order, "x,z;x,z;..." in metres [default: random goals].
    #[arg(long, value_name = "X,Z;...", allow_hyphen_values = true)]
    pub goals: Option<String>,
    /// Path task: follow the paths of this JSON file in turn [default: random paths].
    #[arg(long, value_name = "FILE", conflicts_with = "goals")]
    pub paths: Option<PathBuf>,
}

pub fn play(args: &PlayArgs) -> CliResult {
    // A checkpoint brings its own experiment (with `--set` overrides on top).
    let policy = match &args.checkpoint {
        Some(dir) => Some(mmrl::rl::load_policy(dir)?),
        None => None,
    };
    let exp = match (&policy, &args.checkpoint) {
        (Some(p), Some(dir)) => {
            let origin = format!("{} (its config.toml)", dir.display());
            Experiment::from_toml_str(&p.config_toml, &origin, &args.config.overrides)?
        }
        _ => load_experiment(&args.config)?,
    };
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        return Err(CliError::input(format!(
            "--seconds must be > 0, got {}",
            args.seconds
        )));
    }
    let goals = match &args.goals {
        Some(text) => GoalPlan::Listed(
            parse_goals(text).map_err(|e| CliError::input(format!("--goals: {e}")))?,
        ),
        None => GoalPlan::Random,
    };
    for out in &args.out {
        output::check_output(out).map_err(|e| CliError::input(e.to_string()))?;
    }
    needs_motion_task(&exp)?;
    let given = given_paths(&exp, args.paths.as_deref())?;
    let (db, search) = load_database(&exp)?;
    let mut env = task_env(&exp, &db, &search, given);
    let options = RecordOptions {
        seconds: args.seconds,
        seed: args.seed.unwrap_or(exp.experiment.seed),
        goals,
    };
    let rec = match policy {
        Some(p) => {
            if p.observation_size() != env.observation_spec().size() {
                return Err(CliError::input(format!(
                    "the policy sees {} numbers but this task gives {}",
                    p.observation_size(),
                    env.observation_spec().size()
                )));
            }
            let mut act = crate::cli::serve::played_policy(p, &exp);
            record(&mut env, &options, |env, obs, action| act(env, obs, action))
        }
        None => record(&mut env, &options, scripted_controller(exp.scripted)),
    };
    // Nothing is printed before every file is written: a failure is one line.
    for out in &args.out {
        output::write(&rec, out).map_err(|e| CliError::input(e.to_string()))?;
    }
    let reached = rec.goals.iter().filter(|g| g.reached).count();
    eprintln!(
        "played {:.1} s ({} frames): {reached} of {} goals reached{}",
        rec.duration_s(),
        rec.frames.len(),
        rec.goals.len(),
        if rec.end == End::Collision {
            ", ended by a collision"
        } else {
            ""
        }
    );
    for out in &args.out {
        let size = std::fs::metadata(out).map_or(0, |m| m.len());
        eprintln!("wrote {} ({} kB)", out.display(), size.div_ceil(1024));
    }
    Ok(())
}

/// Plots `DIR/metrics.csv` into `DIR/learning_curve.png`.
pub fn plot(dir: &Path) -> CliResult {
    let png = dir.join("learning_curve.png");
    plot_learning_curve(&dir.join("metrics.csv"), &png)
        .map_err(|e| CliError::input(e.to_string()))?;
    eprintln!("wrote {}", png.display());
    Ok(())
}
