//! Helpers shared by the integration tests.
#![allow(dead_code)]

pub mod page;

use glam::Vec3;
use mmrl::motion::bvh::{Bvh, BvhJoint, Channel};
use std::path::PathBuf;
use std::process::Command;

/// Runs the `mmrl` binary: exit code, stdout, stderr.
pub fn mmrl(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_mmrl"))
        .args(args)
        .output()
        .expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The Bandai Namco dataset beside the repository, or `None` (with the reason printed) when a
/// clone elsewhere does not have it.
pub fn bandai_dir() -> Option<PathBuf> {
    shared_mocap("bandai-namco-2")
}

/// The three CMU clips (subject 131, 120 fps, CMU's own length unit) beside the repository,
/// or `None` with the reason printed.
pub fn cmu_dir() -> Option<PathBuf> {
    shared_mocap("cmu-131")
}

fn shared_mocap(name: &str) -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/mocap")
        .join(name);
    if dir.is_dir() {
        Some(dir)
    } else {
        println!("skipping: {} not found", dir.display());
        None
    }
}

fn joint(
    name: &str,
    parent: Option<usize>,
    offset: Vec3,
    channels: Vec<Channel>,
    end_site: Option<Vec3>,
) -> BvhJoint {
    BvhJoint {
        name: name.into(),
        parent,
        offset,
        channels,
        end_site,
    }
}

/// A minimal legged skeleton (metres x `scale`) that glides: hips at height 1, moving forward
/// at `speed` m/s along its facing while turning at `yaw_rate_deg` degrees/s, for `frames`
/// frames at 30 fps. Starts at the origin facing +Z.
pub fn glider(speed: f32, yaw_rate_deg: f32, frames: usize, scale: f32) -> Bvh {
    use Channel::*;
    let rot = || vec![Zrotation, Xrotation, Yrotation];
    let s = scale;
    let joints = vec![
        joint(
            "Hips",
            None,
            Vec3::ZERO,
            vec![
                Xposition, Yposition, Zposition, Yrotation, Xrotation, Zrotation,
            ],
            None,
        ),
        joint(
            "Spine",
            Some(0),
            Vec3::new(0.0, 0.2, 0.0) * s,
            rot(),
            Some(Vec3::new(0.0, 0.3, 0.0) * s),
        ),
        joint(
            "LeftUpLeg",
            Some(0),
            Vec3::new(0.1, -0.05, 0.0) * s,
            rot(),
            None,
        ),
        joint(
            "LeftLeg",
            Some(2),
            Vec3::new(0.0, -0.45, 0.0) * s,
            rot(),
            None,
        ),
        joint(
            "LeftFoot",
            Some(3),
            Vec3::new(0.0, -0.45, 0.0) * s,
            rot(),
            None,
        ),
        joint(
            "LeftToe",
            Some(4),
            Vec3::new(0.0, -0.05, 0.12) * s,
            rot(),
            Some(Vec3::new(0.0, 0.0, 0.05) * s),
        ),
        joint(
            "RightUpLeg",
            Some(0),
            Vec3::new(-0.1, -0.05, 0.0) * s,
            rot(),
            None,
        ),
        joint(
            "RightLeg",
            Some(6),
            Vec3::new(0.0, -0.45, 0.0) * s,
            rot(),
            None,
        ),
        joint(
            "RightFoot",
            Some(7),
            Vec3::new(0.0, -0.45, 0.0) * s,
            rot(),
            None,
        ),
        joint(
            "RightToe",
            Some(8),
            Vec3::new(0.0, -0.05, 0.12) * s,
            rot(),
            Some(Vec3::new(0.0, 0.0, 0.05) * s),
        ),
    ];
    let channels: usize = joints.iter().map(|j| j.channels.len()).sum();
    let dt = 1.0 / 30.0;
    let mut motion = Vec::with_capacity(frames * channels);
    let (mut x, mut z, mut yaw) = (0f32, 0f32, 0f32);
    for _ in 0..frames {
        motion.extend_from_slice(&[x * s, 1.0 * s, z * s, yaw, 0.0, 0.0]);
        motion.extend(std::iter::repeat_n(0.0, channels - 6));
        x += speed * dt * yaw.to_radians().sin();
        z += speed * dt * yaw.to_radians().cos();
        yaw += yaw_rate_deg * dt;
    }
    Bvh {
        joints,
        frame_time: dt,
        motion,
    }
}

