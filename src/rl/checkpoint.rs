//! Checkpoints: writing them atomically, loading a policy for inference, inspecting them.
//!
//! A run folder looks like
//!
//! ```text
//! run/
//!   config.toml            the resolved experiment config (verbatim)
//!   metrics.csv            one row per update
//!   checkpoints/
//!     latest.txt           name of the newest complete checkpoint
//!     update_000050/
//!       model.bpk          ActorCritic weights (burnpack)
//!       optimizer.bpk      Adam state (burnpack)
//!       normalizer.bpk     observation / reward running statistics (f64, burnpack)
//!       config.toml        the resolved experiment config
//!       meta.json          CheckpointMeta
//! ```
//!
//! A checkpoint is written into `checkpoints/.tmp-<name>/`, renamed into place, and only then
//! named in `latest.txt` (itself replaced by rename). An interrupted write leaves at most a
//! stray temp folder; `latest.txt` always names a complete checkpoint.

use std::collections::BTreeMap;
use std::fmt;
use std::fs;
use std::path::{Path, PathBuf};

use burn::module::{ModuleVisitor, Param};
use burn::prelude::*;
use burn::store::burn_pack::{self, Scalar};
use burn::tensor::DType;
use serde::{Deserialize, Serialize};

use super::backend;
use super::error::RlError;
use super::networks::{ActorCritic, Architecture, GaussianPolicy};
use super::normalizer::{ObsNormalizer, RewardScaler, RunningMeanStd};
use super::ppo::{Metrics, ResumeState};
use crate::policy::digest::sha256_hex;

pub const MODEL_FILE: &str = "model.bpk";
pub const OPTIMIZER_FILE: &str = "optimizer.bpk";
pub const NORMALIZER_FILE: &str = "normalizer.bpk";
pub const CONFIG_FILE: &str = "config.toml";
pub const META_FILE: &str = "meta.json";
pub const LATEST_FILE: &str = "latest.txt";
pub const CHECKPOINTS_DIR: &str = "checkpoints";
/// Version of the checkpoint layout in `meta.json`.
pub const FORMAT: u32 = 1;

/// `meta.json`: what was trained, how far, and how to continue.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    pub format: u32,
    pub experiment: String,
    pub task: String,
    pub crate_version: String,
    pub seed: u64,
    /// Worker threads the run used (same seed + same threads = same numbers).
    pub threads: usize,
    pub steps: u64,
    pub updates: u64,
    pub wall_time_s: f64,
    pub last_metrics: Option<Metrics>,
    pub architecture: Architecture,
    /// Counters and RNG positions for `resume`.
    pub resume: ResumeState,
    /// The sha256 (hex) of each file written beside `meta.json`, by name: a file that was
    /// cut short or edited since is refused, naming it. Empty in checkpoints written before
    /// the hashes were kept (nothing is checked then).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub files: BTreeMap<String, String>,
}

/// The files of a checkpoint that `meta.json` carries a hash of.
pub const HASHED_FILES: [&str; 4] = [CONFIG_FILE, MODEL_FILE, NORMALIZER_FILE, OPTIMIZER_FILE];

/// Hashes of the [`HASHED_FILES`] in the checkpoint folder `ckpt`.
fn file_hashes(ckpt: &Path) -> Result<BTreeMap<String, String>, RlError> {
    HASHED_FILES
        .iter()
        .map(|name| {
            let path = ckpt.join(name);
            let bytes = fs::read(&path).map_err(|e| RlError::io(&path, e))?;
            Ok((name.to_string(), sha256_hex(&bytes)))
        })
        .collect()
}

/// Refuses a checkpoint whose files no longer have the hashes in its `meta.json`.
fn verify_files(ckpt: &Path, meta: &CheckpointMeta) -> Result<(), RlError> {
    for (name, want) in &meta.files {
        let path = ckpt.join(name);
        let bytes = fs::read(&path).map_err(|e| RlError::io(&path, e))?;
        if sha256_hex(&bytes) != *want {
            return Err(RlError::checkpoint(
                &path,
                format!(
                    "is damaged: its sha256 differs from the one in {META_FILE} (the file was \
                     cut short or edited after training wrote it)"
                ),
            ));
        }
    }
    Ok(())
}

