//! The path task: what the policy sees of its path, how progress is measured along it (forward
//! only), how episodes end, the hand-made controllers on the shipped shapes, and the
//! command-line errors of `--paths`.

mod common;

use common::mmrl;
use glam::{Vec2, Vec3};
use mmrl::motion::block_search::BlockSearch;
use mmrl::motion::database::Database;
use mmrl::motion::features::POSE_DIM;
use mmrl::motion::settings::MotionConfig;
use mmrl::rl::env::{Done, Env};
use mmrl::tasks::path::controllers::path_query;
use mmrl::tasks::path::shapes::{given_path, parse_paths};
use mmrl::tasks::path::PathEnv;
use mmrl::tasks::scripted::{PathQuery, ScriptedConfig};
use mmrl::tasks::{TaskConfig, TaskKind};
use std::sync::Arc;

fn path_task() -> TaskConfig {
    TaskConfig {
        kind: TaskKind::Path,
        ..TaskConfig::default()
    }
}

fn path_env(task: &TaskConfig) -> PathEnv {
    let motion = MotionConfig::default();
    let db = Arc::new(Database::load(&motion).expect("the synthetic database builds"));
    let search = Arc::new(BlockSearch::new(&db));
    PathEnv::new(db, search, &motion, task)
}

fn root(env: &PathEnv) -> Vec2 {
    let p = env.inner.matcher.root_position;
    Vec2::new(p.x, p.z)
}

#[test]
fn the_policy_sees_the_path_ahead_of_its_projection_spaced_by_the_speed() {
    let task = path_task();
    let mut env = path_env(&task);
    let straight = given_path(&[[0.0, 0.0], [0.0, 20.0]], 1.5, 20.0).unwrap();
    env.play_given(vec![straight]);
    let mut obs = vec![0.0; env.observation_spec().size()];
    assert_eq!(obs.len(), POSE_DIM + 2 * task.path.points + 3);
    env.reset(3, &mut obs);
    // Started at the path's first point, facing along it: the path runs straight ahead.
    let spacing = 1.5 * task.path.point_spacing_s;
    for k in 0..task.path.points {
        let (x, z) = (obs[POSE_DIM + 2 * k], obs[POSE_DIM + 2 * k + 1]);
        assert!(x.abs() < 1e-3, "point {k}: x {x}");
        assert!((z - k as f32 * spacing).abs() < 1e-3, "point {k}: z {z}");
    }
    let n = POSE_DIM + 2 * task.path.points;
    assert_eq!(obs[n], 1.5, "the target speed");
    assert_eq!(obs[n + 1], 10.0, "what is left, at most 10 m");
    assert_eq!(obs[n + 2], 0.0, "no lag at the start");
    // Mirrored: the points' x change sign, the rest stays.
    let mut mirrored = obs.clone();
    let mut action = [0.0; 12];
    assert!(env.mirror(&mut mirrored, &mut action));
    assert_eq!(mirrored[n..], obs[n..]);
}

#[test]
fn a_hand_query_follows_a_square_and_progress_never_runs_back() {
    let task = path_task();
    let mut env = path_env(&task);
    let square = given_path(
        &[[0.0, 0.0], [0.0, 5.0], [5.0, 5.0], [5.0, 0.0], [0.0, 0.0]],
        1.3,
        20.0,
    )
    .unwrap();
    env.play_given(vec![square]);
    env.record_stats();
    let mut obs = vec![0.0; env.observation_spec().size()];
    env.reset(1, &mut obs);
    let scripted = ScriptedConfig::default();
    let mut action = [0.0; 12];
    let mut last_along = 0.0;
    let info = loop {
        path_query(&env, PathQuery::Corner, &scripted, &mut action);
        let step = env.step(&action, &mut obs);
        assert!(env.along >= last_along, "{} after {last_along}", env.along);
        last_along = env.along;
        if step.done != Done::No {
            break step.episode.unwrap();
        }
    };
    assert!(info.success, "{info:?}");
    // At the end the character is back at the start, which the projection, searched forward
    // only, did not take for the start of the path.
    assert!(root(&env).length() < 1.0, "{:?}", root(&env));
    let summary = env.stats.as_ref().unwrap().summary();
    let corners = summary.corners.expect("a square has corners");
    assert_eq!(corners.corners, 3);
    assert!(corners.mean_deviation_m < 0.3, "{corners:?}");
    assert!(corners.time_ratio < 1.3, "{corners:?}");
}

