//! `mmrl export`: a checkpoint as a bundle an engine loads (see `mmrl::export::bundle`).

use crate::cli::commands::{load_database, needs_motion_task, task_env};
use crate::cli::{CliError, CliResult};
use mmrl::config::Experiment;
use mmrl::export::bundle::{
    observation_parts, ActionLayout, Manifest, ObservationLayout, ACTION_MEANING, CONFIG_FILE,
    FORMAT, GOLDEN_FILE, MANIFEST_FILE, POLICY_FILE, VERSION,
};
use mmrl::export::golden::{write_golden, GoldenPairs};
use mmrl::export::motion_file::{write_database, MOTION_FILE};
use mmrl::policy::digest::sha256_hex;
use mmrl::rl::checkpoint::LoadedPolicy;
use mmrl::rl::env::Env;
use mmrl::tasks::baseline::episode_seed;
use mmrl::tasks::task_env::TaskEnv;
use std::collections::BTreeMap;
use std::path::Path;

/// Two mixture weights closer than this make a near-tie: another runtime's rounding may
/// choose the other component.
pub const NEAR_TIE: f32 = 1e-3;

pub fn export(checkpoint: &Path, out: &Path, golden: usize, seed: u64) -> CliResult {
    let mut policy = mmrl::rl::load_policy(checkpoint)?;
    let origin = format!("{} (its config.toml)", checkpoint.display());
    let exp = Experiment::from_toml_str(&policy.config_toml, &origin, &[])?;
    needs_motion_task(&exp)?;
    check_destination(out)?;
    let (db, search) = load_database(&exp)?;
    let mut env = task_env(&exp, &db, &search, None);
    let net = policy.to_net();
    let spec = env.observation_spec();
    let policy_size = spec.size() - spec.critic;
    if net.observation_size() != policy_size {
        return Err(CliError::input(format!(
            "{}: the policy reads {} numbers but its task gives {policy_size}",
            checkpoint.display(),
            net.observation_size()
        )));
    }
    let pairs = golden_pairs(&mut env, &mut policy, policy_size, golden, seed);
    let observation = ObservationLayout {
        size: policy_size,
        parts: observation_parts(&exp.task, &spec),
    };
    let described: usize = observation.parts.iter().map(|p| p.len).sum();
    if described != policy_size {
        return Err(CliError::runtime(format!(
            "the manifest would describe {described} of the observation's {policy_size} numbers: \
             this task's layout is not known to the exporter"
        )));
    }
    let task = policy.meta.task.clone();
    let layout = serde_json::to_string(&observation).expect("JSON");
    let onnx = net.to_onnx(&[
        ("mmrl_version", env!("CARGO_PKG_VERSION")),
        ("task", &task),
        ("observation", &layout),
        ("action", ACTION_MEANING),
    ]);
    let mut files: BTreeMap<&str, Vec<u8>> = BTreeMap::new();
    files.insert(POLICY_FILE, onnx);
    files.insert(MOTION_FILE, write_database(&db).map_err(CliError::runtime)?);
    files.insert(CONFIG_FILE, policy.config_toml.clone().into_bytes());
    files.insert(
        GOLDEN_FILE,
        write_golden(&pairs).map_err(CliError::runtime)?,
    );
    let g = env.goal_env();
    let manifest = Manifest {
        format: FORMAT.into(),
        version: VERSION,
        mmrl_version: env!("CARGO_PKG_VERSION").into(),
        experiment: policy.meta.experiment.clone(),
        task,
        units: "m".into(),
        up_axis: "+Y".into(),
        handedness: "right".into(),
        forward_axis: "+Z".into(),
        quaternion_order: "x, y, z, w".into(),
        fps: db.fps,
        frames_per_step: g.matcher.step_frames,
        control_step_s: g.step_seconds(),
        observation,
        action: ActionLayout {
            size: net.action_size(),
            meaning: ACTION_MEANING.into(),
        },
        policy: net.layout(),
        golden_pairs: pairs.len(),
        golden_near_ties: pairs.near_tie.iter().filter(|&&t| t).count(),
        files: files
            .iter()
            .map(|(name, bytes)| (name.to_string(), sha256_hex(bytes)))
            .collect(),
    };
    let text = serde_json::to_string_pretty(&manifest).expect("JSON") + "\n";
    files.insert(MANIFEST_FILE, text.into_bytes());
    write_bundle(out, &files)?;
    eprintln!(
        "wrote {} ({} task, {} golden pairs, {} near-ties):",
        out.display(),
        manifest.task,
        manifest.golden_pairs,
        manifest.golden_near_ties
    );
    for (name, bytes) in &files {
        eprintln!("  {name:<20} {:>8} kB", bytes.len().div_ceil(1024));
    }
    Ok(())
}

