//! The `mmrl` binary: exit codes and one-line errors that name what is wrong.

mod common;

use common::mmrl;

#[test]
fn a_malformed_bvh_in_the_data_folder_is_named_with_its_line() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("bad.bvh"),
        "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 3 Xposition Yposition\n}\nMOTION\n",
    )
    .unwrap();
    let (code, _, err) = mmrl(&[
        "db",
        "--set",
        &format!("motion.bvh_dir={}", dir.path().display()),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("bad.bvh:5:"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!err.contains("panicked"));
}

#[test]
fn config_errors_name_the_key_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("c.toml");
    std::fs::write(&cfg, "[motion]\nstep_secondz = 0.2\n").unwrap();
    let (code, _, err) = mmrl(&["db", "--config", cfg.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        err.contains("motion") && err.contains("step_secondz"),
        "{err}"
    );

    let (code, _, err) = mmrl(&["db", "--set", "motion.bvh_dir=/definitely/not/here"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("motion.bvh_dir") && err.contains("/definitely/not/here"),
        "{err}"
    );

    // A teacher on the sensor cannot follow the policy: said, not silently ignored.
    let (code, _, err) = mmrl(&["db", "--set", "scripted.follow_policy=0.1"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("scripted.follow_policy") && err.lines().count() == 1,
        "{err}"
    );
    // Weights the teacher judges need a mixture and a look-ahead teacher that sees the boxes.
    let (code, _, err) = mmrl(&["db", "--set", "ppo.teacher_cost_temperature_m=0.3"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("ppo.teacher_cost_temperature_m") && err.lines().count() == 1,
        "{err}"
    );
    let (code, _, err) = mmrl(&["db", "--set", "scripted.seeing_margin_m=-0.1"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("scripted.seeing_margin_m must be in [0, 2], got -0.1")
            && err.lines().count() == 1,
        "{err}"
    );

    let (code, _, err) = mmrl(&["db", "--config", "/no/such/config.toml"]);
    assert_eq!(code, 2);
    assert!(err.contains("/no/such/config.toml"), "{err}");
}

#[test]
fn db_json_describes_the_bandai_database() {
    let Some(dir) = common::bandai_dir() else {
        return;
    };
    let (code, out, err) = mmrl(&[
        "db",
        "--json",
        "--set",
        &format!("motion.bvh_dir={}", dir.display()),
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["source"], "bvh");
    assert_eq!(v["frames"], 85182);
    assert_eq!(v["feature_dim"], 27);
    assert_eq!(v["mirrored"], true);
}

#[test]
fn bench_search_finds_no_mismatch() {
    let Some(dir) = common::bandai_dir() else {
        return;
    };
    let (code, out, err) = mmrl(&[
        "bench",
        "search",
        "--json",
        "--queries",
        "200",
        "--set",
        &format!("motion.bvh_dir={}", dir.display()),
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["mismatches"], 0);
    assert_eq!(v["blocks_frame_differences"], 0);
    assert_eq!(v["queries"], 200);
}

#[test]
fn bench_train_breaks_the_cost_of_an_obstacle_step_down() {
    let (code, out, err) = mmrl(&[
        "bench",
        "train",
        "--config",
        "configs/obstacles.toml",
        "--steps",
        "2048",
        "--json",
        "--set",
        "task.obstacle_curriculum=0",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let us = |path: &str| {
        v.pointer(path)
            .and_then(|x| x.as_f64())
            .unwrap_or_else(|| panic!("{path} in {out}"))
    };
    assert_eq!(v["steps"], 2048);
    for part in ["matching", "boxes", "sensor", "path_field"] {
        let (x, total) = (
            us(&format!("/per_step_us/env/{part}")),
            us("/per_step_us/env/total"),
        );
        assert!(x > 0.0 && x < total, "env {part}: {x} of {total}");
    }
    for part in ["searches", "space_time", "paths", "planning"] {
        let (x, total) = (
            us(&format!("/per_step_us/teacher/{part}")),
            us("/per_step_us/teacher/total"),
        );
        assert!(x > 0.0 && x < total, "teacher {part}: {x} of {total}");
    }
    assert!(us("/per_step_us/inference") > 0.0 && us("/per_step_us/update_wall") > 0.0);
    // The config labels a quarter of the envs: 33 play-outs per labelled state, fewer
    // where the planner stops early (standing still needs no search).
    let searches = us("/teacher_searches_per_step");
    assert!(
        searches > 4.0 && searches < 33.0 * 0.25 + 1e-9,
        "{searches}"
    );
    let (rollouts, updates) = (us("/rollout_wall_s"), us("/update_wall_s"));
    assert!(rollouts > 0.0 && updates > 0.0, "{out}");
    assert!(us("/peak_resident_mb") > 10.0);
}

#[test]
fn synth_writes_bvh_that_loads_back_here_and_in_an_independent_reader() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("synth");
    let (code, _, err) = mmrl(&["synth", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let (_, built_in, _) = mmrl(&["db", "--json"]);
    let (code, loaded, err) = mmrl(&[
        "db",
        "--json",
        "--set",
        &format!("motion.bvh_dir={}", out.display()),
    ]);
    assert_eq!(code, 0, "{err}");
    let a: serde_json::Value = serde_json::from_str(&built_in).unwrap();
    let b: serde_json::Value = serde_json::from_str(&loaded).unwrap();
    assert_eq!(a["source"], "synthetic");
    assert_eq!(b["source"], "bvh");
    for key in ["frames", "clips", "joints", "searchable_frames"] {
        assert_eq!(a[key], b[key], "{key}");
    }

    // The same files through the `bvh` package and a forward kinematics of its own.
    if !common::have_python_bvh() {
        println!("skipping the independent reader: python3 with the `bvh` package not found (pip install bvh==0.3)");
        return;
    }
    let mut files = Vec::new();
    let mut paths: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    paths.sort();
    for path in paths.iter().step_by(3) {
        let bvh = mmrl::motion::bvh::Bvh::load(path).unwrap();
        let frames = bvh.frame_count();
        let positions = common::positions_for_check(&bvh);
        files.push(serde_json::json!({
            "path": path,
            "frames": frames,
            "frame_time": bvh.frame_time,
            "joints": bvh.joints.iter().map(|j| j.name.clone()).collect::<Vec<_>>(),
            "positions": positions,
        }));
    }
    let expected = dir.path().join("expected.json");
    std::fs::write(&expected, serde_json::json!({ "files": files }).to_string()).unwrap();
    let report = common::check_with_independent_reader(&expected);
    assert_eq!(
        report.lines().filter(|l| l.ends_with(": ok")).count(),
        files.len()
    );
}

#[test]
fn bench_reach_bounds_the_obstacle_task_and_refuses_the_goal_task() {
    let (code, out, err) = mmrl(&[
        "bench",
        "reach",
        "--config",
        "configs/obstacles.toml",
        "--episodes",
        "4",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["episodes"], 4);
    let rate = v["reachable_rate"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&rate), "{v}");
    // Goals are at least 1 m away (0.5 m to the success circle), and the point moves at
    // most ~12% faster than 3.5 m/s: no arrival before 0.5 / (3.5 * 1.12) = 0.128 s.
    let arrival = v["mean_earliest_arrival_s"].as_f64().unwrap();
    assert!(rate == 0.0 || arrival >= 0.128, "{v}");

    let (code, _, err) = mmrl(&["bench", "reach", "--config", "configs/goal.toml"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("task.kind"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

#[test]
fn bench_oracle_plays_the_obstacle_task_seeing_every_box_and_refuses_the_goal_task() {
    let run = |extra: &[&str]| {
        let mut args = vec![
            "bench",
            "oracle",
            "--config",
            "configs/obstacles.toml",
            "--episodes",
            "6",
            "--json",
        ];
        args.extend_from_slice(extra);
        let (code, out, err) = mmrl(&args);
        assert_eq!(code, 0, "{err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(v["episodes"], 6);
        v
    };
    let v = run(&[]);
    let ends: f64 = ["success_rate", "collision_rate", "timeout_rate"]
        .iter()
        .map(|k| v[k].as_f64().unwrap())
        .sum();
    assert!((ends - 1.0).abs() < 1e-6, "{v}");
    // The collision breakdown is there exactly when something was hit.
    if v["collision_rate"].as_f64().unwrap() > 0.0 {
        let walked_into = v["collisions_walked_into"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&walked_into), "{v}");
        assert!(
            v["mean_collision_speed_m_per_s"].as_f64().unwrap() >= 0.0,
            "{v}"
        );
    } else {
        assert!(v.get("collisions_walked_into").is_none(), "{v}");
    }
    // One box in 40 x 40 m: seeing it, the planner reaches every goal.
    let v = run(&["--set", "task.obstacle_count=1"]);
    assert_eq!(v["success_rate"], 1.0, "{v}");
    assert!(v.get("collisions_walked_into").is_none(), "{v}");
    assert!(v.get("mean_collision_speed_m_per_s").is_none(), "{v}");

    let (code, _, err) = mmrl(&["bench", "oracle", "--config", "configs/goal.toml"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("task.kind"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

#[test]
fn bench_imitation_fits_the_teacher_and_says_when_too_few_states_were_collected() {
    let (code, out, err) = mmrl(&[
        "bench",
        "imitation",
        "--config",
        "configs/obstacles.toml",
        "--states",
        "3000",
        "--epochs",
        "2",
        "--json",
        "--set",
        "task.obstacle_count=20",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["epochs"].as_array().unwrap().len(), 2, "{v}");
    assert_eq!(v["mixture_components"], 8, "{v}");
    let states = v["train_states"].as_u64().unwrap() + v["held_out_states"].as_u64().unwrap();
    assert!(states >= 3000, "{v}");
    let loss = v["epochs"][1]["held_out_loss"].as_f64().unwrap();
    let nearest = v["epochs"][1]["held_out_nearest_loss"].as_f64().unwrap();
    assert!(loss.is_finite() && nearest <= loss + 1e-9, "{v}");

    // 100 states are one episode per env: none is held out.
    let (code, _, err) = mmrl(&[
        "bench",
        "imitation",
        "--config",
        "configs/obstacles.toml",
        "--states",
        "100",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--states"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

#[test]
fn a_closed_output_pipe_ends_quietly() {
    // `mmrl db | head -1`: the reader is gone before the report is written.
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_mmrl"))
        .arg("db")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{:?} {err}", out.status);
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn commands_that_play_a_character_refuse_the_point_mass_task() {
    for args in [
        &["baseline", "--episodes", "1"][..],
        &["bench", "env", "--seconds", "0.1"][..],
    ] {
        let mut args = args.to_vec();
        args.extend(["--set", "task.kind=\"point_mass\""]);
        let (code, _, err) = mmrl(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert_eq!(
            err.trim(),
            "error: task.kind = \"point_mass\" has no character; use \"goal\", \"obstacles\" or \"path\"",
            "{args:?}"
        );
    }
}

#[test]
fn config_values_that_would_crash_or_hang_are_one_line_errors_within_5_s() {
    let obstacles = format!("{}/configs/obstacles.toml", env!("CARGO_MANIFEST_DIR"));
    for (set, says) in [
        (
            "task.area_size=1e30",
            "task.area_size must be in (0, 200], got 1e30",
        ),
        (
            "task.obstacle_count=100000",
            "task.obstacle_count must be in [0, 1000], got 100000",
        ),
        (
            "task.obstacle_max_length=1e9",
            "task.obstacle_max_length must be in (0, 50], got 1e9",
        ),
        (
            "task.character_radius_m=50",
            "task.character_radius_m must be in (0, 2], got 50",
        ),
        // In range, but 1,000 boxes of up to 10 m leave no way to the first goals of seed 1
        // (the config's seed 2 draws a goal near enough to pass: the error is the point here,
        // not the density).
        (
            "task.obstacle_count=1000",
            "no passable layout in 1000 draws: fewer, shorter or thinner boxes",
        ),
    ] {
        let start = std::time::Instant::now();
        let args = [
            "baseline",
            "--config",
            &obstacles,
            "--set",
            set,
            "--set",
            "experiment.seed=1",
        ];
        let (code, _, err) = mmrl(&[&args[..], &["--episodes", "2"]].concat());
        let took = start.elapsed();
        assert_eq!(code, 2, "{set}: {err}");
        assert!(
            err.contains(says) && err.trim().lines().count() == 1,
            "{set}: {err}"
        );
        assert!(took.as_secs_f32() < 5.0, "{set}: {took:?}");
    }
}

#[test]
fn the_teachers_choice_among_the_components_needs_a_teacher_that_judges() {
    // The paper config's teacher plans one step on its samples: it cannot judge a query.
    for args in [
        &[
            "eval",
            "--checkpoint",
            "checkpoints/pretrained/obstacles",
            "--component",
            "planned",
        ][..],
        &[
            "bench",
            "chooser",
            "--checkpoint",
            "checkpoints/pretrained/obstacles",
        ][..],
        &[
            "eval",
            "--checkpoint",
            "checkpoints/pretrained/obstacles",
            "--set",
            "play.choice=lookahead",
        ][..],
    ] {
        let (code, _, err) = mmrl(args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(
            err.contains("look-ahead") && err.trim().lines().count() == 1,
            "{err}"
        );
    }
}
