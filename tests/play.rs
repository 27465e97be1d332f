//! `mmrl play` and `mmrl plot`: every output reloads and shows what was played; bad arguments
//! are one-line errors.

mod common;

use common::mmrl;
use common::page::{self, decode_png};

use mmrl::motion::bvh::Bvh;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

const GOAL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/goal.toml");
const OBSTACLES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/obstacles.toml");

/// `mmrl play --scripted --config CONFIG --out OUT... EXTRA...`, which must succeed.
fn play(config: &str, outs: &[&Path], extra: &[&str]) {
    let mut args = vec!["play", "--scripted", "--config", config];
    for out in outs {
        args.extend(["--out", out.to_str().unwrap()]);
    }
    args.extend(extra);
    let (code, _, err) = mmrl(&args);
    assert_eq!(code, 0, "{err}");
    for out in outs {
        assert!(out.is_file(), "{} not written: {err}", out.display());
    }
}

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn vec3(v: &Value) -> [f32; 3] {
    [0, 1, 2].map(|k| v[k].as_f64().unwrap() as f32)
}

/// The fraction of pixels that differ clearly from the most common colour (the background),
/// and the number of distinct colours.
fn non_background(pixels: &[[u8; 3]]) -> (f64, usize) {
    let mut counts = std::collections::HashMap::new();
    for p in pixels {
        *counts.entry(*p).or_insert(0usize) += 1;
    }
    let background = *counts.iter().max_by_key(|(_, n)| **n).unwrap().0;
    let differing = pixels
        .iter()
        .filter(|p| (0..3).any(|k| p[k].abs_diff(background[k]) > 24))
        .count();
    (differing as f64 / pixels.len() as f64, counts.len())
}

/// The largest distance (m, per axis) between a joint placed by the BVH and the recording.
fn worst_joint_error(bvh: &Bvh, rec: &Value) -> f32 {
    let frames = rec["frames"].as_array().unwrap();
    assert_eq!(frames.len(), bvh.frame_count());
    let mut worst = 0f32;
    for (f, frame) in frames.iter().enumerate() {
        let ours = bvh.world_positions(f);
        for (j, p) in frame["positions"].as_array().unwrap().iter().enumerate() {
            let [x, y, z] = vec3(p);
            worst = worst.max((ours[j] - glam::Vec3::new(x, y, z)).abs().max_element());
        }
    }
    worst
}