/// `out` must be new, or a bundle (which is replaced): nothing else is overwritten.
fn check_destination(out: &Path) -> CliResult {
    if out.exists() && !out.is_dir() {
        return Err(CliError::input(format!(
            "--out {}: exists and is not a folder",
            out.display()
        )));
    }
    let empty = std::fs::read_dir(out).map_or(true, |mut e| e.next().is_none());
    if !empty && !out.join(MANIFEST_FILE).is_file() {
        return Err(CliError::input(format!(
            "--out {}: a folder that is not a bundle (no {MANIFEST_FILE}): choose a new one",
            out.display()
        )));
    }
    Ok(())
}

/// Writes the files into a fresh folder beside `out`, then puts it in `out`'s place.
fn write_bundle(out: &Path, files: &BTreeMap<&str, Vec<u8>>) -> CliResult {
    let io = |path: &Path, e: std::io::Error| CliError::runtime(format!("{}: {e}", path.display()));
    let name = out
        .file_name()
        .map_or("bundle".into(), |n| n.to_string_lossy().into_owned());
    let tmp = out.with_file_name(format!(".{name}.partial"));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| io(&tmp, e))?;
    }
    std::fs::create_dir_all(&tmp).map_err(|e| io(&tmp, e))?;
    for (file, bytes) in files {
        let path = tmp.join(file);
        std::fs::write(&path, bytes).map_err(|e| io(&path, e))?;
    }
    if out.exists() {
        std::fs::remove_dir_all(out).map_err(|e| io(out, e))?;
    }
    std::fs::rename(&tmp, out).map_err(|e| io(out, e))
}

/// `count` observations from episodes of seed `seed` (every fifth step) and the actions
/// `mmrl eval` plays for them.
fn golden_pairs(
    env: &mut TaskEnv,
    policy: &mut LoadedPolicy,
    policy_size: usize,
    count: usize,
    seed: u64,
) -> GoldenPairs {
    let mut pairs = GoldenPairs::new(policy_size, policy.action_size());
    let mut obs = vec![0f32; env.observation_spec().size()];
    let mut action = vec![0f32; policy.action_size()];
    let mut means = vec![0f32; policy.components() * policy.action_size()];
    let mut log_weights = vec![0f32; policy.components()];
    let mut episode = 0;
    while pairs.len() < count {
        env.reset(episode_seed(seed, episode), &mut obs);
        episode += 1;
        for step in 0.. {
            policy.act(&obs, &mut action);
            if step % 5 == 0 && pairs.len() < count {
                policy.act_components(&obs, &mut means, &mut log_weights);
                pairs.push(&obs[..policy_size], &action, near_tie(&log_weights));
            }
            if env.step(&action, &mut obs).episode.is_some() {
                break;
            }
        }
    }
    pairs
}

/// Whether the two largest mixture weights are within [`NEAR_TIE`] of each other.
fn near_tie(log_weights: &[f32]) -> bool {
    let mut w: Vec<f32> = log_weights.iter().map(|l| l.exp()).collect();
    w.sort_by(|a, b| b.total_cmp(a));
    w.len() > 1 && w[0] - w[1] < NEAR_TIE
}
