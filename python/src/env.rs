//! `mmrl._native.Env`: one task environment, stepped from Python.

use crate::episode::{Episodes, Outcome};
use crate::lock;
use crate::render;
use crate::world::{experiment, World};
use mmrl::rl::env::{Env as _, EpisodeInfo};
use numpy::{PyArray1, PyArray3, PyReadonlyArray1};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Mutex;

/// What the task and its config say about an env's spaces and clock.
pub struct Layout {
    pub observation_size: usize,
    pub action_size: usize,
    pub grid: Option<[usize; 3]>,
    pub state: usize,
    pub critic: usize,
    pub observation_low: Vec<f32>,
    pub observation_high: Vec<f32>,
    pub action_low: Vec<f32>,
    pub action_high: Vec<f32>,
    pub taught: bool,
    pub step_seconds: f32,
    pub max_steps: u32,
    pub config_toml: String,
}

impl Layout {
    /// `teacher`: report the teacher's action (None: when the config trains with it).
    pub fn of(world: &World, episodes: &Episodes, teacher: Option<bool>) -> Layout {
        let env = &episodes.env;
        let spec = env.observation_spec();
        let (observation_low, observation_high) = world.observation_bounds(env);
        let (action_low, action_high) = world.action_bounds();
        Layout {
            observation_size: spec.size(),
            action_size: env.action_size(),
            grid: spec.grid,
            state: spec.state,
            critic: spec.critic,
            observation_low,
            observation_high,
            action_low,
            action_high,
            taught: teacher.unwrap_or(world.exp.ppo.teacher_coef > 0.0),
            step_seconds: world.exp.motion.step_seconds,
            max_steps: world.exp.task.max_steps,
            config_toml: world.exp.to_toml(),
        }
    }

    /// The layout as a dict, for the Gymnasium classes to build their spaces from.
    pub fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("observation_size", self.observation_size)?;
        d.set_item("action_size", self.action_size)?;
        d.set_item("grid", self.grid.map(|[c, h, w]| (c, h, w)))?;
        d.set_item("state", self.state)?;
        d.set_item("critic", self.critic)?;
        d.set_item(
            "observation_low",
            PyArray1::from_slice(py, &self.observation_low),
        )?;
        d.set_item(
            "observation_high",
            PyArray1::from_slice(py, &self.observation_high),
        )?;
        d.set_item("action_low", PyArray1::from_slice(py, &self.action_low))?;
        d.set_item("action_high", PyArray1::from_slice(py, &self.action_high))?;
        d.set_item("taught", self.taught)?;
        d.set_item("step_seconds", self.step_seconds)?;
        d.set_item("max_steps", self.max_steps)?;
        d.set_item("config", &self.config_toml)?;
        Ok(d)
    }
}

/// The episode summary `info` carries on the step that ends an episode.
pub fn episode_dict<'py>(py: Python<'py>, e: &EpisodeInfo) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("success", e.success)?;
    d.set_item("collision", e.collision)?;
    d.set_item("timeout", e.timeout)?;
    d.set_item(
        "time_to_goal_s",
        if e.success { e.time_s } else { f32::NAN },
    )?;
    d.set_item("final_distance_m", e.final_distance)?;
    d.set_item("episode_return", e.episode_return)?;
    d.set_item("episode_steps", e.steps)?;
    Ok(d)
}

/// An observation or an action handed to Python.
type Array<'py> = Bound<'py, PyArray1<f32>>;

/// What `step` returns: observation, reward, terminated, truncated, the episode summary
/// (on the step that ends one) and the teacher's action (when it is on).
type StepResult<'py> = (
    Array<'py>,
    f32,
    bool,
    bool,
    Option<Bound<'py, PyDict>>,
    Option<Array<'py>>,
);

struct Inner {
    episodes: Episodes,
    obs: Vec<f32>,
    teacher: Option<Vec<f32>>,
    layout: Layout,
}

