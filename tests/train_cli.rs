//! Training from the command line: kill and resume, inspect, eval.

mod common;

use common::mmrl;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn point_mass_config(dir: &Path, total_steps: u64) -> String {
    let path = dir.join("pm.toml");
    std::fs::write(
        &path,
        format!(
            "[experiment]\nname = \"pm\"\nseed = 3\n[task]\nkind = \"point_mass\"\n\
             [ppo]\ntotal_steps = {total_steps}\nnum_envs = 8\nrollout_steps = 64\nthreads = 1\n\
             [checkpoint]\ninterval_updates = 1\n"
        ),
    )
    .unwrap();
    path.to_string_lossy().into_owned()
}

/// `mmrl --config CONFIG [EXTRA...] --out RUN --quiet`: exit code, stdout, stderr.
fn train(config: &str, run: &Path, extra: &[&str]) -> (i32, String, String) {
    let mut args = vec!["--config", config];
    args.extend_from_slice(extra);
    args.extend(["--out", run.to_str().unwrap(), "--quiet"]);
    mmrl(&args)
}

/// `mmrl --config CONFIG --out RUN --quiet` in the background, its stderr to `stderr`.
fn spawn_training(config: &str, run: &Path, stderr: Stdio) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_mmrl"))
        .args([
            "--config",
            config,
            "--out",
            run.to_str().unwrap(),
            "--quiet",
        ])
        .stdout(Stdio::null())
        .stderr(stderr)
        .spawn()
        .unwrap()
}

/// `mmrl eval --checkpoint RUN --episodes N --seed 5 --json EXTRA...`, which must succeed.
fn eval_json(run: &Path, episodes: usize, extra: &[&str]) -> serde_json::Value {
    let episodes = episodes.to_string();
    let mut args = vec!["eval", "--checkpoint", run.to_str().unwrap()];
    args.extend(["--episodes", &episodes, "--seed", "5", "--json"]);
    args.extend_from_slice(extra);
    let (code, out, err) = mmrl(&args);
    assert_eq!(code, 0, "{extra:?}: {err}");
    serde_json::from_str(&out).unwrap()
}

fn goal_config() -> String {
    format!("{}/configs/goal.toml", env!("CARGO_MANIFEST_DIR"))
}

fn metrics_updates(run: &Path) -> Vec<u64> {
    let text = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect()
}