#[test]
fn bvh_holds_the_played_motion_in_world_space() {
    let dir = tempfile::tempdir().unwrap();
    let bvh_path = dir.path().join("walk.bvh");
    let json_path = dir.path().join("walk.json");
    play(
        GOAL,
        &[&bvh_path, &json_path],
        &["--seconds", "4", "--seed", "3"],
    );
    let bvh = Bvh::load(&bvh_path).unwrap();
    let rec = read_json(&json_path);
    let fps = rec["fps"].as_f64().unwrap() as f32;
    assert!((fps - 30.0).abs() < 1e-3, "{fps}");
    assert_eq!(bvh.frame_count(), (4.0 * fps).round() as usize);
    assert!((bvh.frame_time - 1.0 / fps).abs() < 1e-6);
    let names: Vec<&str> = bvh.joints.iter().map(|j| j.name.as_str()).collect();
    let joints: Vec<&str> = rec["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    assert_eq!(names, joints);

    // The BVH's own forward kinematics puts every joint where the recording shows it, so the
    // hips carry the world root motion and the locked feet are in the rotations.
    let worst = worst_joint_error(&bvh, &rec);
    assert!(
        worst < 1e-3,
        "BVH joints differ from the recording by {worst} m"
    );
    let hips = rec["hips"].as_u64().unwrap() as usize;
    let travelled = bvh.world_positions(bvh.frame_count() - 1)[hips] - bvh.world_positions(0)[hips];
    let travelled = glam::Vec2::new(travelled.x, travelled.z).length();
    assert!(travelled > 2.0, "the hips moved only {travelled} m in 4 s");

    // The same file through the `bvh` package and a forward kinematics of its own.
    if !common::have_python_bvh() {
        println!("skipping the independent reader: python3 with the `bvh` package not found (pip install bvh==0.3)");
        return;
    }
    let n = bvh.frame_count();
    let positions = common::positions_for_check(&bvh);
    let expected = dir.path().join("expected.json");
    let files = serde_json::json!({ "files": [{
        "path": bvh_path,
        "frames": n,
        "frame_time": bvh.frame_time,
        "joints": names,
        "positions": positions,
    }]});
    std::fs::write(&expected, files.to_string()).unwrap();
    let report = common::check_with_independent_reader(&expected);
    assert!(report.trim_end().ends_with(": ok"), "{report}");
}

#[test]
fn bvh_of_a_skeleton_with_a_joint_above_the_hips() {
    let Some(data) = common::bandai_dir() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let bvh_path = dir.path().join("bandai.bvh");
    let json_path = dir.path().join("bandai.json");
    let set = format!("motion.bvh_dir={}", data.display());
    play(
        GOAL,
        &[&bvh_path, &json_path],
        &["--seconds", "10", "--set", &set],
    );
    let bvh = Bvh::load(&bvh_path).unwrap();
    let rec = read_json(&json_path);
    let hips = rec["hips"].as_u64().unwrap() as usize;
    assert!(hips > 0, "the Bandai hips have a joint_Root above them");
    assert_eq!(
        bvh.joints[hips].channels.len(),
        6,
        "the hips carry positions"
    );
    // Bandai joints have position channels of their own, a little off their rest offsets.
    let worst = worst_joint_error(&bvh, &rec);
    assert!(
        worst < 3e-3,
        "BVH joints differ from the recording by {worst} m"
    );
}

#[test]
fn json_records_the_walk_through_given_goals() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("goals.json");
    let goals = [[2.0, 3.0], [-2.0, 5.0], [0.0, 0.0]];
    play(
        GOAL,
        &[&path],
        &["--seconds", "15", "--goals", "2,3; -2,5 ;0,0"],
    );
    let rec = read_json(&path);
    for key in [
        "task",
        "fps",
        "step_frames",
        "joints",
        "parents",
        "offsets",
        "hips",
        "frames",
        "goals",
        "obstacles",
        "events",
        "end",
    ] {
        assert!(rec.get(key).is_some(), "no {key:?}");
    }
    assert_eq!(rec["task"], "goal");
    assert_eq!(rec["end"], "time");
    assert!(rec["obstacles"].is_null());
    let frames = rec["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 450);
    let joints = rec["joints"].as_array().unwrap().len();
    for key in [
        "root_position",
        "root_yaw",
        "database_frame",
        "positions",
        "rotations",
    ] {
        assert!(frames[0].get(key).is_some(), "no frames[0].{key}");
    }
    assert_eq!(frames[0]["positions"].as_array().unwrap().len(), joints);
    assert_eq!(frames[0]["rotations"][0].as_array().unwrap().len(), 4);

    // Each goal in turn, reached where the task says, the next one set from the frame after.
    let recorded = rec["goals"].as_array().unwrap();
    assert_eq!(recorded.len(), goals.len());
    let radius = rec["success_radius_m"].as_f64().unwrap() as f32;
    let events = rec["events"].as_array().unwrap();
    let successes: Vec<&Value> = events.iter().filter(|e| e["kind"] == "success").collect();
    assert_eq!(successes.len(), goals.len(), "{successes:?}");
    let mut start = 0;
    for (i, (g, want)) in recorded.iter().zip(goals).enumerate() {
        assert_eq!(vec3(&g["position"]), [want[0], 0.0, want[1]]);
        assert_eq!(g["reached"], true, "goal {i}");
        assert_eq!(g["start_frame"].as_u64().unwrap(), start);
        let end = g["end_frame"].as_u64().unwrap();
        assert_eq!(successes[i]["goal"].as_u64().unwrap(), i as u64);
        assert_eq!(successes[i]["frame"].as_u64().unwrap() + 1, end);
        let [x, _, z] = vec3(&frames[end as usize - 1]["root_position"]);
        let miss = glam::Vec2::new(x - want[0], z - want[1]).length();
        assert!(miss < radius, "goal {i}: {miss} m away at its success");
        start = end;
    }
    // A search starts every step, the first choosing what frame 0 shows (the start frame
    // itself is never shown); jumps name where they went.
    let step = rec["step_frames"].as_u64().unwrap();
    let searches: Vec<u64> = events
        .iter()
        .filter(|e| e["kind"] == "search")
        .map(|e| e["frame"].as_u64().unwrap())
        .collect();
    assert_eq!(searches.len() as u64, 450u64.div_ceil(step));
    assert!(searches
        .iter()
        .enumerate()
        .all(|(i, &f)| f == i as u64 * step));
    let jump = events.iter().find(|e| e["kind"] == "jump").expect("a jump");
    let at = jump["frame"].as_u64().unwrap() as usize;
    assert_eq!(jump["to"], frames[at]["database_frame"]);
    assert!(jump["clip"].as_str().is_some_and(|c| !c.is_empty()));
}

#[test]
fn html_runs_in_a_headless_browser_and_shows_the_scene() {
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("view.html");
    play(OBSTACLES, &[&page], &["--seconds", "6"]);
    let html = std::fs::read_to_string(&page).unwrap();
    // One self-contained file: nothing fetched from anywhere. (three.js, inlined, names
    // XML namespaces and papers by URL; the browser check below sees that it fetches none.)
    let own = html.replace(mmrl::output::three::script(), "");
    assert!(own.len() < html.len(), "three.js is inlined");
    for needle in [
        "http://",
        "https://",
        "<script src",
        "<link",
        "@import",
        "import(",
    ] {
        assert!(!own.contains(needle), "the page refers to {needle:?}");
    }
    assert!(html.contains("\"obstacles\":{"), "the boxes are embedded");

    let chromium = std::env::var_os("CHROMIUM")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/bin/chromium"));
    if !chromium.is_file() {
        println!(
            "skipping the browser check: {} not found (apt-get install chromium)",
            chromium.display()
        );
        return;
    }
    let shot = dir.path().join("shot.png");
    let check = Command::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scripts/check_html.sh"
    ))
    .arg(&page)
    .arg(&shot)
    .env("CHROMIUM", &chromium)
    .output()
    .unwrap();
    let report = String::from_utf8_lossy(&check.stdout);
    println!("{report}{}", String::from_utf8_lossy(&check.stderr));
    assert!(check.status.success(), "{report}");
    let (w, h, pixels) = decode_png(&shot);
    assert_eq!((w, h), (1280, 720));
    let (drawn, colours) = non_background(&pixels);
    println!(
        "screenshot: {:.1}% of pixels drawn, {colours} colours",
        drawn * 100.0
    );
    assert!(drawn > 0.05 && colours > 50, "the screenshot looks blank");

    // The check itself catches a script error.
    let broken = dir.path().join("broken.html");
    std::fs::write(
        &broken,
        html.replacen("const N = ", "noSuchFunction();\nconst N = ", 1),
    )
    .unwrap();
    let check = Command::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scripts/check_html.sh"
    ))
    .arg(&broken)
    .arg(dir.path().join("broken.png"))
    .env("CHROMIUM", &chromium)
    .output()
    .unwrap();
    let report = String::from_utf8_lossy(&check.stdout);
    assert!(!check.status.success(), "{report}");
    assert!(report.contains("noSuchFunction"), "{report}");
}

