//! A task by name, its config, and the motion database its environments share.

use mmrl::config::Experiment;
use mmrl::motion::block_search::BlockSearch;
use mmrl::motion::database::Database;
use mmrl::motion::envelope::trajectory_bounds;
use mmrl::rl::env::Env;
use mmrl::tasks::task_env::{load_motion, TaughtEnv};
use mmrl::tasks::TaskKind;
use pyo3::exceptions::PyValueError;
use pyo3::PyResult;
use std::path::Path;
use std::sync::Arc;

/// The tasks `mmrl.make` knows, and the config each starts from (the repository's own,
/// built into the module so an installed package needs no checkout).
pub const TASKS: [(&str, &str); 4] = [
    ("goal", include_str!("../../configs/goal.toml")),
    ("obstacles", include_str!("../../configs/obstacles.toml")),
    ("navigate", include_str!("../../configs/navigate.toml")),
    ("path", include_str!("../../configs/path.toml")),
];

/// The task kind a task name plays.
fn kind_of(task: &str) -> Option<TaskKind> {
    match task {
        "goal" => Some(TaskKind::Goal),
        "obstacles" | "navigate" => Some(TaskKind::Obstacles),
        "path" => Some(TaskKind::Path),
        _ => None,
    }
}

/// The experiment of `task`: its built-in config, or the file `config` (which must be of the
/// same kind), with `overrides` (`KEY=VALUE`, as `--set`) applied.
pub fn experiment(task: &str, config: Option<&str>, overrides: &[String]) -> PyResult<Experiment> {
    let Some(kind) = kind_of(task) else {
        let names: Vec<&str> = TASKS.iter().map(|(name, _)| *name).collect();
        return Err(PyValueError::new_err(format!(
            "unknown task {task:?}: one of {}",
            names.join(", ")
        )));
    };
    let exp = match config {
        Some(path) => Experiment::load(Path::new(path), overrides),
        None => {
            let text = TASKS.iter().find(|(name, _)| *name == task).unwrap().1;
            Experiment::from_toml_str(text, &format!("configs/{task}.toml"), overrides)
        }
    }
    .map_err(PyValueError::new_err)?;
    if exp.task.kind != kind {
        return Err(PyValueError::new_err(format!(
            "{}: task.kind = {:?} is not the {task} task",
            config.unwrap_or(task),
            exp.task.kind
        )));
    }
    Ok(exp)
}

/// A config made ready to play: the experiment and the database every env of it shares.
pub struct World {
    pub exp: Experiment,
    pub db: Arc<Database>,
    pub search: Arc<BlockSearch>,
}

impl World {
    /// Loads the database; for the obstacle task also checks that its boxes leave a way
    /// through (as the command line does before any run).
    pub fn new(exp: Experiment) -> PyResult<World> {
        let (db, search) = load_motion(&exp.motion, &exp.task, exp.experiment.seed)
            .map_err(PyValueError::new_err)?;
        Ok(World { exp, db, search })
    }

    /// A fresh env of the task, with its scripted teacher beside it.
    pub fn env(&self) -> TaughtEnv {
        TaughtEnv::new(
            self.db.clone(),
            self.search.clone(),
            &self.exp.motion,
            &self.exp.task,
            self.exp.scripted,
        )
    }

    /// The range of each action number: the database's normalized trajectory features
    /// ([`trajectory_bounds`]).
    pub fn action_bounds(&self) -> (Vec<f32>, Vec<f32>) {
        let (low, high) = trajectory_bounds(&self.db);
        (low.to_vec(), high.to_vec())
    }

    /// The range of each observation number: the sensor grid's occupancy and memory
    /// channels lie in 0..1; box velocities and the state vector are unbounded.
    pub fn observation_bounds(&self, env: &TaughtEnv) -> (Vec<f32>, Vec<f32>) {
        let spec = env.observation_spec();
        let mut low = vec![f32::NEG_INFINITY; spec.size()];
        let mut high = vec![f32::INFINITY; spec.size()];
        if let (Some([channels, h, w]), Some(obstacles)) = (spec.grid, env.env.obstacles()) {
            let cells = h * w;
            let velocity = obstacles.velocity_channels();
            for c in (0..channels).filter(|c| !velocity.contains(c)) {
                low[c * cells..(c + 1) * cells].fill(0.0);
                high[c * cells..(c + 1) * cells].fill(1.0);
            }
        }
        (low, high)
    }
}