#[test]
fn a_killed_training_resumes_from_its_last_checkpoint_with_intact_files() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    // A long run, killed once its first checkpoint is on disk.
    let config = point_mass_config(dir.path(), 50_000_000);
    let mut child = spawn_training(&config, &run, Stdio::null());
    let latest = run.join("checkpoints/latest.txt");
    let start = Instant::now();
    while !latest.exists() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no checkpoint after 60 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    child.kill().unwrap();
    child.wait().unwrap();

    // What the killed run left is a loadable checkpoint.
    let (code, out, err) = mmrl(&["inspect", run.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    let at_kill: serde_json::Value = serde_json::from_str(&out).unwrap();
    let updates_at_kill = at_kill["updates"].as_u64().unwrap();
    assert!(updates_at_kill >= 1);

    // Resume with a budget a few updates past the checkpoint.
    let steps_per_update = 8 * 64;
    let target = (updates_at_kill + 3) * steps_per_update;
    let config = point_mass_config(dir.path(), target);
    let (code, _, err) = train(&config, &run, &["--resume"]);
    assert_eq!(code, 0, "{err}");
    let (_, out, _) = mmrl(&["inspect", run.to_str().unwrap(), "--json"]);
    let done: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(done["updates"].as_u64().unwrap(), updates_at_kill + 3);
    // One metrics row per update, none lost or doubled across the kill.
    let rows = metrics_updates(&run);
    assert_eq!(rows, (1..=updates_at_kill + 3).collect::<Vec<_>>());

    // A fresh run refuses to overwrite it.
    let (code, _, err) = train(&config, &run, &[]);
    assert_ne!(code, 0);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

#[test]
fn inspect_lists_layers_and_rejects_other_folders() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let config = point_mass_config(dir.path(), 1024);
    let (code, _, err) = train(&config, &run, &[]);
    assert_eq!(code, 0, "{err}");
    let (code, out, _) = mmrl(&["inspect", run.to_str().unwrap()]);
    assert_eq!(code, 0);
    assert!(
        out.contains("pm") && out.contains("policy.mean") && out.contains("total"),
        "{out}"
    );
    let (code, out, _) = mmrl(&["inspect", run.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(v["layers"].as_array().is_some_and(|l| l.len() >= 6), "{v}");

    let (code, _, err) = mmrl(&["inspect", dir.path().to_str().unwrap()]);
    assert_eq!(code, 2);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

#[test]
fn the_goal_task_trains_briefly_and_evaluates() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("goal");
    let (code, _, err) = train(&goal_config(), &run, &["--set", "ppo.total_steps=4096"]);
    assert_eq!(code, 0, "{err}");
    let v = eval_json(&run, 3, &[]);
    for key in [
        "episodes",
        "success_rate",
        "collision_rate",
        "timeout_rate",
        "mean_time_to_success_s",
        "mean_final_distance_m",
        "mean_return",
        "foot_sliding_cm_per_s",
    ] {
        assert!(v.get(key).is_some(), "{key} missing: {v}");
    }
    assert_eq!(v["episodes"], 3);

    // The trained policy plays, and training left its learning curve.
    assert!(run.join("learning_curve.png").is_file());
    let out = dir.path().join("policy.json");
    let (code, _, err) = mmrl(&[
        "play",
        "--checkpoint",
        run.to_str().unwrap(),
        "--seconds",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(rec["frames"].as_array().map(|f| f.len()), Some(60));
}

#[test]
fn eval_plays_the_component_it_is_told() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("goal");
    let set = [
        "--set",
        "ppo.total_steps=2048",
        "--set",
        "policy.mixture_components=3",
    ];
    let (code, _, err) = train(&goal_config(), &run, &set);
    assert_eq!(code, 0, "{err}");
    // What the episodes did (the controller's time per step is a measurement, not played).
    let eval = |extra: &[&str]| {
        let mut summary = eval_json(&run, 2, extra);
        let timed = summary
            .as_object_mut()
            .unwrap()
            .remove("controller_us_per_step");
        assert!(timed.is_some_and(|t| t.as_f64().is_some_and(|us| us > 0.0)));
        summary
    };
    // The default is the deterministic policy; a draw is reproducible from the seed.
    assert_eq!(eval(&[]), eval(&["--component", "likeliest"]));
    assert_eq!(
        eval(&["--component", "drawn"]),
        eval(&["--component", "drawn"])
    );
    assert_eq!(eval(&["--component", "teacher"])["episodes"], 2);

    // The point-mass task has no teacher in eval: refused in one line.
    let pm = dir.path().join("pm");
    let (code, _, err) = train(&point_mass_config(dir.path(), 1024), &pm, &[]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = mmrl(&[
        "eval",
        "--checkpoint",
        pm.to_str().unwrap(),
        "--component",
        "drawn",
    ]);
    assert_eq!(code, 2);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("--component"), "{err}");
}

#[test]
fn a_bare_config_name_is_found_in_configs_and_training_says_what_to_run_next() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    // `goal` (and `goal.toml`) name configs/goal.toml when run from the repository.
    let (code, _, err) = train("goal", &run, &["--set", "ppo.total_steps=2048"]);
    assert_eq!(code, 0, "{err}");
    let run_name = run.display().to_string();
    let next = err.lines().find(|l| l.starts_with("next:")).expect(&err);
    assert!(
        next.contains(&format!("mmrl play --checkpoint {run_name}"))
            && next.contains(&format!("mmrl eval --checkpoint {run_name}")),
        "{next}"
    );
    let (code, _, err) = train(
        "goal.toml",
        &dir.path().join("again"),
        &["--set", "ppo.total_steps=2048"],
    );
    assert_eq!(code, 0, "{err}");
    // A name found nowhere is one line naming it.
    let (code, _, err) = train("no_such_config", &dir.path().join("none"), &[]);
    assert_eq!(code, 2);
    assert_eq!(
        err.trim(),
        "error: no_such_config: no such config file, here or in configs/"
    );
}

#[test]
fn two_trainings_started_on_one_run_folder_never_both_write() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let config = point_mass_config(dir.path(), 50_000_000);
    let spawn = || spawn_training(&config, &run, Stdio::piped());
    let mut runs = vec![spawn(), spawn()];
    // One refuses at once; the other trains on (50M steps) until killed.
    let start = Instant::now();
    let refused = loop {
        if let Some(i) = runs
            .iter_mut()
            .position(|c| c.try_wait().unwrap().is_some())
        {
            break runs.swap_remove(i);
        }
        assert!(start.elapsed() < Duration::from_secs(30), "neither refused");
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut trains = runs.pop().unwrap();
    assert!(trains.try_wait().unwrap().is_none(), "both stopped");
    let refusal = refused.wait_with_output().unwrap();
    // Killed once it has written a row (the refusal can come before it has started).
    let metrics = run.join("metrics.csv");
    let rows_written = || std::fs::read_to_string(&metrics).is_ok_and(|t| t.lines().count() > 1);
    while !rows_written() {
        assert!(start.elapsed() < Duration::from_secs(60), "no row written");
        assert!(trains.try_wait().unwrap().is_none(), "the training stopped");
        std::thread::sleep(Duration::from_millis(20));
    }
    trains.kill().unwrap();
    trains.wait().unwrap();
    let err = String::from_utf8_lossy(&refusal.stderr);
    assert_eq!(refusal.status.code(), Some(2), "{err}");
    assert!(
        err.contains("is writing this run folder") && err.trim().lines().count() == 1,
        "{err}"
    );
    // What the folder holds is the one training's: a header and whole rows.
    let rows = metrics_updates(&run);
    assert_eq!(rows, (1..=rows.len() as u64).collect::<Vec<_>>());
}

#[test]
fn a_resume_with_another_network_names_the_key_that_differs() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let config = point_mass_config(dir.path(), 2 * 8 * 64);
    let (code, _, err) = train(&config, &run, &[]);
    assert_eq!(code, 0, "{err}");
    let longer = point_mass_config(dir.path(), 4 * 8 * 64);
    let wider = ["--set", "policy.hidden_sizes=[64, 64]", "--resume"];
    let (code, _, err) = train(&longer, &run, &wider);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("policy.hidden_sizes: checkpoint [32, 32], config [64, 64]")
            && err.trim().lines().count() == 1,
        "{err}"
    );
}

#[test]
fn a_checkpoint_file_cut_short_or_edited_is_refused_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let config = point_mass_config(dir.path(), 1024);
    let (code, _, err) = train(&config, &run, &[]);
    assert_eq!(code, 0, "{err}");
    let latest = std::fs::read_to_string(run.join("checkpoints/latest.txt")).unwrap();
    let ckpt = run.join("checkpoints").join(latest.trim());
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ckpt.join("meta.json")).unwrap()).unwrap();
    for name in [
        "config.toml",
        "model.bpk",
        "normalizer.bpk",
        "optimizer.bpk",
    ] {
        let hash = meta["files"][name].as_str().unwrap_or_default();
        assert_eq!(hash.len(), 64, "{name}: {hash:?}");
    }
    let eval = || {
        mmrl(&[
            "eval",
            "--checkpoint",
            run.to_str().unwrap(),
            "--episodes",
            "2",
        ])
    };
    assert_eq!(eval().0, 0, "the intact checkpoint evaluates");

    // A config cut after its [experiment] table would otherwise evaluate with defaults.
    let path = ckpt.join("config.toml");
    let original = std::fs::read(&path).unwrap();
    let text = String::from_utf8(original.clone()).unwrap();
    let cut = &text[..text.find("[task]").unwrap()];
    for damaged in [
        cut.as_bytes().to_vec(),
        text.replace("seed = 3", "seed = 4").into_bytes(),
    ] {
        std::fs::write(&path, &damaged).unwrap();
        let (code, _, err) = eval();
        assert_eq!(code, 2, "{err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(
            err.contains("config.toml") && err.contains("damaged"),
            "{err}"
        );
    }
    std::fs::write(&path, &original).unwrap();
    for name in ["model.bpk", "normalizer.bpk"] {
        let path = ckpt.join(name);
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 1]).unwrap();
        let (code, _, err) = eval();
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(name) && err.contains("damaged"), "{err}");
        std::fs::write(&path, &bytes).unwrap();
    }
    assert_eq!(eval().0, 0, "restored, it evaluates again");
}