#[test]
fn png_plots_the_path_goals_and_boxes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("top.png");
    let json = dir.path().join("top.json");
    play(
        OBSTACLES,
        &[&path, &json],
        &["--seconds", "8", "--seed", "2"],
    );
    let (w, h, pixels) = decode_png(&path);
    assert_eq!((w, h), (900, 900));
    let (drawn, colours) = non_background(&pixels);
    assert!(
        drawn > 0.02 && colours > 20,
        "{drawn} drawn, {colours} colours"
    );
    // A collision ends the recording early and is its last event; otherwise it runs the time.
    let rec = read_json(&json);
    let frames = rec["frames"].as_array().unwrap().len();
    let last = rec["events"].as_array().unwrap().last().unwrap().clone();
    if rec["end"] == "collision" {
        assert!(frames <= 240);
        assert_eq!(last["kind"], "collision");
        assert_eq!(last["frame"].as_u64().unwrap() as usize, frames - 1);
    } else {
        assert_eq!(frames, 240);
    }
    let samples = rec["obstacles"]["samples"].as_array().unwrap();
    assert_eq!(samples[0]["frame"], 0);
    assert_eq!(
        samples[0]["centers"].as_array().unwrap().len(),
        rec["obstacles"]["axes"].as_array().unwrap().len()
    );
}