/// Everything written into one checkpoint.
pub(crate) struct CheckpointData<'a> {
    pub meta: &'a CheckpointMeta,
    pub model: &'a ActorCritic,
    pub optim: &'a burn::optim::ModuleOptimizer,
    pub obs_norm: &'a ObsNormalizer,
    pub reward_scaler: &'a RewardScaler,
    pub config_toml: &'a str,
}

fn write_synced(path: &Path, bytes: &[u8]) -> Result<(), RlError> {
    use std::io::Write;
    let mut f = fs::File::create(path).map_err(|e| RlError::io(path, e))?;
    f.write_all(bytes)
        .and_then(|_| f.sync_all())
        .map_err(|e| RlError::io(path, e))
}

/// Replaces `path` atomically ([`crate::atomic_file`]).
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), RlError> {
    crate::atomic_file::write(path, bytes).map_err(|e| RlError::io(path, e))
}

fn sync_dir(dir: &Path) {
    // Best effort: makes the renames durable on Linux.
    if let Ok(d) = fs::File::open(dir) {
        let _ = d.sync_all();
    }
}

/// Writes a checkpoint named `name` under `run_dir/checkpoints/` and points `latest.txt` at it.
pub(crate) fn write_checkpoint(
    run_dir: &Path,
    name: &str,
    data: &CheckpointData<'_>,
) -> Result<PathBuf, RlError> {
    let root = run_dir.join(CHECKPOINTS_DIR);
    fs::create_dir_all(&root).map_err(|e| RlError::io(&root, e))?;
    let tmp = root.join(format!(".tmp-{name}"));
    if tmp.exists() {
        fs::remove_dir_all(&tmp).map_err(|e| RlError::io(&tmp, e))?;
    }
    fs::create_dir(&tmp).map_err(|e| RlError::io(&tmp, e))?;

    let model_path = tmp.join(MODEL_FILE);
    data.model
        .clone()
        .save_file(&model_path)
        .map_err(|e| RlError::checkpoint(&model_path, e))?;
    let optim_path = tmp.join(OPTIMIZER_FILE);
    data.optim
        .save(&optim_path)
        .map_err(|e| RlError::checkpoint(&optim_path, e))?;
    save_normalizers(
        &tmp.join(NORMALIZER_FILE),
        data.obs_norm,
        data.reward_scaler,
    )?;
    write_synced(&tmp.join(CONFIG_FILE), data.config_toml.as_bytes())?;
    let meta = CheckpointMeta {
        files: file_hashes(&tmp)?,
        ..data.meta.clone()
    };
    let meta =
        serde_json::to_string_pretty(&meta).map_err(|e| RlError::io(&tmp.join(META_FILE), e))?;
    write_synced(&tmp.join(META_FILE), meta.as_bytes())?;
    sync_dir(&tmp);

    let dest = root.join(name);
    if dest.exists() {
        // Only possible after a crash between the rename and latest.txt: not the latest.
        fs::remove_dir_all(&dest).map_err(|e| RlError::io(&dest, e))?;
    }
    fs::rename(&tmp, &dest).map_err(|e| RlError::io(&dest, e))?;
    sync_dir(&root);
    write_atomic(&root.join(LATEST_FILE), format!("{name}\n").as_bytes())?;
    sync_dir(&root);
    Ok(dest)
}

