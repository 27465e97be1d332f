//! The commands that describe, run and export motion.

use crate::cli::{CliError, CliResult, ConfigArgs};
use mmrl::config::Experiment;
use mmrl::motion::block_search::BlockSearch;
use mmrl::motion::database::Database;
use mmrl::tasks::baseline::{run_baseline, run_baseline_on};
use mmrl::tasks::path::shapes::{parse_paths, GivenPath};
use mmrl::tasks::scripted::Sight;
use mmrl::tasks::scripted::{PathQuery, ScriptedConfig};
use mmrl::tasks::task_env::TaughtEnv;
use mmrl::tasks::task_env::{load_motion, TaskEnv};
use mmrl::tasks::TaskKind;
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The experiment named by `--config` (defaults without one), with `--set` overrides.
pub fn load_experiment(args: &ConfigArgs) -> Result<Experiment, CliError> {
    let exp = match &args.config {
        Some(path) => {
            let found = find_config(path);
            let bare = path.parent().is_none_or(|p| p.as_os_str().is_empty());
            if !found.exists() && bare {
                return Err(CliError::input(format!(
                    "{}: no such config file, here or in configs/",
                    path.display()
                )));
            }
            Experiment::load(&found, &args.overrides)?
        }
        None => Experiment::from_toml_str("", "defaults", &args.overrides)?,
    };
    Ok(exp)
}

/// The config file `--config path` names: `path` itself when it exists; else, for a bare name
/// (no folder), `configs/NAME` or `configs/NAME.toml`, so that `--config goal.toml` and
/// `--config goal` work from the repository. A path that is nowhere stays as given, for the
/// error to name it.
pub fn find_config(path: &Path) -> PathBuf {
    let bare = path.parent().is_none_or(|p| p.as_os_str().is_empty());
    if path.exists() || !bare {
        return path.to_path_buf();
    }
    let in_configs = Path::new("configs").join(path);
    [in_configs.clone(), in_configs.with_extension("toml")]
        .into_iter()
        .find(|p| p.is_file())
        .unwrap_or_else(|| path.to_path_buf())
}

/// Refuses the point-mass task, which has no character, for commands that play one.
pub fn needs_motion_task(exp: &Experiment) -> Result<(), CliError> {
    match exp.task.kind {
        TaskKind::Goal | TaskKind::Obstacles | TaskKind::Path => Ok(()),
        TaskKind::PointMass => Err(CliError::input(
            "task.kind = \"point_mass\" has no character; use \"goal\", \"obstacles\" or \"path\"",
        )),
    }
}

/// The motion database and its search structure, the obstacle task's layouts checked
/// ([`load_motion`]).
pub fn load_database(exp: &Experiment) -> Result<(Arc<Database>, Arc<BlockSearch>), CliError> {
    Ok(load_motion(&exp.motion, &exp.task, exp.experiment.seed)?)
}

/// The config's task, taught by its scripted controller (`[scripted]`).
pub fn taught_env(exp: &Experiment, db: &Arc<Database>, search: &Arc<BlockSearch>) -> TaughtEnv {
    TaughtEnv::new(
        db.clone(),
        search.clone(),
        &exp.motion,
        &exp.task,
        exp.scripted,
    )
}

/// Prints `report` as pretty JSON, or as `key: value` lines for people. A closed pipe
/// (`mmrl eval ... | head`) just ends the output.
pub fn print_report(report: &impl Serialize, json: bool) {
    let value = serde_json::to_value(report).expect("reports serialize");
    let text = if json {
        serde_json::to_string_pretty(&value).expect("JSON prints")
    } else {
        match value {
            serde_json::Value::Object(map) => {
                let width = map.keys().map(|k| k.len()).max().unwrap_or(0);
                map.iter()
                    .map(|(k, v)| format!("{k:width$}  {v}"))
                    .collect::<Vec<_>>()
                    .join("\n")
            }
            other => other.to_string(),
        }
    };
    let _ = writeln!(std::io::stdout().lock(), "{text}");
}

pub fn db(config: &ConfigArgs, json: bool) -> CliResult {
    let exp = load_experiment(config)?;
    let (db, _) = load_database(&exp)?;
    print_report(&db.stats(), json);
    Ok(())
}

