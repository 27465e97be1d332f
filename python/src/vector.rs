//! `mmrl._native.VectorEnv`: many envs of one task, stepped in Rust threads with the GIL
//! released, writing straight into the caller's numpy arrays.

use crate::env::Layout;
use crate::episode::Episodes;
use crate::lock;
use crate::world::{experiment, World};
use numpy::{PyReadonlyArray2, PyReadwriteArray1, PyReadwriteArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use std::sync::Mutex;

/// Columns of the episode-summary array the step fills for every env whose episode ended:
/// success, collision, timeout (0 or 1), time to the goal (s, NaN without success), final
/// distance (m), return, steps.
pub const EPISODE_COLUMNS: usize = 7;

/// One env of the vector and what its next step must do first.
struct Slot {
    episodes: Episodes,
    /// Its last step ended an episode: the next step resets it instead (Gymnasium's
    /// next-step autoreset).
    reset_next: bool,
}

/// One env's rows of the output arrays.
struct Rows<'a> {
    obs: &'a mut [f32],
    reward: &'a mut f32,
    terminated: &'a mut bool,
    truncated: &'a mut bool,
    episode: &'a mut [f32],
    teacher: Option<&'a mut [f32]>,
}

impl Slot {
    /// Resets (when its last step ended an episode) or plays `action`, filling `rows`.
    fn advance(&mut self, action: &[f32], rows: &mut Rows<'_>) -> Result<(), String> {
        *rows.terminated = false;
        *rows.truncated = false;
        *rows.reward = 0.0;
        rows.episode.fill(f32::NAN);
        if self.reset_next {
            self.episodes.reset(None, rows.obs);
            self.reset_next = false;
        } else {
            let outcome = self.episodes.step(action, rows.obs)?;
            *rows.reward = outcome.reward;
            *rows.terminated = outcome.terminated;
            *rows.truncated = outcome.truncated;
            if let Some(e) = outcome.episode {
                let time = if e.success { e.time_s } else { f32::NAN };
                rows.episode.copy_from_slice(&[
                    e.success as u8 as f32,
                    e.collision as u8 as f32,
                    e.timeout as u8 as f32,
                    time,
                    e.final_distance,
                    e.episode_return,
                    e.steps as f32,
                ]);
                self.reset_next = true;
            }
        }
        if let Some(teacher) = rows.teacher.as_deref_mut() {
            self.episodes.teacher_action(teacher);
        }
        Ok(())
    }
}

struct Inner {
    slots: Vec<Slot>,
    layout: Layout,
    pool: rayon::ThreadPool,
}

/// `num_envs` envs of one task (the Gymnasium class `mmrl.MmrlVectorEnv` wraps it).
#[pyclass(module = "mmrl._native")]
pub struct VectorEnv {
    inner: Mutex<Inner>,
}

/// Splits `data` into one row of `width` numbers per env.
fn rows_of(data: &mut [f32], width: usize) -> Vec<&mut [f32]> {
    data.chunks_mut(width.max(1)).collect()
}