/// The checkpoint folder `dir` denotes: `dir` itself if it holds `meta.json`, else the one
/// `dir/checkpoints/latest.txt` names.
pub fn resolve(dir: &Path) -> Result<PathBuf, RlError> {
    if dir.join(META_FILE).is_file() {
        return Ok(dir.to_path_buf());
    }
    let latest = dir.join(CHECKPOINTS_DIR).join(LATEST_FILE);
    if !latest.is_file() {
        return Err(RlError::NotACheckpoint {
            path: dir.to_path_buf(),
            message: format!("no {META_FILE} and no {CHECKPOINTS_DIR}/{LATEST_FILE}"),
        });
    }
    let name = fs::read_to_string(&latest).map_err(|e| RlError::io(&latest, e))?;
    let ckpt = dir.join(CHECKPOINTS_DIR).join(name.trim());
    if !ckpt.join(META_FILE).is_file() {
        return Err(RlError::checkpoint(
            &latest,
            format!("names {}, which has no {META_FILE}", ckpt.display()),
        ));
    }
    Ok(ckpt)
}

pub fn read_meta(ckpt: &Path) -> Result<CheckpointMeta, RlError> {
    let path = ckpt.join(META_FILE);
    let text = fs::read_to_string(&path).map_err(|e| RlError::io(&path, e))?;
    let meta: CheckpointMeta =
        serde_json::from_str(&text).map_err(|e| RlError::checkpoint(&path, e))?;
    if meta.format != FORMAT {
        return Err(RlError::checkpoint(
            &path,
            format!("format {} is not the supported {FORMAT}", meta.format),
        ));
    }
    verify_files(ckpt, &meta)?;
    Ok(meta)
}

/// Collects `(path, shape)` of every float parameter, as burn names them in a record.
#[derive(Default)]
struct ParamShapes {
    path: Vec<String>,
    out: Vec<(String, Vec<usize>)>,
}

impl ModuleVisitor for ParamShapes {
    fn enter_module(&mut self, name: &str, _container_type: &str) {
        self.path.push(name.to_string());
    }
    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.pop();
    }
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.out
            .push((self.path.join("."), param.lazy_shape().to_vec()));
    }
}

/// `(name, shape)` of the parameters of `module`, sorted by name.
pub fn param_shapes<M: Module>(module: &M) -> Vec<(String, Vec<usize>)> {
    let mut v = ParamShapes::default();
    module.visit(&mut v);
    v.out.sort();
    v.out
}

/// `(name, shape)` of the tensors of a burnpack file, sorted by name (data is not read).
pub fn file_shapes(path: &Path) -> Result<Vec<(String, Vec<usize>)>, RlError> {
    let reader =
        burn_pack::Reader::from_file_exact(path).map_err(|e| RlError::checkpoint(path, e))?;
    let tensors = reader
        .into_tensors()
        .map_err(|e| RlError::checkpoint(path, e))?;
    let mut out: Vec<_> = tensors
        .into_iter()
        .map(|t| (t.name, t.shape.to_vec()))
        .collect();
    out.sort();
    Ok(out)
}

/// Loads `model.bpk` into a model built from the architecture in `meta.json`, after checking
/// that names and shapes agree (a clear one-line error otherwise).
pub fn load_model(
    ckpt: &Path,
    arch: &Architecture,
    device: &Device,
) -> Result<ActorCritic, RlError> {
    let path = ckpt.join(MODEL_FILE);
    let model = arch
        .policy
        .init(arch.observation, arch.action_size, 0, device)
        .map_err(|e| RlError::checkpoint(&ckpt.join(META_FILE), e))?;
    let want = param_shapes(&model);
    let have = file_shapes(&path)?;
    if want != have {
        let detail = want
            .iter()
            .find(|w| !have.contains(w))
            .map(|(n, s)| match have.iter().find(|(hn, _)| hn == n) {
                Some((_, hs)) => format!("{n} is {hs:?} in the file, {s:?} expected"),
                None => format!("{n} {s:?} is missing"),
            })
            .or_else(|| {
                have.iter()
                    .find(|h| !want.contains(h))
                    .map(|(n, s)| format!("unexpected tensor {n} {s:?}"))
            })
            .unwrap_or_default();
        return Err(RlError::checkpoint(
            &path,
            format!("weights do not match the architecture in {META_FILE}: {detail}"),
        ));
    }
    model
        .try_load_file(&path)
        .map_err(|e| RlError::checkpoint(&path, e))
}

