//! `mmrl._native.Character`: the runtime (`mmrl::runtime::Character`) a game drives, from an
//! exported bundle.

use crate::lock;
use glam::Vec2;
use mmrl::runtime::{BoxMotion, Character as RuntimeCharacter, PoseFrame};
use mmrl::tasks::obstacles::boxes::MovingBox;
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::Path;
use std::sync::Mutex;

/// Numbers of one box row handed to `set_boxes`: centre x, z; half length, half width;
/// heading (radians about +Y, 0 along +Z); velocity x, z.
const BOX_COLUMNS: usize = 7;

/// A character played from a bundle (`mmrl export`), stepped by the game's clock.
#[pyclass(module = "mmrl._native")]
pub struct Character {
    inner: Mutex<RuntimeCharacter>,
}

fn runtime_error(message: String) -> PyErr {
    PyRuntimeError::new_err(message)
}

impl Character {
    fn with<T>(&self, f: impl FnOnce(&mut RuntimeCharacter) -> T) -> T {
        f(&mut lock(&self.inner))
    }
}

#[pymethods]
impl Character {
    /// Loads the bundle folder `bundle_dir`.
    #[new]
    fn new(bundle_dir: &str) -> PyResult<Self> {
        let character =
            RuntimeCharacter::load(Path::new(bundle_dir)).map_err(PyValueError::new_err)?;
        Ok(Self {
            inner: Mutex::new(character),
        })
    }

    /// Places the character at `(x, z)` facing `heading` (radians about +Y), standing in the
    /// database frame `frame` (None: the calmest one).
    #[pyo3(signature = (x=0.0, z=0.0, heading=0.0, frame=None))]
    fn reset(&self, x: f32, z: f32, heading: f32, frame: Option<usize>) -> PyResult<()> {
        self.with(|c| c.reset(x, z, heading, frame))
            .map_err(runtime_error)
    }

    fn set_goal(&self, x: f32, z: f32) -> PyResult<()> {
        self.with(|c| c.set_goal(x, z)).map_err(runtime_error)
    }

    fn clear_goal(&self) {
        self.with(|c| c.clear_goal())
    }

    /// The path task: follow `points` (`[n, 2]`, x and z in metres) at `speed` m/s.
    fn set_path(&self, points: PyReadonlyArray2<'_, f32>, speed: f32) -> PyResult<()> {
        let shape = points.shape();
        if shape.len() != 2 || shape[1] != 2 {
            return Err(PyValueError::new_err(format!(
                "set_path: points has shape {shape:?}, expected [n, 2]"
            )));
        }
        let flat = points.as_slice()?;
        let points: Vec<[f32; 2]> = flat.chunks(2).map(|p| [p[0], p[1]]).collect();
        self.with(|c| c.set_path(&points, speed))
            .map_err(runtime_error)
    }

    /// The level's still boxes, `[n, 7]` as for `set_boxes` (velocities 0), handed over once
    /// and kept across resets: the character sees those near it beside the moving ones.
    fn set_static_boxes(&self, boxes: PyReadonlyArray2<'_, f32>) -> PyResult<()> {
        let boxes = read_boxes("set_static_boxes", &boxes)?;
        self.with(|c| c.set_static_boxes(&boxes))
            .map_err(runtime_error)
    }

    /// The obstacles, `[n, 7]`: centre x, z, half length, half width, heading, velocity x, z.
    /// They move straight on until the next call, or as in training (bouncing off the
    /// area's edge) with `as_trained=True`.
    #[pyo3(signature = (boxes, as_trained=false))]
    fn set_boxes(&self, boxes: PyReadonlyArray2<'_, f32>, as_trained: bool) -> PyResult<()> {
        let boxes = read_boxes("set_boxes", &boxes)?;
        let motion = if as_trained {
            BoxMotion::AsTrained
        } else {
            BoxMotion::Straight
        };
        self.with(|c| {
            c.set_box_motion(motion);
            c.set_boxes(&boxes)
        })
        .map_err(runtime_error)
    }

    /// Advances the clock by `dt` seconds (0 to 1), asking the policy every control step.
    fn step(&self, py: Python<'_>, dt: f32) -> PyResult<()> {
        let inner = &self.inner;
        py.detach(|| lock(inner).step(dt)).map_err(runtime_error)
    }