#[test]
fn plot_draws_the_learning_curve_of_a_run() {
    let dir = tempfile::tempdir().unwrap();
    let mut csv = String::from("steps,iteration,mean_return,success_rate,entropy\n");
    for i in 0..40 {
        let s = i as f64 / 39.0;
        // A gap where no episode finished.
        let ret = if i == 5 {
            String::new()
        } else {
            format!("{}", -60.0 + 50.0 * s)
        };
        csv += &format!("{},{i},{ret},{},0.5\n", i * 25_000, s * s);
    }
    std::fs::write(dir.path().join("metrics.csv"), csv).unwrap();
    let (code, _, err) = mmrl(&["plot", dir.path().to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let (w, h, pixels) = decode_png(&dir.path().join("learning_curve.png"));
    assert!(w > 400 && h > 300);
    let (drawn, _) = non_background(&pixels);
    assert!(drawn > 0.01, "{drawn}");

    std::fs::write(dir.path().join("metrics.csv"), "steps,mean_return\n1,2\n").unwrap();
    let (code, _, err) = mmrl(&["plot", dir.path().to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("metrics.csv") && err.contains("success_rate"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");

    let (code, _, err) = mmrl(&["plot", "/no/such/run"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("/no/such/run/metrics.csv"), "{err}");
}

#[test]
fn bad_arguments_are_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("a.json");
    let json = json.to_str().unwrap();
    // A folder in the way of the output.
    let blocked = dir.path().join("taken.json");
    std::fs::create_dir(&blocked).unwrap();
    let blocked = blocked.to_str().unwrap();
    let cases: [(&[&str], i32, &[&str]); 7] = [
        (
            &["--goals", "1,2;x", "--out", json],
            2,
            &["--goals", "goal 2"],
        ),
        (
            &["--goals", ";", "--out", json],
            2,
            &["--goals", "no goals"],
        ),
        (&["--out", "walk.txt"], 2, &["walk.txt", ".bvh"]),
        (
            &["--out", "/no/such/folder/a.json"],
            2,
            &["/no/such/folder/a.json", "does not exist"],
        ),
        (&["--out", json, "--seconds", "0"], 2, &["--seconds"]),
        (&["--out", blocked], 2, &[blocked, "is a folder"]),
        (
            &["--out", json, "--set", "task.kind=\"point_mass\""],
            2,
            &["point_mass"],
        ),
    ];
    for (extra, want, needles) in cases {
        let mut args = vec!["play", "--scripted", "--config", GOAL];
        args.extend(extra);
        let (code, _, err) = mmrl(&args);
        assert_eq!(code, want, "{extra:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{extra:?}: {err}");
        for needle in needles {
            assert!(err.contains(needle), "{extra:?}: {err}");
        }
        assert!(!err.contains("panicked"), "{err}");
    }
    // A write that fails names the file and leaves no temporary file behind.
    let e = mmrl::output::write_atomic(Path::new(blocked), b"{}").unwrap_err();
    assert!(
        e.to_string()
            .starts_with(&format!("{blocked}: cannot write")),
        "{e}"
    );
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| n.to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");

    let (code, _, err) = mmrl(&["play", "--checkpoint", "runs/no-such-run", "--out", json]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("runs/no-such-run"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

#[test]
fn a_policy_closure_sees_each_new_goal_in_its_observation() {
    use mmrl::config::Experiment;
    use mmrl::motion::{block_search::BlockSearch, database::Database};
    use mmrl::tasks::recording::{record, scripted_controller, GoalPlan, RecordOptions};
    use mmrl::tasks::task_env::TaskEnv;
    use std::sync::Arc;

    let previous_query = ["task.observe_previous_query=true".to_string()];
    for (config, set) in [
        (GOAL, &[][..]),
        (OBSTACLES, &[][..]),
        (GOAL, &previous_query[..]),
    ] {
        let exp = Experiment::load(Path::new(config), set).unwrap();
        let db = Arc::new(Database::load(&exp.motion).unwrap());
        let search = Arc::new(BlockSearch::new(&db));
        let mut env = TaskEnv::new(db, search, &exp.motion, &exp.task);
        let goals = vec![glam::Vec2::new(1.5, 1.0), glam::Vec2::new(-1.0, 2.5)];
        let options = RecordOptions {
            seconds: 6.0,
            seed: 4,
            goals: GoalPlan::Listed(goals.clone()),
        };
        let mut scripted = scripted_controller(exp.scripted);
        let mut seen = Vec::new();
        let spec = mmrl::rl::env::Env::observation_spec(&env);
        let at = spec.grid_len() + mmrl::motion::features::POSE_DIM;
        let rec = record(&mut env, &options, |env, obs, action| {
            // Both tasks' state holds the goal in the root frame after the pose.
            let goal = env.goal_env().goal_in_root_frame();
            assert_eq!(&obs[at..at + 2], &goal[..], "{config}");
            seen.push(env.goal_env().goal);
            scripted(env, obs, action);
        });
        assert_eq!(rec.goals[0].position, glam::Vec3::new(1.5, 0.0, 1.0));
        assert!(seen.len() >= rec.frames.len() / rec.step_frames);
        // Boxes may stand in the way; on open ground the first goal is near enough.
        assert!(rec.goals[0].reached || config == OBSTACLES, "{config}");
        if rec.goals[0].reached {
            assert!(seen.contains(&glam::Vec3::new(-1.0, 0.0, 2.5)), "{config}");
        }
        // The env is left without the recorder's hook.
        assert!(env.goal_env().output.as_ref().unwrap().on_frame.is_none());
    }
}

/// The viewer of `config`'s scripted rollout (with `extra` arguments) in headless Chromium at
/// second 2, shadows on: the share of lit pixels around the character's hips and in the whole
/// picture, with the script's report. `None` where the browser tools are missing.
fn look_at_the_character(
    dir: &Path,
    name: &str,
    config: &str,
    extra: &[&str],
) -> Option<(f64, f64, Value)> {
    let page = dir.join(format!("{name}.html"));
    let mut args = vec!["--seconds", "4"];
    args.extend(extra);
    play(config, &[&page], &args);
    let shot = dir.join(format!("{name}.png"));
    let url = format!("file://{}#t=2&pause&shadows=1", page.display());
    let report = page::run_script("look.mjs", &[&url, shot.to_str().unwrap(), "2", "960x640"]);
    let at = report["character_pixel"].as_array().unwrap();
    let at = [at[0].as_f64().unwrap(), at[1].as_f64().unwrap()];
    let (near, all) = page::lit_share(&shot, at, 12);
    println!(
        "{name}: {:.0}% lit around the hips, {:.1}% in all",
        near * 100.0,
        all * 100.0
    );
    Some((near, all, report))
}

#[test]
fn the_viewer_shows_a_lit_body_on_every_skeleton() {
    if let Err(why) = page::browser() {
        println!("skipping: {why}");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // The synthetic database written as BVH files: a skeleton read from disk, in metres.
    let bvh_dir = dir.path().join("synth-bvh");
    let (code, _, err) = mmrl(&["synth", "--out", bvh_dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let metres = format!("motion.bvh_dir={}", bvh_dir.display());
    let mut sources = vec![("synthetic", String::new()), ("bvh-in-metres", metres)];
    match common::bandai_dir() {
        Some(d) => sources.push(("bandai", format!("motion.bvh_dir={}", d.display()))),
        None => println!("skipping Bandai: not found beside the repository"),
    }
    for (name, set) in &sources {
        let extra: Vec<&str> = if set.is_empty() {
            vec![]
        } else {
            vec!["--set", set]
        };
        let (near, all, report) = look_at_the_character(dir.path(), name, GOAL, &extra).unwrap();
        // The body fills the square around its hips; the dark ground elsewhere is unlit.
        assert!(
            near > 0.4,
            "{name}: only {near} of the pixels at the hips are the body"
        );
        assert!(all < 0.1, "{name}: {all} of the picture is lit");
        assert_eq!(report["shadows"], true, "{name}: {report}");
        assert_eq!(
            report["requests_elsewhere"],
            serde_json::json!([]),
            "{report}"
        );
    }
}

#[test]
fn the_viewer_drops_shadows_rather_than_stutter_among_200_boxes() {
    if let Err(why) = page::browser() {
        println!("skipping: {why}");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("boxes.html");
    play(OBSTACLES, &[&page], &["--seconds", "20", "--seed", "3"]);
    let html = std::fs::read_to_string(&page).unwrap();
    assert_eq!(html.matches("\"half_extents\":[[").count(), 1);
    let mut rates = Vec::new();
    for (fragment, seconds) in [("shadows=1", "4"), ("shadows=0", "4"), ("", "12")] {
        let url = format!("file://{}#t=5&{fragment}", page.display());
        let shot = dir.path().join("boxes.png");
        let report = page::run_script("look.mjs", &[&url, shot.to_str().unwrap(), seconds]);
        assert_eq!(
            report["requests_elsewhere"],
            serde_json::json!([]),
            "{report}"
        );
        rates.push((fragment, report));
    }
    for (fragment, r) in &rates {
        println!(
            "200 boxes, 1280x720, {}: {} frames/s (shadows {}, resolution x{})",
            if fragment.is_empty() {
                "left to the page"
            } else {
                fragment
            },
            r["fps"],
            r["shadows"],
            r["resolution"]
        );
    }
    // Left to itself, a page below 30 frames/s sheds its shadows (then resolution).
    let auto = &rates[2].1;
    let fps = auto["fps"].as_f64().unwrap();
    assert!(
        fps >= 30.0 || auto["shadows"] == false,
        "slow ({fps} frames/s) and still drawing shadows: {auto}"
    );
    assert_eq!(rates[0].1["shadows"], true, "forced on");
    assert_eq!(rates[1].1["shadows"], false, "forced off");
}

/// The GLB header and JSON chunk of `path`.
fn glb_json(path: &Path) -> Value {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..4], b"glTF");
    let word = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
    assert_eq!(word(4), 2, "glTF 2");
    assert_eq!(word(8), bytes.len(), "the header gives the file's length");
    assert_eq!(&bytes[16..20], b"JSON");
    let json_len = word(12);
    let bin_at = 20 + json_len;
    assert_eq!(&bytes[bin_at + 4..bin_at + 8], b"BIN\0");
    assert_eq!(bin_at + 8 + word(bin_at), bytes.len());
    serde_json::from_slice(&bytes[20..bin_at]).unwrap()
}

#[test]
fn glb_of_each_shipped_policy_is_valid_gltf_that_three_js_plays() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let modules = page::node_modules();
    if let Err(why) = &modules {
        println!("skipping the validator and three.js: {why}");
    }
    let bandai = common::bandai_dir().map(|d| format!("motion.bvh_dir={}", d.display()));
    let mut runs: Vec<(String, Vec<String>)> = ["goal", "obstacles", "navigate", "path"]
        .iter()
        .map(|p| {
            let checkpoint = root.join("checkpoints/pretrained").join(p);
            let args = [
                "--checkpoint",
                checkpoint.to_str().unwrap(),
                "--seconds",
                "6",
            ];
            (p.to_string(), args.map(String::from).to_vec())
        })
        .collect();
    if let Some(set) = &bandai {
        let args = [
            "--scripted",
            "--config",
            GOAL,
            "--seconds",
            "6",
            "--set",
            set,
        ];
        runs.push(("bandai".into(), args.map(String::from).to_vec()));
    }
    for (name, args) in runs {
        let glb = dir.path().join(format!("{name}.glb"));
        let json = dir.path().join(format!("{name}.json"));
        let mut all: Vec<&str> = vec!["play"];
        all.extend(args.iter().map(String::as_str));
        all.extend([
            "--out",
            glb.to_str().unwrap(),
            "--out",
            json.to_str().unwrap(),
        ]);
        let (code, _, err) = mmrl(&all);
        assert_eq!(code, 0, "{name}: {err}");
        let gltf = glb_json(&glb);
        let rec = read_json(&json);
        let joints = rec["joints"].as_array().unwrap().len();
        // A node per joint and the body; a rotation track per joint, and the root's (and the
        // hips', below a joint of their own) translation.
        assert_eq!(
            gltf["nodes"].as_array().unwrap().len(),
            joints + 1,
            "{name}"
        );
        assert_eq!(gltf["skins"][0]["joints"].as_array().unwrap().len(), joints);
        let translated = if rec["hips"] == 0 { 1 } else { 2 };
        let channels = gltf["animations"][0]["channels"].as_array().unwrap();
        assert_eq!(channels.len(), joints + translated, "{name}");
        if modules.is_err() {
            continue;
        }
        let report = page::run_script(
            "check_glb.mjs",
            &[glb.to_str().unwrap(), json.to_str().unwrap()],
        );
        assert_eq!(report["errors"], 0, "{name}: {report}");
        assert_eq!(report["warnings"], 0, "{name}: {report}");
        let frames = rec["frames"].as_array().unwrap().len();
        let fps = rec["fps"].as_f64().unwrap();
        let duration = report["animation_s"].as_f64().unwrap();
        assert!(
            (duration - (frames - 1) as f64 / fps).abs() < 1e-3,
            "{report}"
        );
        assert_eq!(report["bones"], joints, "{report}");
        assert!(
            report["skinned_vertices"].as_u64().unwrap() > 1000,
            "{report}"
        );
        // Bandai joints have position channels of their own, a little off their offsets.
        let tolerance = if name == "bandai" { 3e-3 } else { 1e-3 };
        let worst = report["worst_joint_error_m"].as_f64().unwrap();
        assert!(
            worst < tolerance,
            "{name}: joints {worst} m from the recording"
        );
    }
}

#[test]
fn vendored_three_js_is_the_pinned_release() {
    use sha2::{Digest, Sha256};
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("src/output/vendor/README.md")).unwrap();
    let version = mmrl::output::three::VERSION;
    assert!(
        readme.contains(&format!("three@{version}")),
        "README names {version}"
    );
    let installed = root.join("tests/browser/node_modules/three");
    let package: Value = serde_json::from_str(
        &std::fs::read_to_string(root.join("tests/browser/package.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(
        package["dependencies"]["three"], version,
        "tests/browser/package.json"
    );
    for file in mmrl::output::three::FILES {
        let on_disk = std::fs::read(root.join("src/output/vendor").join(file.name)).unwrap();
        let hash = format!("{:x}", Sha256::digest(&on_disk));
        assert_eq!(hash, file.sha256, "{}", file.name);
        assert_eq!(file.text.as_bytes(), &on_disk[..], "{}", file.name);
        assert!(
            readme.contains(&hash),
            "README records {}'s sha256",
            file.name
        );
        // The same bytes as npm's package of that version, where it is installed.
        let upstream = match file.name {
            "OrbitControls.js" => installed.join("examples/jsm/controls").join(file.name),
            name => installed.join("build").join(name),
        };
        match std::fs::read(&upstream) {
            Ok(bytes) => assert_eq!(
                format!("{:x}", Sha256::digest(&bytes)),
                hash,
                "{}",
                upstream.display()
            ),
            Err(_) => println!(
                "skipping the comparison with npm's: {} not installed",
                upstream.display()
            ),
        }
    }
}