fn f64_tensor(name: &str, v: &[f64]) -> burn_pack::Tensor {
    let (bytes, shape, dtype) = TensorData::new(v.to_vec(), [v.len()]).into_parts();
    burn_pack::Tensor::new(name.to_string(), dtype, shape, None, bytes)
}

fn save_normalizers(
    path: &Path,
    obs: &ObsNormalizer,
    reward: &RewardScaler,
) -> Result<(), RlError> {
    let tensors = vec![
        f64_tensor("obs.mean", &obs.stats.mean),
        f64_tensor("obs.var", &obs.stats.var),
        f64_tensor("reward.mean", &reward.stats.mean),
        f64_tensor("reward.var", &reward.stats.var),
    ];
    burn_pack::Writer::new(tensors)
        .with_scalar("obs.count", Scalar::from(obs.stats.count))
        .with_scalar("obs.enabled", Scalar::from(obs.enabled))
        .with_scalar("obs.offset", Scalar::from(obs.offset))
        .with_scalar("reward.count", Scalar::from(reward.stats.count))
        .with_scalar("reward.enabled", Scalar::from(reward.enabled))
        .write_to_file(path)
        .map_err(|e| RlError::checkpoint(path, e))
}

/// Reads `normalizer.bpk`.
pub fn load_normalizers(path: &Path) -> Result<(ObsNormalizer, RewardScaler), RlError> {
    let err = |m: String| RlError::checkpoint(path, m);
    let reader = burn_pack::Reader::from_file_exact(path).map_err(|e| err(e.to_string()))?;
    let scalars = reader.scalars().clone();
    let scalar = |k: &str| {
        scalars
            .get(k)
            .copied()
            .ok_or_else(|| err(format!("missing scalar {k}")))
    };
    let float = |k: &str| {
        scalar(k).and_then(|s| f64::try_from(s).map_err(|_| err(format!("{k} is not a number"))))
    };
    let flag = |k: &str| match scalar(k)? {
        Scalar::Bool(b) => Ok(b),
        _ => Err(err(format!("{k} is not a bool"))),
    };
    let (obs_count, obs_enabled, reward_count, reward_enabled) = (
        float("obs.count")?,
        flag("obs.enabled")?,
        float("reward.count")?,
        flag("reward.enabled")?,
    );
    let offset = usize::try_from(scalar("obs.offset")?)
        .map_err(|_| err("obs.offset is not an integer".into()))?;
    let mut vecs = std::collections::BTreeMap::new();
    for t in reader.into_tensors().map_err(|e| err(e.to_string()))? {
        if t.dtype != DType::F64 {
            return Err(err(format!("{} is {:?}, expected F64", t.name, t.dtype)));
        }
        let (name, dtype, shape, _, bytes) = t.into_parts().map_err(|e| err(e.to_string()))?;
        let data = TensorData::from_bytes(bytes, shape, dtype)
            .try_into_vec::<f64>()
            .map_err(|e| err(format!("{name}: {e:?}")))?;
        vecs.insert(name, data);
    }
    let mut take = |k: &str| {
        vecs.remove(k)
            .ok_or_else(|| err(format!("missing tensor {k}")))
    };
    let obs = RunningMeanStd {
        mean: take("obs.mean")?,
        var: take("obs.var")?,
        count: obs_count,
    };
    let reward = RunningMeanStd {
        mean: take("reward.mean")?,
        var: take("reward.var")?,
        count: reward_count,
    };
    if obs.mean.len() != obs.var.len() || reward.mean.len() != 1 || reward.var.len() != 1 {
        return Err(err("inconsistent statistic sizes".into()));
    }
    Ok((
        ObsNormalizer::from_stats(obs_enabled, offset, obs),
        RewardScaler {
            enabled: reward_enabled,
            stats: reward,
        },
    ))
}