    /// The observation the policy would see now.
    fn observe<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        self.with(|c| PyArray1::from_slice(py, c.observe()))
    }

    /// Plays one control step with `action` instead of the bundle's policy (a policy
    /// trained elsewhere, reading `observe()`).
    fn step_with_action(&self, action: PyReadonlyArray1<'_, f32>) -> PyResult<()> {
        let action = action.as_slice()?;
        self.with(|c| c.step_with_action(action))
            .map_err(runtime_error)
    }

    /// Time, root, heading, goal, goals reached, collisions and the database frame shown.
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.with(|c| c.state());
        let d = PyDict::new(py);
        d.set_item("time_s", s.time_s)?;
        d.set_item("root", (s.root[0], s.root[1]))?;
        d.set_item("heading", s.heading)?;
        d.set_item("goal", s.goal.map(|g| (g[0], g[1])))?;
        d.set_item("goals_reached", s.goals_reached)?;
        d.set_item("collisions", s.collisions)?;
        d.set_item("database_frame", s.database_frame)?;
        Ok(d)
    }

    /// The pose shown (changes at the database's frame rate); with `interpolated=True`, the
    /// blend of the last two frames at the clock's time.
    #[pyo3(signature = (interpolated=false))]
    fn pose<'py>(&self, py: Python<'py>, interpolated: bool) -> PyResult<Bound<'py, PyDict>> {
        self.with(|c| {
            let pose = if interpolated {
                c.interpolated_pose()
            } else {
                c.pose()
            };
            pose_dict(py, pose)
        })
    }

    /// Joint names and parents (-1 for the root joint), in the pose's order.
    fn skeleton<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.with(|c| {
            let sk = c.skeleton();
            let d = PyDict::new(py);
            d.set_item("names", sk.names.clone())?;
            let parents: Vec<i64> = sk
                .parents
                .iter()
                .map(|p| p.map_or(-1, |p| p as i64))
                .collect();
            d.set_item("parents", parents)?;
            Ok(d)
        })
    }

    /// The bundle's manifest, as JSON text.
    fn manifest(&self) -> String {
        self.with(|c| serde_json::to_string(c.manifest()).unwrap_or_default())
    }
}

fn pose_dict<'py>(py: Python<'py>, pose: &PoseFrame) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("database_frame", pose.database_frame)?;
    d.set_item(
        "root_position",
        PyArray1::from_slice(py, &pose.root_position.to_array()),
    )?;
    d.set_item(
        "root_rotation",
        PyArray1::from_slice(py, &pose.root_rotation.to_array()),
    )?;
    let rotations: Vec<Vec<f32>> = pose
        .local_rotations
        .iter()
        .map(|q| q.to_array().to_vec())
        .collect();
    let translations: Vec<Vec<f32>> = pose
        .local_translations
        .iter()
        .map(|t| t.to_array().to_vec())
        .collect();
    d.set_item("local_rotations", PyArray2::from_vec2(py, &rotations)?)?;
    d.set_item(
        "local_translations",
        PyArray2::from_vec2(py, &translations)?,
    )?;
    Ok(d)
}

/// Boxes `[n, 7]` (centre x, z, half length, half width, heading, velocity x, z), or the
/// error `what` reports.
fn read_boxes(what: &str, boxes: &PyReadonlyArray2<'_, f32>) -> PyResult<Vec<MovingBox>> {
    let shape = boxes.shape();
    if shape.len() != 2 || shape[1] != BOX_COLUMNS {
        return Err(PyValueError::new_err(format!(
            "{what}: boxes has shape {shape:?}, expected [n, {BOX_COLUMNS}]"
        )));
    }
    Ok(boxes
        .as_slice()?
        .chunks(BOX_COLUMNS)
        .map(|b| MovingBox {
            center: Vec2::new(b[0], b[1]),
            axis: Vec2::new(b[4].sin(), b[4].cos()),
            half_extents: Vec2::new(b[2], b[3]),
            velocity: Vec2::new(b[5], b[6]),
        })
        .collect())
}
