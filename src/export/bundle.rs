//! A bundle: the folder `mmrl export` writes and the runtime loads.
//!
//! ```text
//! bundle/
//!   manifest.json        Manifest: format, units and axes, timing, layouts, a sha256 per file
//!   policy.onnx          observation -> action, normalization inside (opset 15)
//!   motion.safetensors   the motion database (see crate::export::motion_file)
//!   config.toml          the experiment the policy was trained in
//!   golden.safetensors   observations and the actions mmrl computes for them
//! ```

use crate::config::Experiment;
use crate::export::motion_file::{read_database, MOTION_FILE};
use crate::motion::database::Database;
use crate::motion::features::POSE_DIM;
use crate::policy::digest::sha256_hex;
use crate::policy::net::{PolicyLayout, PolicyNet};
use crate::policy::observation::ObservationSpec;
use crate::tasks::TaskConfig;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

pub const MANIFEST_FILE: &str = "manifest.json";
pub const POLICY_FILE: &str = "policy.onnx";
pub const CONFIG_FILE: &str = "config.toml";
pub const GOLDEN_FILE: &str = "golden.safetensors";
/// `manifest.json`'s `format`, and the version of the layout this build reads and writes.
pub const FORMAT: &str = "mmrl-bundle";
pub const VERSION: u32 = 1;

/// `manifest.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub version: u32,
    pub mmrl_version: String,
    pub experiment: String,
    pub task: String,
    /// `"m"`: every length, in every file.
    pub units: String,
    /// `"+Y"`, right-handed; the character faces +Z in its own frame, +X is its left.
    pub up_axis: String,
    pub handedness: String,
    pub forward_axis: String,
    /// `"x, y, z, w"`.
    pub quaternion_order: String,
    /// The motion's frame rate, and the control step: a query every `frames_per_step` frames.
    pub fps: f32,
    pub frames_per_step: usize,
    pub control_step_s: f32,
    pub observation: ObservationLayout,
    pub action: ActionLayout,
    pub policy: PolicyLayout,
    /// How many golden pairs `golden.safetensors` holds, and how many of them are near-ties
    /// of the mixture's two largest weights (their action may flip between runtimes).
    pub golden_pairs: usize,
    pub golden_near_ties: usize,
    /// sha256 (hex) of every other file of the bundle, by name.
    pub files: BTreeMap<String, String>,
}

/// What the policy's input holds, part by part.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObservationLayout {
    pub size: usize,
    pub parts: Vec<ObservationPart>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObservationPart {
    pub name: String,
    pub start: usize,
    pub len: usize,
    pub meaning: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActionLayout {
    pub size: usize,
    pub meaning: String,
}

/// The query the action is, in words (the manifest's `action.meaning`).
pub const ACTION_MEANING: &str = "the motion-matching query's 12 trajectory numbers, normalized \
    as motion.safetensors' features.mean / features.scale (entries 15..27): the root's ground \
    position (x, z) at the three future times, then its facing (x, z) there, in the character's \
    frame";

/// The parts of the policy's observation for a task config.
pub fn observation_parts(task: &TaskConfig, spec: &ObservationSpec) -> Vec<ObservationPart> {
    let mut parts = Vec::new();
    let mut at = 0;
    let mut push = |name: &str, len: usize, meaning: String| {
        parts.push(ObservationPart {
            name: name.into(),
            start: at,
            len,
            meaning,
        });
        at += len;
    };
    if let Some([c, h, w]) = spec.grid {
        let cells = h * w;
        let meaning = format!(
            "{c} channels of {h} x {w} cells over {} m around the character, rows forward, \
             columns to its left: occupancy now{}{}{}",
            task.sensor_size_m,
            if task.sensor_channels == 2 {
                format!(", occupancy {} s from now", task.sensor_second_channel_s)
            } else {
                String::new()
            },
            if task.sensor_velocity {
                ", box velocity x, z"
            } else {
                ""
            },
            if task.memory_size_m > 0.0 {
                ", memory"
            } else {
                ""
            },
        );
        push("sensor", c * cells, meaning);
    }
    push(
        "pose",
        POSE_DIM,
        "the pose features, raw: left and right foot positions, their velocities, the hip \
         velocity (x, y, z each, m and m/s, character frame)"
            .into(),
    );
    if task.kind == crate::tasks::TaskKind::Path {
        let p = &task.path;
        push(
            "path",
            2 * p.points,
            format!(
                "{} points of the path ahead (x, z; character frame, m), {} s of the target \
                 speed apart",
                p.points, p.point_spacing_s
            ),
        );
        push(
            "schedule",
            3,
            "the target speed (m/s), what is left of the path (m, at most 10) and how far \
             behind the target speed's schedule the character is (s, at most 5)"
                .into(),
        );
        return parts;
    }
    push(
        "goal",
        2,
        "the goal (x, z) in the character's frame (m)".into(),
    );
    if task.observe_previous_query {
        push("previous_query", 12, "the last step's action".into());
    }
    if task.route_points > 0 && spec.grid.is_some() {
        push(
            "route",
            2 * task.route_points,
            format!(
                "{} points of the way to the goal around the boxes, {} m apart (x, z; character frame)",
                task.route_points, task.route_spacing_m
            ),
        );
    }
    if task.contact_rays > 0 && spec.grid.is_some() {
        push(
            "contact",
            crate::tasks::obstacles::contact::ContactRays::of(task).len(),
            format!(
                "the time to contact along {} headings from straight ahead towards the left, at \
                 {} then {} m/s: how soon walking straight that way would touch a box, over {} \
                 s, as a fraction of it (1: free)",
                task.contact_rays,
                task.contact_speeds_m_s[0],
                task.contact_speeds_m_s[1],
                task.contact_horizon_s
            ),
        );
    }
    let _ = at;
    parts
}

/// A loaded bundle: what the runtime plays.
pub struct Bundle {
    pub manifest: Manifest,
    pub experiment: Experiment,
    pub database: Database,
    pub policy: PolicyNet,
}

fn read(dir: &Path, name: &str) -> Result<Vec<u8>, String> {
    let path = dir.join(name);
    std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))
}

