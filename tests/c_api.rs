//! The C library (`capi/`, `capi/include/mmrl.h`): a C program built against it plays the
//! exported goal policy to its goals and the obstacle policy past a wall, and walks every
//! error path (`capi/tests/play.c`); under valgrind too. A C# program does the same through
//! the binding (`capi/bindings/csharp/`). The library links no trainer.

mod common;

use common::{episode_start, exported, played_roots};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// `cargo ARGS` in the repository (the runtime is its own package: built alone, without
/// the trainer's features).
fn cargo(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "cargo {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// Builds the runtime's libraries; returns the path of the one whose name ends in
/// `extension` (`a`, `so`).
fn runtime_library(extension: &str) -> PathBuf {
    built_library("release", extension)
}

/// The runtime library built with cargo's `profile`: the file of that extension.
fn built_library(profile: &str, extension: &str) -> PathBuf {
    let out = cargo(&[
        "build",
        "--profile",
        profile,
        "-p",
        "mmrl-runtime",
        "--message-format=json",
    ]);
    out.lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|m| m["reason"] == "compiler-artifact" && m["target"]["name"] == "mmrl_runtime")
        .flat_map(|m| m["filenames"].as_array().cloned().unwrap_or_default())
        .filter_map(|f| f.as_str().map(PathBuf::from))
        .find(|f| f.extension().is_some_and(|e| e == extension))
        .expect("cargo built the library")
}

/// Copies of the goal bundle damaged three ways, as `play.c` expects them.
fn bad_bundles(goal: &Path, bad: &Path) {
    let copy = |name: &str| {
        let dir = bad.join(name);
        std::fs::create_dir_all(&dir).unwrap();
        for entry in std::fs::read_dir(goal).unwrap() {
            let path = entry.unwrap().path();
            std::fs::copy(&path, dir.join(path.file_name().unwrap())).unwrap();
        }
        dir
    };
    let damaged = copy("damaged").join("motion.safetensors");
    let mut bytes = std::fs::read(&damaged).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x10;
    std::fs::write(&damaged, bytes).unwrap();

    let manifest = copy("version").join("manifest.json");
    let text = std::fs::read_to_string(&manifest).unwrap();
    std::fs::write(
        &manifest,
        text.replace("\"version\": 1,", "\"version\": 99,"),
    )
    .unwrap();

    // Cut short, and its hash in the manifest updated: the file itself must be refused.
    let dir = copy("truncated");
    let onnx = std::fs::read(dir.join("policy.onnx")).unwrap();
    let cut = &onnx[..onnx.len() / 2];
    std::fs::write(dir.join("policy.onnx"), cut).unwrap();
    let text = std::fs::read_to_string(dir.join("manifest.json")).unwrap();
    let old = mmrl::policy::digest::sha256_hex(&onnx);
    let new = mmrl::policy::digest::sha256_hex(cut);
    std::fs::write(dir.join("manifest.json"), text.replace(&old, &new)).unwrap();
}

/// `capi/tests/play.c` compiled against the static library, once per run.
fn player() -> PathBuf {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    let dir = DIR.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        compile_player(dir.path());
        dir
    });
    dir.path().join("play")
}

fn compile_player(dir: &Path) {
    let library = runtime_library("a");
    let exe = dir.join("play");
    let out = Command::new("cc")
        .args(["-std=c11", "-O2", "-g", "-Wall", "-Wextra", "-Werror", "-I"])
        .arg(repo("capi/include"))
        .arg(repo("capi/tests/play.c"))
        .arg(&library)
        .args(["-lm", "-lpthread", "-ldl", "-o"])
        .arg(&exe)
        .output()
        .expect("a C compiler (cc)");
    assert!(
        out.status.success(),
        "cc: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_c_program_plays_the_exported_policies_and_every_error_path_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (goal, obstacles, path, bad) = (
        exported("goal"),
        exported("obstacles"),
        exported("path"),
        dir.path().join("bad"),
    );
    bad_bundles(&goal, &bad);
    let player = player();
    let run = |wrapper: &[&str], goals: &str| {
        let mut command = match wrapper.split_first() {
            Some((program, args)) => {
                let mut c = Command::new(program);
                c.args(args).arg(&player);
                c
            }
            None => Command::new(&player),
        };
        command
            .args([&goal, &obstacles, &path, &bad])
            .arg(goals)
            .output()
            .unwrap()
    };
    let out = run(&[], "200");
    let stdout = String::from_utf8_lossy(&out.stdout);
    println!("{stdout}");
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("passed"), "{stdout}");

    if Command::new("valgrind").arg("--version").output().is_err() {
        println!("valgrind is not installed: the memory check is skipped");
        return;
    }
    let valgrind = [
        "valgrind",
        "--error-exitcode=3",
        "--leak-check=full",
        "--errors-for-leak-kinds=definite,indirect",
        "-q",
    ];
    let out = run(&valgrind, "3");
    assert!(
        out.status.success(),
        "valgrind: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    println!("valgrind: no error, no leak");
}

