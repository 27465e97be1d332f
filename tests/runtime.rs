//! The runtime that plays an exported bundle (`mmrl export`, `mmrl::runtime`): it walks the
//! root path `mmrl play` walks, and plays the obstacle task as `mmrl eval` does.

mod common;

use common::mmrl;
use glam::{Vec2, Vec3};
use mmrl::export::bundle::Bundle;
use mmrl::motion::block_search::BlockSearch;
use mmrl::rl::env::Env;
use mmrl::runtime::Character;
use mmrl::tasks::baseline::episode_seed;
use mmrl::tasks::task_env::TaskEnv;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

/// The shipped policies exported once for the whole file.
fn bundle(name: &str) -> PathBuf {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    let dir = DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        for name in ["goal", "obstacles"] {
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

/// Where `mmrl play` / `mmrl eval` start episode `i` of `seed`: the database frame, root,
/// heading, and the task's goal and boxes.
fn episode_start(bundle: &Path, seed: u64, i: usize) -> (usize, Vec3, f32, Vec3, TaskEnv) {
    let b = Bundle::load(bundle).unwrap();
    let db = Arc::new(b.database);
    let search = Arc::new(BlockSearch::new(&db));
    let mut env = TaskEnv::new(db, search, &b.experiment.motion, &b.experiment.task);
    let mut obs = vec![0f32; env.observation_spec().size()];
    env.reset(episode_seed(seed, i), &mut obs);
    let m = &env.goal_env().matcher;
    let facing = m.root_rotation * Vec3::Z;
    let start = (
        m.frame,
        m.root_position,
        facing.x.atan2(facing.z),
        env.goal_env().goal,
    );
    (start.0, start.1, start.2, start.3, env)
}

#[test]
fn the_runtime_walks_the_root_path_mmrl_play_walks() {
    let goals = [
        Vec2::new(3.0, 4.0),
        Vec2::new(-5.0, 2.0),
        Vec2::new(6.0, -6.0),
        Vec2::new(0.0, 0.0),
    ];
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("play.json");
    let listed: Vec<String> = goals.iter().map(|g| format!("{},{}", g.x, g.y)).collect();
    let checkpoint = format!("{}/checkpoints/pretrained/goal", env!("CARGO_MANIFEST_DIR"));
    let (code, _, err) = mmrl(&[
        "play",
        "--checkpoint",
        &checkpoint,
        "--goals",
        &listed.join(";"),
        "--seconds",
        "30",
        "--seed",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let rec: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let played: Vec<Vec3> = rec["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            let p = &f["root_position"];
            Vec3::new(
                p[0].as_f64().unwrap() as f32,
                0.0,
                p[2].as_f64().unwrap() as f32,
            )
        })
        .collect();
    assert_eq!(played.len(), 900);

    let bundle = bundle("goal");
    let (frame, root, heading, _, _) = episode_start(&bundle, 3, 0);
    let mut character = Character::load(&bundle).unwrap();
    character
        .reset(root.x, root.z, heading, Some(frame))
        .unwrap();
    let mut next = goals.iter();
    let g = next.next().unwrap();
    character.set_goal(g.x, g.y).unwrap();
    let mut worst = 0f32;
    for (i, want) in played.iter().enumerate() {
        character.step(1.0 / 30.0).unwrap();
        let got = character.pose().root_position;
        worst = worst.max((got - *want).length());
        assert!(
            worst < 1e-3,
            "frame {i}: the runtime is at {got}, play at {want}"
        );
        if character.state().goal.is_none() {
            if let Some(g) = next.next() {
                character.set_goal(g.x, g.y).unwrap();
            }
        }
    }
    assert_eq!(character.state().goals_reached, 4, "every goal reached");
    println!("30 s, 4 goals: largest distance from play's root {worst:e} m");
}

#[test]
fn the_runtime_plays_the_obstacle_task_as_mmrl_eval_does() {
    let bundle = bundle("obstacles");
    let checkpoint = format!(
        "{}/checkpoints/pretrained/obstacles",
        env!("CARGO_MANIFEST_DIR")
    );
    let json = |args: &[&str]| -> serde_json::Value {
        let (code, out, err) = mmrl(args);
        assert_eq!(code, 0, "{err}");
        serde_json::from_str(&out).unwrap()
    };
    let common = ["--episodes", "30", "--seed", "7", "--json"];
    let runtime = json(
        &[
            &["bench", "runtime", "--bundle", bundle.to_str().unwrap()][..],
            &common,
        ]
        .concat(),
    );
    let eval = json(&[&["eval", "--checkpoint", &checkpoint][..], &common].concat());
    for key in ["success_rate", "collision_rate", "timeout_rate"] {
        let (a, b) = (runtime[key].as_f64().unwrap(), eval[key].as_f64().unwrap());
        println!("{key}: runtime {a:.3}, eval {b:.3}");
        assert!((a - b).abs() <= 0.02, "{key}: runtime {a}, eval {b}");
    }
    assert!(runtime["step_us_mean"].as_f64().unwrap() > 0.0);
}