/// One environment of an mmrl task (the Gymnasium class `mmrl.MmrlEnv` wraps it).
#[pyclass(module = "mmrl._native")]
pub struct Env {
    inner: Mutex<Inner>,
}

#[pymethods]
impl Env {
    /// `task`: goal, obstacles, navigate or path; `config`: a TOML file instead of the
    /// task's own; `overrides`: `KEY=VALUE` as `--set`; `teacher`: report the scripted
    /// teacher's action (None: when the config trains with it); `render`: track the full
    /// pose, for `render()`.
    #[new]
    #[pyo3(signature = (task, config=None, overrides=Vec::new(), teacher=None, render=false))]
    fn new(
        task: &str,
        config: Option<&str>,
        overrides: Vec<String>,
        teacher: Option<bool>,
        render: bool,
    ) -> PyResult<Self> {
        let world = World::new(experiment(task, config, &overrides)?)?;
        let mut episodes = Episodes::new(world.env());
        if render {
            episodes.env.env.goal_env_mut().track_poses();
        }
        let layout = Layout::of(&world, &episodes, teacher);
        let inner = Inner {
            obs: vec![0.0; layout.observation_size],
            teacher: layout.taught.then(|| vec![0.0; layout.action_size]),
            episodes,
            layout,
        };
        Ok(Self {
            inner: Mutex::new(inner),
        })
    }

    /// Spaces, clock and the resolved config.
    fn layout<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        lock(&self.inner).layout.to_dict(py)
    }

    /// Starts an episode; returns its first observation and the teacher's action (or None).
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<(Array<'py>, Option<Array<'py>>)> {
        let mut guard = lock(&self.inner);
        let inner = &mut *guard;
        inner.episodes.reset(seed, &mut inner.obs);
        let teacher = inner.teacher_answer(py);
        Ok((PyArray1::from_slice(py, &inner.obs), teacher))
    }

    /// Plays one control step: (observation, reward, terminated, truncated, episode summary
    /// or None, teacher's action or None).
    fn step<'py>(
        &self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f32>,
    ) -> PyResult<StepResult<'py>> {
        let mut guard = lock(&self.inner);
        let inner = &mut *guard;
        let action = action.as_slice()?;
        if action.len() != inner.layout.action_size {
            return Err(PyValueError::new_err(format!(
                "action has {} numbers, the task takes {}",
                action.len(),
                inner.layout.action_size
            )));
        }
        if let Some(k) = action.iter().position(|a| !a.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "action[{k}] is {}: actions must be finite",
                action[k]
            )));
        }
        let Outcome {
            reward,
            terminated,
            truncated,
            episode,
        } = inner
            .episodes
            .step(action, &mut inner.obs)
            .map_err(PyRuntimeError::new_err)?;
        let episode = episode.map(|e| episode_dict(py, &e)).transpose()?;
        let teacher = inner.teacher_answer(py);
        Ok((
            PyArray1::from_slice(py, &inner.obs),
            reward,
            terminated,
            truncated,
            episode,
            teacher,
        ))
    }

    /// A top view of the character, its goal, path and boxes, `[height, width, 3]` bytes.
    /// Needs the env made with `render=True`.
    fn render<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let inner = lock(&self.inner);
        let task = &inner.episodes.env.env;
        if task.goal_env().output.is_none() {
            return Err(PyRuntimeError::new_err(
                "render() needs the env made with render_mode=\"rgb_array\"",
            ));
        }
        let image = render::top_view(task);
        let pixels = numpy::ndarray::Array3::from_shape_vec(
            (image.height as usize, image.width as usize, 3),
            image.rgb,
        )
        .expect("an image holds width x height x 3 bytes");
        Ok(PyArray3::from_owned_array(py, pixels))
    }
}

impl Inner {
    fn teacher_answer<'py>(&mut self, py: Python<'py>) -> Option<Array<'py>> {
        let out = self.teacher.as_mut()?;
        self.episodes.teacher_action(out);
        Some(PyArray1::from_slice(py, out))
    }
}