/// World positions of every joint at the first, middle and last frame, keyed by frame, as
/// `scripts/check_bvh.py` expects them.
pub fn positions_for_check(bvh: &Bvh) -> serde_json::Map<String, serde_json::Value> {
    let n = bvh.frame_count();
    let mut positions = serde_json::Map::new();
    for f in [0, n / 2, n - 1] {
        let p: Vec<[f32; 3]> = bvh
            .world_positions(f)
            .iter()
            .map(|v| v.to_array())
            .collect();
        positions.insert(f.to_string(), serde_json::to_value(p).unwrap());
    }
    positions
}

/// Whether python3 with the `bvh` package (the independent reader) is installed.
pub fn have_python_bvh() -> bool {
    Command::new("python3")
        .args(["-c", "import bvh"])
        .status()
        .is_ok_and(|s| s.success())
}

/// Runs `scripts/check_bvh.py` on the `expected` JSON, asserts it agrees, and returns its
/// report (one `...: ok` line per file).
pub fn check_with_independent_reader(expected: &std::path::Path) -> String {
    let check = Command::new("python3")
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/check_bvh.py"))
        .arg(expected)
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&check.stdout).into_owned();
    println!("{report}{}", String::from_utf8_lossy(&check.stderr));
    assert!(
        check.status.success(),
        "independent reader disagrees:\n{report}"
    );
    report
}

/// Where `mmrl play --seed SEED` starts the character: its database frame, root and heading.
pub fn episode_start(bundle: &std::path::Path, seed: u64) -> (usize, Vec3, f32) {
    path_episode_start(bundle, seed, Vec::new())
}

/// As [`episode_start`], for the path task given `paths` to play in turn.
pub fn path_episode_start(
    bundle: &std::path::Path,
    seed: u64,
    paths: Vec<mmrl::tasks::path::shapes::GivenPath>,
) -> (usize, Vec3, f32) {
    use mmrl::rl::env::Env;
    let b = mmrl::export::bundle::Bundle::load(bundle).unwrap();
    let db = std::sync::Arc::new(b.database);
    let search = std::sync::Arc::new(mmrl::motion::block_search::BlockSearch::new(&db));
    let (motion, task) = (&b.experiment.motion, &b.experiment.task);
    let mut env = mmrl::tasks::task_env::TaskEnv::new(db, search, motion, task);
    if let Some(p) = env.path_task_mut() {
        p.play_given(paths);
    }
    let mut obs = vec![0f32; env.observation_spec().size()];
    env.reset(mmrl::tasks::baseline::episode_seed(seed, 0), &mut obs);
    let m = &env.goal_env().matcher;
    let facing = m.root_rotation * Vec3::Z;
    (m.frame, m.root_position, facing.x.atan2(facing.z))
}

/// The root on the ground at every frame of 30 s of `mmrl play --seed SEED` of the shipped
/// goal policy walking to `goals` in turn.
pub fn played_roots(goals: &[glam::Vec2], seed: u64) -> Vec<Vec3> {
    let listed: Vec<String> = goals.iter().map(|g| format!("{},{}", g.x, g.y)).collect();
    play_roots(
        "goal",
        &["--goals", &listed.join(";"), "--seconds", "30"],
        seed,
    )
}

/// The root on the ground at every frame of `mmrl play --seed SEED ARGS` of the shipped
/// policy `name`.
pub fn play_roots(name: &str, args: &[&str], seed: u64) -> Vec<Vec3> {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("play.json");
    let checkpoint = format!(
        "{}/checkpoints/pretrained/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    let seed = seed.to_string();
    let play = [
        "play",
        "--checkpoint",
        &checkpoint,
        "--seed",
        &seed,
        "--out",
    ];
    let (code, _, err) = mmrl(&[&play[..], &[out.to_str().unwrap()], args].concat());
    assert_eq!(code, 0, "{err}");
    let rec: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    rec["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            let p = &f["root_position"];
            let coordinate = |i: usize| p[i].as_f64().unwrap() as f32;
            Vec3::new(coordinate(0), 0.0, coordinate(2))
        })
        .collect()
}

/// The shipped policies exported (`mmrl export`) once per test binary:
/// the bundle folder of `name`.
pub fn exported(name: &str) -> PathBuf {
    static DIR: std::sync::OnceLock<tempfile::TempDir> = std::sync::OnceLock::new();
    let dir = DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        for name in ["goal", "obstacles", "navigate", "level", "path"] {
            let checkpoint = format!(
                "{}/checkpoints/pretrained/{name}",
                env!("CARGO_MANIFEST_DIR")
            );
            let out = dir.path().join(name);
            let (code, _, err) = mmrl(&[
                "export",
                "--checkpoint",
                &checkpoint,
                "--out",
                out.to_str().unwrap(),
            ]);
            assert_eq!(code, 0, "{err}");
        }
        dir
    });
    dir.path().join(name)
}