#[test]
fn straying_past_the_limit_fails_and_standing_times_out() {
    let mut task = path_task();
    task.path.max_deviation_m = 1.0;
    let mut env = path_env(&task);
    // A path that turns back at once: walking straight on leaves it.
    let hairpin = given_path(&[[0.0, 0.0], [0.0, 1.0], [0.3, -10.0]], 1.3, 20.0).unwrap();
    env.play_given(vec![hairpin]);
    let mut obs = vec![0.0; env.observation_spec().size()];
    env.reset(1, &mut obs);
    let m = &env.inner.matcher;
    let mut ahead = [0.0; 12];
    mmrl::tasks::scripted::trajectory_towards(
        m,
        m.root_rotation * Vec3::Z * 1.5,
        &ScriptedConfig::default(),
        &mut ahead,
    );
    let (info, last) = loop {
        let step = env.step(&ahead, &mut obs);
        if step.done != Done::No {
            break (step.episode.unwrap(), step.reward);
        }
    };
    assert!(
        !info.success && !info.timeout,
        "lost, not timed out: {info:?}"
    );
    // Straying costs what the rest of the path would have paid (1 per step of 1.3 m/s).
    let rest_paid = info.final_distance / (1.3 * 0.2);
    assert!(last < 1.0 - rest_paid, "{last} against {rest_paid}");
    assert!(env.deviation > 1.0);
    // Standing earns no progress, and the episode is cut after 2 x length / speed + 5 s.
    let long = given_path(&[[0.0, 0.0], [0.0, 13.0]], 1.3, 20.0).unwrap();
    env.play_given(vec![long]);
    env.reset(2, &mut obs);
    let mut stand = [0.0; 12];
    let scripted = ScriptedConfig::default();
    let mut steps = 0;
    let info = loop {
        steps += 1;
        let m = &env.inner.matcher;
        mmrl::tasks::scripted::trajectory_towards(m, Vec3::ZERO, &scripted, &mut stand);
        let step = env.step(&stand, &mut obs);
        // Once stopped (a second or two from the start frame's motion).
        if steps > 10 {
            assert!(
                step.reward < 0.05,
                "standing pays {} at step {steps}",
                step.reward
            );
        }
        if step.done != Done::No {
            break step.episode.unwrap();
        }
    };
    assert!(info.timeout, "{info:?}");
    assert_eq!(steps, ((2.0 * 13.0 / 1.3 + 5.0) / 0.2_f32).ceil() as u32);
}

#[test]
fn random_training_paths_are_reproducible_and_inside_the_area() {
    let task = path_task();
    let mut env = path_env(&task);
    let mut obs = vec![0.0; env.observation_spec().size()];
    env.reset(11, &mut obs);
    let first = env.path.clone();
    env.reset(12, &mut obs);
    assert_ne!(env.path, first);
    env.reset(11, &mut obs);
    assert_eq!(env.path, first, "the same seed, the same path");
    for seed in 0..50 {
        env.reset(seed, &mut obs);
        let half = 0.5 * task.area_size;
        assert!(env
            .path
            .way
            .points()
            .iter()
            .all(|p| p.abs().max_element() <= half));
    }
}