pub fn baseline(
    config: &ConfigArgs,
    episodes: Option<usize>,
    seed: u64,
    paths: Option<&Path>,
    json: bool,
) -> CliResult {
    let exp = load_experiment(config)?;
    let given = given_paths(&exp, paths)?;
    let episodes = episode_count(episodes, given.as_deref())?;
    if exp.task.kind == TaskKind::Path {
        return report_path_baselines(&exp, given, episodes, seed, json);
    }
    report_scripted(&exp, Sight::Sensor, episodes, seed, json)
}

/// `--episodes`, or one per given path, or 100; at least 1.
pub fn episode_count(
    episodes: Option<usize>,
    given: Option<&[GivenPath]>,
) -> Result<usize, CliError> {
    let n = episodes.unwrap_or(given.map_or(100, |g| g.len()));
    if n == 0 {
        return Err(CliError::input("--episodes must be >= 1"));
    }
    Ok(n)
}

/// The paths of `--paths FILE`, for the path task (an error for any other).
pub fn given_paths(
    exp: &Experiment,
    file: Option<&Path>,
) -> Result<Option<Vec<GivenPath>>, CliError> {
    let Some(file) = file else {
        return Ok(None);
    };
    if exp.task.kind != TaskKind::Path {
        return Err(CliError::input(
            "--paths: only the path task (task.kind = \"path\") follows paths",
        ));
    }
    let text = std::fs::read_to_string(file)
        .map_err(|e| CliError::input(format!("{}: cannot read: {e}", file.display())))?;
    let origin = file.display().to_string();
    let paths = parse_paths(&text, &origin, mmrl::tasks::MAX_COORDINATE_M)?;
    Ok(Some(paths))
}

/// The config's task env, playing `given` paths in turn when there are some.
pub fn task_env(
    exp: &Experiment,
    db: &Arc<Database>,
    search: &Arc<BlockSearch>,
    given: Option<Vec<GivenPath>>,
) -> TaskEnv {
    let mut env = TaskEnv::new(db.clone(), search.clone(), &exp.motion, &exp.task);
    if let (Some(paths), Some(path)) = (given, env.path_task_mut()) {
        path.play_given(paths);
    }
    env
}

/// The path task's three hand-made controllers on the same paths, the configured one first.
fn report_path_baselines(
    exp: &Experiment,
    given: Option<Vec<GivenPath>>,
    episodes: usize,
    seed: u64,
    json: bool,
) -> CliResult {
    let (db, search) = load_database(exp)?;
    let first = exp.scripted.path_query;
    let order = std::iter::once(first).chain(PathQuery::ALL.into_iter().filter(|&q| q != first));
    let mut reports = serde_json::Map::new();
    for query in order {
        let scripted = ScriptedConfig {
            path_query: query,
            ..exp.scripted
        };
        let env = task_env(exp, &db, &search, given.clone());
        let summary = run_baseline_on(env, &scripted, Sight::Sensor, episodes, seed);
        if !json {
            println!("# scripted.path_query = \"{}\"", query.name());
            print_report(&summary, false);
        }
        let value = serde_json::to_value(&summary).expect("reports serialize");
        reports.insert(query.name().into(), value);
    }
    if json {
        print_report(&reports, true);
    }
    Ok(())
}

/// Runs the scripted controller planning with `sight` for `episodes` and prints its report
/// (`mmrl baseline`, `mmrl bench oracle`).
pub fn report_scripted(
    exp: &Experiment,
    sight: Sight,
    episodes: usize,
    seed: u64,
    json: bool,
) -> CliResult {
    needs_motion_task(exp)?;
    let (db, search) = load_database(exp)?;
    let summary = run_baseline(
        db,
        search,
        &exp.motion,
        &exp.task,
        &exp.scripted,
        sight,
        episodes,
        seed,
    );
    print_report(&summary, json);
    Ok(())
}

pub fn synth(out: &Path) -> CliResult {
    std::fs::create_dir_all(out)
        .map_err(|e| CliError::input(format!("{}: cannot create: {e}", out.display())))?;
    let clips = mmrl::motion::synth::generate();
    for clip in &clips {
        let path = out.join(format!("{}.bvh", clip.name));
        clip.bvh
            .save(&path)
            .map_err(|e| CliError::runtime(e.to_string()))?;
    }
    eprintln!("wrote {} clips to {}", clips.len(), out.display());
    Ok(())
}
