//! `mmrl._native`: mmrl's tasks and runtime for Python. The Gymnasium classes of the `mmrl`
//! package (`mmrl/`) wrap it: [`env::Env`] one environment, [`vector::VectorEnv`] many
//! stepped in Rust threads, [`character::Character`] an exported bundle as a game plays it.

mod character;
mod env;
mod episode;
mod render;
mod vector;
mod world;

use pyo3::prelude::*;
use std::sync::{Mutex, MutexGuard};

/// The state behind a Python object. A panic cannot cross into Python (PyO3 turns it into
/// an exception), so a poisoned lock still holds a usable value.
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<env::Env>()?;
    m.add_class::<vector::VectorEnv>()?;
    m.add_class::<character::Character>()?;
    let tasks: Vec<&str> = world::TASKS.iter().map(|(name, _)| *name).collect();
    m.add("TASKS", tasks)?;
    m.add("EPISODE_COLUMNS", vector::EPISODE_COLUMNS)?;
    Ok(())
}