#[test]
fn the_c_library_walks_the_root_path_mmrl_play_walks() {
    let goals = [[3.0f32, 4.0], [-5.0, 2.0], [6.0, -6.0], [0.0, 0.0]];
    let played = played_roots(&goals.map(glam::Vec2::from_array), 3);
    let bundle = exported("goal");
    let (frame, root, heading) = episode_start(&bundle, 3);
    let mut args = vec![
        "--roots".to_string(),
        bundle.display().to_string(),
        frame.to_string(),
    ];
    args.extend([root.x, root.z, heading, 30.0].map(|v| format!("{v:.9}")));
    args.extend(goals.iter().flatten().map(|v| v.to_string()));
    let out = Command::new(player()).args(&args).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let walked: Vec<[f32; 2]> = text
        .lines()
        .map(|l| {
            let mut v = l.split(' ').map(|n| n.parse::<f32>().unwrap());
            [v.next().unwrap(), v.next().unwrap()]
        })
        .collect();
    assert_eq!(walked.len(), played.len());
    let worst = walked
        .iter()
        .zip(&played)
        .map(|(c, p)| ((c[0] - p.x).powi(2) + (c[1] - p.z).powi(2)).sqrt())
        .fold(0f32, f32::max);
    println!("30 s, 4 goals: the C library within {worst:e} m of mmrl play's root");
    assert!(worst < 1e-3, "{worst} m apart");
}

#[test]
fn an_engine_running_policy_onnx_itself_walks_where_the_library_does() {
    let has = Command::new("python3")
        .args(["-c", "import onnxruntime"])
        .output();
    if !has.is_ok_and(|o| o.status.success()) {
        println!("ONNX Runtime is not installed (pip install onnxruntime): check skipped");
        return;
    }
    let out = Command::new("python3")
        .arg(repo("scripts/onnx_loop.py"))
        .arg(runtime_library("so"))
        .arg(exported("goal"))
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{report}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    println!("observe -> ONNX Runtime -> step_with_action against mmrl_step: {report}");
    let v: serde_json::Value = serde_json::from_str(&report).unwrap();
    assert_eq!(v["reached"], serde_json::json!([4, 4]), "{report}");
    // ONNX Runtime's actions differ from the library's by ~1e-6, which can tip a search.
    assert!(v["max_apart_m"].as_f64().unwrap() < 0.1, "{report}");
}