/// A goal policy trained on the three CMU clips (CMU's unit, 120 fps, read at its true size)
/// walks to its goal and then stands there.
#[test]
fn a_goal_policy_on_cmu_clips_walks_to_its_goal_and_stands_there() {
    let Some(cmu) = common::cmu_dir() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("goal");
    let data = format!("motion.bvh_dir={}", cmu.display());
    let (code, _, err) = train(&goal_config(), &run, &["--set", &data]);
    assert_eq!(code, 0, "{err}");
    let record = dir.path().join("walk.json");
    let (code, out, err) = mmrl(&[
        "play",
        "--checkpoint",
        run.to_str().unwrap(),
        "--goals",
        "1,3",
        "--seconds",
        "20",
        "--out",
        record.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let said = format!("{out}{err}");
    assert!(said.contains("1 of 1 goals reached"), "{said}");
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    let fps = rec["fps"].as_f64().unwrap();
    let roots: Vec<[f64; 2]> = rec["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            let p = &f["root_position"];
            [p[0].as_f64().unwrap(), p[2].as_f64().unwrap()]
        })
        .collect();
    // From 8 s on (it arrives in about 4 s): near the goal, and all but still.
    let after = (8.0 * fps) as usize;
    let from_goal = roots[after..]
        .iter()
        .map(|p| (p[0] - 1.0).hypot(p[1] - 3.0))
        .fold(0.0, f64::max);
    let walked: f64 = roots[after..]
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum();
    let speed = walked * fps / (roots.len() - 1 - after) as f64;
    println!("after 8 s: at most {from_goal:.2} m from the goal, {speed:.3} m/s on average");
    assert!(from_goal < 0.6, "{from_goal}");
    assert!(speed < 0.15, "{speed}");
}