/// A trained policy for inference: deterministic (mean) actions from raw observations.
pub struct LoadedPolicy {
    pub meta: CheckpointMeta,
    /// The resolved experiment config the policy was trained with.
    pub config_toml: String,
    pub(crate) policy: GaussianPolicy,
    pub(crate) obs_norm: ObsNormalizer,
    normalized: Vec<f32>,
    device: Device,
}

impl fmt::Debug for LoadedPolicy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LoadedPolicy")
            .field("meta", &self.meta)
            .finish_non_exhaustive()
    }
}

impl LoadedPolicy {
    pub(crate) fn new(
        meta: CheckpointMeta,
        config_toml: String,
        policy: GaussianPolicy,
        obs_norm: ObsNormalizer,
    ) -> Self {
        let normalized = vec![0.0; meta.architecture.observation.size()];
        Self {
            meta,
            config_toml,
            policy,
            obs_norm,
            normalized,
            device: backend::device(),
        }
    }

    pub fn observation_size(&self) -> usize {
        self.meta.architecture.observation.size()
    }

    pub fn action_size(&self) -> usize {
        self.meta.architecture.action_size
    }

    /// Writes the deterministic action (the mean; of a mixture, the most probable
    /// component's) for the raw observation `obs` into `action`. The observation is
    /// normalized with the saved statistics first. Panics if the lengths are wrong.
    pub fn act(&mut self, obs: &[f32], action: &mut [f32]) {
        assert_eq!(obs.len(), self.normalized.len(), "observation length");
        assert_eq!(action.len(), self.action_size(), "action length");
        let x = self.normalized_input(obs);
        let mean = self.policy.forward(x).into_data();
        action.copy_from_slice(mean.as_slice::<f32>().expect("f32 action"));
    }

    /// `obs` normalized with the saved statistics, as a batch of one.
    fn normalized_input(&mut self, obs: &[f32]) -> Tensor<2> {
        self.obs_norm.normalize(obs, &mut self.normalized);
        // burn takes ownership of the input buffer: one copy per call.
        Tensor::<2>::from_data(
            TensorData::new(self.normalized.clone(), [1, obs.len()]),
            &self.device,
        )
    }

    /// How many Gaussians the policy mixes (1 for a single Gaussian).
    pub fn components(&self) -> usize {
        self.meta.architecture.policy.mixture_components
    }

    /// Writes every component's mean (component-major, `components() * action_size()`) and
    /// log mixture weight (`components()`; 0 for a single Gaussian) for the raw observation
    /// `obs`, so a caller can choose the component itself (`mmrl eval --component`).
    ///
    /// [`LoadedPolicy::act`] plays the mean of the component of the largest weight.
    /// Panics if the lengths are wrong.
    pub fn act_components(&mut self, obs: &[f32], means: &mut [f32], log_weights: &mut [f32]) {
        assert_eq!(obs.len(), self.normalized.len(), "observation length");
        assert_eq!(
            means.len(),
            self.components() * self.action_size(),
            "means length"
        );
        assert_eq!(log_weights.len(), self.components(), "log weights length");
        let x = self.normalized_input(obs);
        let (m, lw) = self.policy.heads(x);
        means.copy_from_slice(m.into_data().as_slice::<f32>().expect("f32 means"));
        match lw {
            Some(lw) => {
                log_weights.copy_from_slice(lw.into_data().as_slice::<f32>().expect("f32 weights"))
            }
            None => log_weights.fill(0.0),
        }
    }
}