/// `capi/bindings/csharp/`: Mmrl.cs and its test program compiled with mono's `mcs`, run
/// with `mono` against the shared library (copied beside the program, where a Unity
/// project's plugin would sit).
#[test]
fn a_csharp_program_walks_to_a_goal_through_the_binding_and_its_errors_are_exceptions() {
    for tool in ["mcs", "mono"] {
        if Command::new(tool).arg("--version").output().is_err() {
            println!("{tool} is not installed (apt-get install mono-mcs): the C# check is skipped");
            return;
        }
    }
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(runtime_library("so"), dir.path().join("libmmrl_runtime.so")).unwrap();
    let exe = dir.path().join("WalkToGoal.exe");
    let out = Command::new("mcs")
        .args(["-warn:4", "-warnaserror"])
        .arg(format!("-out:{}", exe.display()))
        .arg(repo("capi/bindings/csharp/Mmrl.cs"))
        .arg(repo("capi/bindings/csharp/WalkToGoal.cs"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "mcs: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let out = Command::new("mono")
        .arg(&exe)
        .arg(exported("goal"))
        .arg("20")
        .output()
        .unwrap();
    let line = String::from_utf8_lossy(&out.stdout);
    println!("C#: {line}");
    assert!(
        out.status.success(),
        "{line}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_str(line.trim()).unwrap();
    assert_eq!(v["reached"], true, "{line}");
    assert!(v["distance_m"].as_f64().unwrap() < 0.5, "{line}");
    assert!(v["time_s"].as_f64().unwrap() < 20.0, "{line}");
    assert!(v["joints"].as_u64().unwrap() > 0, "{line}");
    assert!(v["pose_reads"].as_u64().unwrap() > 0, "{line}");
    assert_eq!(v["joints_finite"], true, "{line}");
    assert_eq!(v["quaternions_unit"], true, "{line}");
    assert_eq!(v["struct_layout_ok"], true, "{line}");
    assert_eq!(v["rest_of_api_ok"], true, "{line}");
    for error in ["error_bad_bundle", "error_nan_goal", "error_negative_dt"] {
        assert!(!v[error].as_str().unwrap().is_empty(), "{error}: {line}");
    }
    assert!(
        v["error_nan_goal"].as_str().unwrap().contains("finite"),
        "{line}"
    );
    assert_eq!(v["errors_ok"], true, "{line}");
}

#[test]
fn the_runtime_links_neither_the_trainer_nor_the_server() {
    let tree = cargo(&[
        "tree",
        "-p",
        "mmrl-runtime",
        "-e",
        "normal",
        "--prefix",
        "none",
    ]);
    for crate_name in ["burn", "axum", "tokio", "clap"] {
        assert!(
            !tree
                .lines()
                .any(|l| l.starts_with(&format!("{crate_name} "))
                    || l.starts_with(&format!("{crate_name}-"))),
            "the runtime depends on {crate_name}:\n{tree}"
        );
    }
    assert!(tree.contains("kiddo") && tree.contains("glam"), "{tree}");
}

#[test]
fn the_shipped_library_exports_every_function_of_the_header_and_no_other() {
    let header = std::fs::read_to_string(repo("capi/include/mmrl.h")).unwrap();
    let mut declared: Vec<&str> = header
        .split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .filter(|w| w.starts_with("mmrl_"))
        .collect();
    declared.sort();
    declared.dedup();
    let library = built_library("dist", "so");
    let out = Command::new("nm")
        .args(["-D", "--defined-only"])
        .arg(&library)
        .output()
        .expect("nm (binutils)");
    let symbols = String::from_utf8_lossy(&out.stdout);
    let mut exported: Vec<&str> = symbols
        .lines()
        .filter_map(|l| l.split_whitespace().last())
        .filter(|s| s.starts_with("mmrl_"))
        .collect();
    exported.sort();
    assert_eq!(exported, declared, "the .so against the header");
    let size = std::fs::metadata(&library).unwrap().len();
    println!(
        "--profile dist: {} functions, {:.2} MB",
        exported.len(),
        size as f64 / 1e6
    );
    assert!(size < 4_000_000, "the stripped library is {size} bytes");
}

/// The layers import downward: the bundle (`export`), the exported policy's types (`policy`)
/// and the configuration (`config`) use nothing of the trainer (`rl`), which builds on them.
#[test]
fn the_bundle_and_its_types_import_nothing_of_the_trainer() {
    for dir in ["src/export", "src/policy", "src/config"] {
        for entry in std::fs::read_dir(repo(dir)).unwrap() {
            let path = entry.unwrap().path();
            let text = std::fs::read_to_string(&path).unwrap();
            for (k, line) in text.lines().enumerate() {
                let code = line.split("//").next().unwrap();
                assert!(
                    !code.contains("crate::rl") && !code.contains("mmrl::rl"),
                    "{}:{}: {line}",
                    path.display(),
                    k + 1
                );
            }
        }
    }
}