#[pymethods]
impl VectorEnv {
    /// As `Env`, `num_envs` times over one shared database; `threads` (0: every core)
    /// step them.
    #[new]
    #[pyo3(signature = (task, num_envs, config=None, overrides=Vec::new(), teacher=None, threads=0))]
    fn new(
        task: &str,
        num_envs: usize,
        config: Option<&str>,
        overrides: Vec<String>,
        teacher: Option<bool>,
        threads: usize,
    ) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(PyValueError::new_err("num_envs must be at least 1"));
        }
        let world = World::new(experiment(task, config, &overrides)?)?;
        let slots: Vec<Slot> = (0..num_envs)
            .map(|_| Slot {
                episodes: Episodes::new(world.env()),
                reset_next: false,
            })
            .collect();
        let layout = Layout::of(&world, &slots[0].episodes, teacher);
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let threads = if threads == 0 { cores } else { threads }.min(num_envs);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| PyRuntimeError::new_err(format!("the env threads: {e}")))?;
        Ok(Self {
            inner: Mutex::new(Inner {
                slots,
                layout,
                pool,
            }),
        })
    }

    fn layout<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        lock(&self.inner).layout.to_dict(py)
    }

    /// Resets every env, env `i` with `seeds[i]` (None: its sequence goes on), writing
    /// into `obs` `[num_envs, observation_size]` and `teacher` `[num_envs, action_size]`.
    #[pyo3(signature = (seeds, obs, teacher=None))]
    fn reset(
        &self,
        py: Python<'_>,
        seeds: Vec<Option<u64>>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut teacher: Option<PyReadwriteArray2<'_, f32>>,
    ) -> PyResult<()> {
        let mut guard = lock(&self.inner);
        let inner = &mut *guard;
        let n = inner.slots.len();
        if seeds.len() != n {
            return Err(PyValueError::new_err(format!(
                "{} seeds for {n} envs",
                seeds.len()
            )));
        }
        check_shape("obs", obs.shape(), [n, inner.layout.observation_size])?;
        let obs = obs.as_slice_mut()?;
        let mut teacher_rows = match teacher.as_mut() {
            Some(t) => {
                check_shape("teacher", t.shape(), [n, inner.layout.action_size])?;
                Some(rows_of(t.as_slice_mut()?, inner.layout.action_size))
            }
            None => None,
        };
        let width = inner.layout.observation_size;
        py.detach(|| {
            for (i, (slot, obs)) in inner
                .slots
                .iter_mut()
                .zip(obs.chunks_mut(width))
                .enumerate()
            {
                slot.episodes.reset(seeds[i], obs);
                slot.reset_next = false;
                if let Some(rows) = teacher_rows.as_mut() {
                    slot.episodes.teacher_action(rows[i]);
                }
            }
        });
        Ok(())
    }

    /// Steps every env with its row of `actions` (an env whose last step ended an episode
    /// is reset instead and its action ignored), writing every output array in place;
    /// returns how many episodes ended.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (actions, obs, rewards, terminated, truncated, episodes, teacher=None))]
    fn step(
        &self,
        py: Python<'_>,
        actions: PyReadonlyArray2<'_, f32>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut rewards: PyReadwriteArray1<'_, f32>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
        mut episodes: PyReadwriteArray2<'_, f32>,
        mut teacher: Option<PyReadwriteArray2<'_, f32>>,
    ) -> PyResult<usize> {
        let mut guard = lock(&self.inner);
        let inner = &mut *guard;
        let n = inner.slots.len();
        let (od, ad) = (inner.layout.observation_size, inner.layout.action_size);
        check_shape("actions", actions.shape(), [n, ad])?;
        check_shape("obs", obs.shape(), [n, od])?;
        check_shape("episodes", episodes.shape(), [n, EPISODE_COLUMNS])?;
        let actions = actions.as_slice()?;
        if let Some(k) = actions.iter().position(|a| !a.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "actions[{}, {}] is {}: actions must be finite",
                k / ad,
                k % ad,
                actions[k]
            )));
        }
        let rewards = rewards.as_slice_mut()?;
        let terminated = terminated.as_slice_mut()?;
        let truncated = truncated.as_slice_mut()?;
        if [rewards.len(), terminated.len(), truncated.len()] != [n; 3] {
            return Err(PyValueError::new_err(format!(
                "rewards, terminated and truncated must hold {n} values each"
            )));
        }
        let teacher_rows: Vec<Option<&mut [f32]>> = match teacher.as_mut() {
            Some(t) => {
                check_shape("teacher", t.shape(), [n, ad])?;
                rows_of(t.as_slice_mut()?, ad)
                    .into_iter()
                    .map(Some)
                    .collect()
            }
            None => (0..n).map(|_| None).collect(),
        };
        let mut jobs: Vec<(&mut Slot, &[f32], Rows<'_>)> = inner
            .slots
            .iter_mut()
            .zip(actions.chunks(ad))
            .zip(obs.as_slice_mut()?.chunks_mut(od))
            .zip(
                rewards
                    .iter_mut()
                    .zip(terminated.iter_mut().zip(truncated.iter_mut())),
            )
            .zip(
                episodes
                    .as_slice_mut()?
                    .chunks_mut(EPISODE_COLUMNS)
                    .zip(teacher_rows),
            )
            .map(
                |(
                    (((slot, action), obs), (reward, (terminated, truncated))),
                    (episode, teacher),
                )| {
                    let rows = Rows {
                        obs,
                        reward,
                        terminated,
                        truncated,
                        episode,
                        teacher,
                    };
                    (slot, action, rows)
                },
            )
            .collect();
        let pool = &inner.pool;
        py.detach(|| step_all(&mut jobs, pool))
            .map_err(PyRuntimeError::new_err)?;
        Ok(inner.slots.iter().filter(|s| s.reset_next).count())
    }
}

/// Advances every job, in parallel on `pool` (on this thread alone when it has one).
fn step_all(
    jobs: &mut [(&mut Slot, &[f32], Rows<'_>)],
    pool: &rayon::ThreadPool,
) -> Result<(), String> {
    let advance =
        |(slot, action, rows): &mut (&mut Slot, &[f32], Rows<'_>)| slot.advance(action, rows);
    if pool.current_num_threads() <= 1 {
        return jobs.iter_mut().try_for_each(advance);
    }
    let per_thread = jobs.len().div_ceil(pool.current_num_threads());
    pool.install(|| {
        jobs.par_chunks_mut(per_thread)
            .try_for_each(|part| part.iter_mut().try_for_each(advance))
    })
}

fn check_shape(name: &str, shape: &[usize], expected: [usize; 2]) -> PyResult<()> {
    if shape == expected {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!(
            "{name} has shape {shape:?}, expected {expected:?}"
        )))
    }
}