/// Loads the policy of a checkpoint folder, or of a run folder's latest checkpoint.
pub fn load_policy(dir: &Path) -> Result<LoadedPolicy, RlError> {
    let ckpt = resolve(dir)?;
    let meta = read_meta(&ckpt)?;
    let model = load_model(&ckpt, &meta.architecture, &backend::device())?;
    let (obs_norm, _) = load_normalizers(&ckpt.join(NORMALIZER_FILE))?;
    let spec = meta.architecture.observation;
    if obs_norm.offset + obs_norm.stats.mean.len() != spec.size() {
        return Err(RlError::checkpoint(
            &ckpt.join(NORMALIZER_FILE),
            "statistics do not match the observation size",
        ));
    }
    let cfg_path = ckpt.join(CONFIG_FILE);
    let config_toml = fs::read_to_string(&cfg_path).map_err(|e| RlError::io(&cfg_path, e))?;
    Ok(LoadedPolicy::new(meta, config_toml, model.policy, obs_norm))
}

/// One network layer of a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LayerInfo {
    /// e.g. `policy.trunk.layers.0`, `policy.log_std`.
    pub name: String,
    /// `(tensor, shape)`, e.g. `("weight", [17, 32])`.
    pub tensors: Vec<(String, Vec<usize>)>,
    pub params: usize,
}

/// Range of a statistic over the dimensions.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Range {
    pub min: f64,
    pub max: f64,
}

/// Observation normalizer summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NormalizerSummary {
    pub enabled: bool,
    pub count: f64,
    pub dims: usize,
    pub mean: Option<Range>,
    pub std: Option<Range>,
    pub reward_enabled: bool,
    pub reward_std: f64,
}

/// What [`inspect`] reports about a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InspectReport {
    pub checkpoint: PathBuf,
    pub experiment: String,
    pub task: String,
    pub crate_version: String,
    pub steps: u64,
    pub updates: u64,
    pub wall_time_s: f64,
    pub seed: u64,
    pub threads: usize,
    /// The motion data it was trained on: `motion.bvh_dir` of its config.toml, or the
    /// built-in synthetic database.
    pub database: String,
    pub last_metrics: Option<Metrics>,
    pub architecture: Architecture,
    pub layers: Vec<LayerInfo>,
    pub total_params: usize,
    pub normalizer: NormalizerSummary,
}

fn range(v: impl Iterator<Item = f64>) -> Option<Range> {
    v.fold(None, |acc: Option<Range>, x| match acc {
        None => Some(Range { min: x, max: x }),
        Some(r) => Some(Range {
            min: r.min.min(x),
            max: r.max.max(x),
        }),
    })
}

/// Describes a checkpoint (or a run's latest): progress, layers of `model.bpk` (names and
/// shapes read from the file, listed in network order), normalizer statistics. Fails if the weights do not match `meta.json`.
pub fn inspect(dir: &Path) -> Result<InspectReport, RlError> {
    let ckpt = resolve(dir)?;
    let meta = read_meta(&ckpt)?;
    // Checks the file's tensor names and shapes against the architecture (so they can be
    // listed in the network's own order), and that the weights load.
    let model = load_model(&ckpt, &meta.architecture, &backend::device())?;
    let mut in_order = ParamShapes::default();
    model.visit(&mut in_order);
    let mut layers: Vec<LayerInfo> = Vec::new();
    for (name, shape) in in_order.out {
        let (layer, tensor) = match name.rsplit_once('.') {
            Some((l, t @ ("weight" | "bias"))) => (l.to_string(), t.to_string()),
            _ => (name.clone(), String::new()),
        };
        let count: usize = shape.iter().product();
        match layers.last_mut() {
            Some(last) if last.name == layer => {
                last.tensors.push((tensor, shape));
                last.params += count;
            }
            _ => layers.push(LayerInfo {
                name: layer,
                tensors: vec![(tensor, shape)],
                params: count,
            }),
        }
    }
    let (obs, reward) = load_normalizers(&ckpt.join(NORMALIZER_FILE))?;
    let normalizer = NormalizerSummary {
        enabled: obs.enabled,
        count: obs.stats.count,
        dims: obs.stats.mean.len(),
        mean: range(obs.stats.mean.iter().copied()),
        std: range(obs.stats.var.iter().map(|v| v.sqrt())),
        reward_enabled: reward.enabled,
        reward_std: reward.stats.var[0].sqrt(),
    };
    let database = trained_on(&ckpt);
    Ok(InspectReport {
        checkpoint: ckpt,
        experiment: meta.experiment,
        task: meta.task,
        crate_version: meta.crate_version,
        steps: meta.steps,
        updates: meta.updates,
        wall_time_s: meta.wall_time_s,
        seed: meta.seed,
        threads: meta.threads,
        database,
        last_metrics: meta.last_metrics,
        architecture: meta.architecture,
        total_params: layers.iter().map(|l| l.params).sum(),
        layers,
        normalizer,
    })
}