impl Bundle {
    /// Loads the bundle in `dir`: the manifest's format and version, then every file against
    /// its sha256, then their contents. The error names the file and what is wrong.
    pub fn load(dir: &Path) -> Result<Bundle, String> {
        let manifest_path = dir.join(MANIFEST_FILE);
        let text = read(dir, MANIFEST_FILE)?;
        let at = |e: String| format!("{}: {e}", manifest_path.display());
        let value: serde_json::Value =
            serde_json::from_slice(&text).map_err(|e| at(format!("not JSON: {e}")))?;
        if value["format"] != FORMAT {
            return Err(at(format!(
                "not an mmrl bundle (format {})",
                value["format"]
            )));
        }
        if value["version"] != VERSION {
            return Err(at(format!(
                "bundle version {} is not the {VERSION} this build reads: export it again with this mmrl",
                value["version"]
            )));
        }
        let manifest: Manifest = serde_json::from_value(value).map_err(|e| at(e.to_string()))?;
        let mut contents = BTreeMap::new();
        for name in [POLICY_FILE, MOTION_FILE, CONFIG_FILE] {
            let bytes = read(dir, name)?;
            let want = manifest
                .files
                .get(name)
                .ok_or_else(|| at(format!("lists no sha256 for {name}")))?;
            if sha256_hex(&bytes) != *want {
                return Err(format!(
                    "{}: is damaged: its sha256 differs from the one in {MANIFEST_FILE}",
                    dir.join(name).display()
                ));
            }
            contents.insert(name, bytes);
        }
        let config_path = dir.join(CONFIG_FILE);
        let config = std::str::from_utf8(&contents[CONFIG_FILE])
            .map_err(|e| format!("{}: {e}", config_path.display()))?;
        let experiment =
            Experiment::from_toml_str(config, &config_path.display().to_string(), &[])?;
        let motion_path = dir.join(MOTION_FILE);
        let database = read_database(&contents[MOTION_FILE], &motion_path)
            .map_err(|e| format!("{}: {e}", motion_path.display()))?;
        let policy = PolicyNet::from_onnx(&contents[POLICY_FILE], &manifest.policy)
            .map_err(|e| format!("{}: {e}", dir.join(POLICY_FILE).display()))?;
        if policy.observation_size() != manifest.observation.size {
            return Err(at(format!(
                "the observation has {} numbers, the policy reads {}",
                manifest.observation.size,
                policy.observation_size()
            )));
        }
        Ok(Bundle {
            manifest,
            experiment,
            database,
            policy,
        })
    }
}
