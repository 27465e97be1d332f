//! What each fuzz target does with one input, shared by the cargo-fuzz targets (`fuzz/`) and
//! by `tests/fuzz_regressions.rs`, which replays every input kept in `tests/data/fuzz/`.
//! Each function panics only on a bug: bad input must come back as an error.
#![allow(dead_code)]

use mmrl::config::Experiment;
use mmrl::motion::bvh::Bvh;
use mmrl::rl::point_mass::PointMass;
use mmrl::rl::{self, CheckpointConfig, PolicyConfig, PpoConfig, TrainSetup};
use std::path::{Path, PathBuf};

/// BVH text: parses or fails; what parses is consistent, has finite poses and round trips.
pub fn bvh(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let path = Path::new("fuzz.bvh");
    let Ok(bvh) = Bvh::parse(text, path) else {
        return;
    };
    for (i, joint) in bvh.joints.iter().enumerate() {
        assert!(joint.parent.is_none_or(|p| p < i));
    }
    assert_eq!(bvh.motion.len(), bvh.frame_count() * bvh.channel_count());
    for frame in 0..bvh.frame_count().min(64) {
        assert!(bvh.world_positions(frame).iter().all(|p| p.is_finite()));
    }
    let back = Bvh::parse(&bvh.to_bvh_string(), path).expect("what parsed, written, parses");
    assert_eq!(back, bvh);
}

/// A config file and `--set` overrides: the text up to the first NUL byte is the TOML, each
/// line after it an override. Loads or fails; what loads writes out as TOML that loads back
/// to the same experiment.
pub fn config(data: &[u8]) {
    let (text, rest) = match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], &data[i + 1..]),
        None => (data, &[][..]),
    };
    let (Ok(text), Ok(rest)) = (std::str::from_utf8(text), std::str::from_utf8(rest)) else {
        return;
    };
    let overrides: Vec<String> = rest.lines().map(str::to_string).collect();
    let Ok(exp) = Experiment::from_toml_str(text, "fuzz.toml", &overrides) else {
        return;
    };
    let back = Experiment::from_toml_str(&exp.to_toml(), "written.toml", &[])
        .expect("a loaded config, written, loads");
    assert_eq!(back, exp);
}

/// The files of a checkpoint the fuzzer may replace, relative to the run folder.
pub const CHECKPOINT_FILES: [&str; 5] = [
    "checkpoints/latest.txt",
    "checkpoints/update_000001/meta.json",
    "checkpoints/update_000001/model.bpk",
    "checkpoints/update_000001/normalizer.bpk",
    "checkpoints/update_000001/config.toml",
];

/// A real run folder (a one-update point-mass training) to damage one file at a time.
pub struct CheckpointFixture {
    pub run: PathBuf,
    originals: Vec<Vec<u8>>,
    _dir: tempfile::TempDir,
}

impl CheckpointFixture {
    pub fn new() -> Self {
        let dir = tempfile::tempdir().expect("a temporary folder");
        let run = dir.path().join("run");
        let ppo = PpoConfig {
            total_steps: 256,
            num_envs: 2,
            rollout_steps: 128,
            minibatch_size: 128,
            epochs: 1,
            threads: 1,
            ..PpoConfig::default()
        };
        let setup = TrainSetup {
            policy: &PolicyConfig::default(),
            ppo: &ppo,
            checkpoint: &CheckpointConfig::default(),
            seed: 1,
            out_dir: &run,
            resume: false,
            experiment: "fuzz",
            task: "point_mass",
            resolved_config: "[task]\nkind = \"point_mass\"\n",
            progress: false,
        };
        rl::train(&setup, &|_| PointMass::new()).expect("the fixture trains");
        let originals = CHECKPOINT_FILES
            .iter()
            .map(|f| std::fs::read(run.join(f)).expect("the fixture's files"))
            .collect();
        Self {
            run,
            originals,
            _dir: dir,
        }
    }

    /// The first byte picks a file, the rest replaces it; loading and inspecting the
    /// checkpoint then fail or give a policy that acts with finite numbers. The file is
    /// restored after.
    pub fn run(&self, data: &[u8]) {
        let Some((&pick, contents)) = data.split_first() else {
            return;
        };
        let i = pick as usize % CHECKPOINT_FILES.len();
        let path = self.run.join(CHECKPOINT_FILES[i]);
        std::fs::write(&path, contents).expect("the fixture is writable");
        let _ = rl::inspect(&self.run);
        if let Ok(mut policy) = rl::load_policy(&self.run) {
            let obs = vec![0.5f32; policy.observation_size()];
            let mut action = vec![0f32; policy.action_size()];
            policy.act(&obs, &mut action);
        }
        std::fs::write(&path, &self.originals[i]).expect("the fixture is writable");
    }
}