/// The motion data a checkpoint's config names (`motion.bvh_dir`), read from its config.toml.
fn trained_on(ckpt: &Path) -> String {
    let config = fs::read_to_string(ckpt.join(CONFIG_FILE)).unwrap_or_default();
    let table: toml::Table = config.parse().unwrap_or_default();
    match table
        .get("motion")
        .and_then(|m| m.get("bvh_dir"))
        .and_then(|d| d.as_str())
    {
        Some(dir) => format!("BVH files in {dir}"),
        None => "the built-in synthetic database".into(),
    }
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |v| format!("{v:.digits$}"))
}

impl fmt::Display for InspectReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "checkpoint  {}", self.checkpoint.display())?;
        writeln!(
            f,
            "experiment  {} (task {}, mmrl {})",
            self.experiment, self.task, self.crate_version
        )?;
        writeln!(
            f,
            "trained     {} steps, {} updates, {:.1} s; seed {}, {} threads, on {}",
            self.steps, self.updates, self.wall_time_s, self.seed, self.threads, self.database
        )?;
        if let Some(m) = &self.last_metrics {
            writeln!(
                f,
                "last update return {}  success {}  collision {}  ep len {}  entropy {:.3}  kl {:.4}  expl var {}",
                opt(m.mean_return, 3),
                opt(m.success_rate, 3),
                opt(m.collision_rate, 3),
                opt(m.mean_episode_length, 1),
                m.entropy,
                m.approx_kl,
                opt(m.explained_variance, 3)
            )?;
        }
        let a = &self.architecture;
        writeln!(
            f,
            "network     obs {} (state {}, grid {:?}{}), action {}{}, hidden {:?} {:?}",
            a.observation.size(),
            a.observation.state,
            a.observation.grid,
            match a.observation.critic {
                0 => String::new(),
                n => format!(", {n} for the critic only"),
            },
            a.action_size,
            match a.policy.mixture_components {
                1 => String::new(),
                k => format!(" (a mixture of {k} Gaussians)"),
            },
            a.policy.hidden_sizes,
            a.policy.activation
        )?;
        for l in &self.layers {
            let shapes: Vec<String> = l
                .tensors
                .iter()
                .map(|(t, s)| {
                    if t.is_empty() {
                        format!("{s:?}")
                    } else {
                        format!("{t} {s:?}")
                    }
                })
                .collect();
            writeln!(f, "  {:<28} {:>8}  {}", l.name, l.params, shapes.join(", "))?;
        }
        writeln!(f, "  {:<28} {:>8}", "total", self.total_params)?;
        let n = &self.normalizer;
        let r = |r: &Option<Range>| {
            r.as_ref()
                .map_or("-".into(), |r| format!("[{:.3}, {:.3}]", r.min, r.max))
        };
        writeln!(
            f,
            "normalizer  obs {} over {} dims, count {:.0}, mean {}, std {}; reward scaling {} (return std {:.3})",
            if n.enabled { "on" } else { "off" },
            n.dims,
            n.count,
            r(&n.mean),
            r(&n.std),
            if n.reward_enabled { "on" } else { "off" },
            n.reward_std
        )
    }
}