/// Sharp corners make the scripted controllers jump between far poses with a foot held out
/// of the leg's reach; the shown motion still stays inside the clips: no joint faster than
/// the clips move it, no foot higher. Measured: 0 on each controller (the corner and hand
/// queries showed a knee at 1.35x and 1.21x its fastest, one frame each, before the legs'
/// IK kept to the clips' speeds).
#[test]
fn scripted_paths_with_sharp_corners_stay_inside_the_clips() {
    let root = env!("CARGO_MANIFEST_DIR");
    let (code, out, err) = mmrl(&[
        "baseline",
        "--config",
        &format!("{root}/configs/path.toml"),
        "--episodes",
        "1000",
        "--seed",
        "7",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
    for controller in ["corner", "hand", "springs"] {
        let beyond = &report[controller]["frames_beyond_envelope_per_min"];
        assert_eq!(
            beyond.as_f64(),
            Some(0.0),
            "{controller}: {}",
            report[controller]["worst_envelope_frames"]
        );
    }
}

#[test]
fn the_shipped_shapes_load_and_the_baselines_report_each() {
    let root = env!("CARGO_MANIFEST_DIR");
    let text = std::fs::read_to_string(format!("{root}/data/paths/all.json")).unwrap();
    let shapes = parse_paths(&text, "all.json", 20.0).unwrap();
    let names: Vec<&str> = shapes.iter().map(|p| p.name.as_str()).collect();
    for shape in ["figure8", "square", "zigzag", "circle", "trail"] {
        assert!(
            names.contains(&format!("{shape} walk").as_str()),
            "{names:?}"
        );
    }
    let square = format!("{root}/data/paths/square.json");
    let (code, out, err) = mmrl(&[
        "baseline",
        "--config",
        &format!("{root}/configs/path.toml"),
        "--paths",
        &square,
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
    for controller in ["corner", "hand", "springs"] {
        let given = &report[controller]["path"]["given"];
        assert_eq!(
            given.as_array().map(|g| g.len()),
            Some(2),
            "{controller}: {given}"
        );
        assert_eq!(given[0]["name"], "square walk");
        assert_eq!(report[controller]["episodes"], 2);
    }
}

#[test]
fn bad_paths_files_are_refused_with_a_line_that_names_them() {
    let root = env!("CARGO_MANIFEST_DIR");
    let config = format!("{root}/configs/path.toml");
    let dir = std::env::temp_dir().join(format!("mmrl-paths-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cases = [
        ("empty.json", "[]", "holds no path"),
        (
            "short.json",
            r#"{"points": [[0, 0]], "speed": 1}"#,
            "path 0: needs at least 2 points",
        ),
        (
            "far.json",
            r#"{"points": [[0, 0], [0, 2e5]], "speed": 1}"#,
            "beyond the coordinates' limit (|x|, |z| <= 100000 m)",
        ),
        (
            "broken.json",
            r#"{"points": [[0, 0], [0, 5]"#,
            "broken.json:",
        ),
    ];
    for (name, text, says) in cases {
        let file = dir.join(name);
        std::fs::write(&file, text).unwrap();
        let file = file.display().to_string();
        let (code, _, err) = mmrl(&["baseline", "--config", &config, "--paths", &file]);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(err.contains(&file) && err.contains(says), "{name}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
    let (code, _, err) = mmrl(&[
        "baseline",
        "--config",
        &format!("{root}/configs/goal.toml"),
        "--paths",
        &format!("{root}/data/paths/square.json"),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("--paths: only the path task"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn play_follows_the_given_paths_in_turn_then_stands() {
    let root = env!("CARGO_MANIFEST_DIR");
    let dir = std::env::temp_dir().join(format!("mmrl-play-paths-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("square.json");
    let (code, _, err) = mmrl(&[
        "play",
        "--checkpoint",
        &format!("{root}/checkpoints/pretrained/path"),
        "--paths",
        &format!("{root}/data/paths/square.json"),
        "--seconds",
        "45",
        "--out",
        &out.display().to_string(),
    ]);
    assert_eq!(code, 0, "{err}");
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(
        rec["paths"].as_array().unwrap().len(),
        2,
        "walked, then run"
    );
    let goals = rec["goals"].as_array().unwrap();
    assert!(goals.iter().all(|g| g["reached"] == true), "{goals:?}");
    // With both behind it, the character stands at the end (the square's corner it began at).
    let frames = rec["frames"].as_array().unwrap();
    let at = |f: &serde_json::Value| {
        let p = &f["root_position"];
        Vec2::new(p[0].as_f64().unwrap() as f32, p[2].as_f64().unwrap() as f32)
    };
    let last = at(frames.last().unwrap());
    let earlier = at(&frames[frames.len() - 90]);
    assert!(last.distance(earlier) < 0.3, "{earlier} -> {last}");
    // Near it: a run ends 0.5 m before the end, and stopping from 3 m/s takes a metre.
    assert!(last.length() < 2.0, "{last}");
    std::fs::remove_dir_all(&dir).ok();
}
