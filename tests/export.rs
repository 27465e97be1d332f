//! `mmrl export`: both shipped policies export, and two independent ONNX runtimes (tract
//! here, ONNX Runtime through `scripts/check_onnx.py`) give the actions `mmrl eval` plays on
//! the bundle's 1,000 golden observations.

mod common;

use common::{exported, mmrl};
use mmrl::export::golden::read_golden;
use std::path::Path;
use std::process::Command;
use tract_onnx::prelude::*;

/// Runs policy.onnx on every golden observation with tract: the largest difference from the
/// golden actions outside near-ties, and the near-ties.
fn tract_error(bundle: &Path) -> (f32, usize) {
    let golden = read_golden(&std::fs::read(bundle.join("golden.safetensors")).unwrap()).unwrap();
    let (n, size) = (golden.len(), golden.observation_size);
    let model = tract_onnx::onnx()
        .model_for_path(bundle.join("policy.onnx"))
        .unwrap()
        .with_input_fact(0, f32::fact([n, size]).into())
        .unwrap()
        .into_optimized()
        .unwrap()
        .into_runnable()
        .unwrap();
    let input =
        tract_ndarray::Array2::from_shape_vec((n, size), golden.observations.clone()).unwrap();
    let out = model.run(tvec!(Tensor::from(input).into_tvalue())).unwrap();
    let actions = out[0].to_plain_array_view::<f32>().unwrap();
    let actions = actions.as_slice().unwrap();
    let a = golden.action_size;
    let mut worst = 0f32;
    for i in (0..n).filter(|&i| !golden.near_tie[i]) {
        let (_, want) = golden.pair(i);
        for (got, want) in actions[i * a..(i + 1) * a].iter().zip(want) {
            worst = worst.max((got - want).abs());
        }
    }
    (worst, golden.near_tie.iter().filter(|&&t| t).count())
}

#[test]
fn tract_plays_the_golden_actions_of_every_shipped_policy() {
    for name in ["goal", "obstacles", "path"] {
        let (worst, ties) = tract_error(&exported(name));
        println!("{name}: tract within {worst:e} of mmrl on 1,000 golden pairs ({ties} near-ties left out)");
        assert!(worst <= 1e-5, "{name}: {worst}");
        assert!(ties <= 20, "{name}: {ties} near-ties");
    }
}

#[test]
fn onnx_runtime_plays_the_golden_actions_of_every_shipped_policy() {
    let has = Command::new("python3")
        .args(["-c", "import onnx, onnxruntime"])
        .output();
    if !has.is_ok_and(|o| o.status.success()) {
        println!("ONNX Runtime is not installed (pip install onnx onnxruntime): check skipped");
        return;
    }
    for name in ["goal", "obstacles", "path"] {
        let script = format!("{}/scripts/check_onnx.py", env!("CARGO_MANIFEST_DIR"));
        let out = Command::new("python3")
            .arg(script)
            .arg(exported(name))
            .output()
            .unwrap();
        let report = String::from_utf8_lossy(&out.stdout);
        println!("{name}: {report}");
        assert!(
            out.status.success(),
            "{report}{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_str(&report).unwrap();
        assert_eq!(v["opset"], 15);
        assert_eq!(v["inputs"], serde_json::json!(["obs"]));
        assert_eq!(v["outputs"], serde_json::json!(["action"]));
        assert_eq!(v["unused_initializers"], serde_json::json!([]));
        assert!(v["max_error"].as_f64().unwrap() <= 1e-5, "{report}");
    }
}

#[test]
fn the_manifest_describes_the_bundle_and_its_files() {
    let dir = exported("obstacles");
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["format"], "mmrl-bundle");
    assert_eq!(manifest["units"], "m");
    assert_eq!(manifest["quaternion_order"], "x, y, z, w");
    assert_eq!(manifest["observation"]["size"], 2 * 16 * 16 + 17);
    assert_eq!(manifest["action"]["size"], 12);
    assert_eq!(manifest["golden_pairs"], 1000);
    for name in [
        "policy.onnx",
        "motion.safetensors",
        "config.toml",
        "golden.safetensors",
    ] {
        let bytes = std::fs::read(dir.join(name)).unwrap();
        assert_eq!(
            manifest["files"][name],
            mmrl::policy::digest::sha256_hex(&bytes),
            "{name}"
        );
    }
}

#[test]
fn export_replaces_only_a_bundle_and_refuses_what_has_no_character() {
    let dir = tempfile::tempdir().unwrap();
    let checkpoint = format!("{}/checkpoints/pretrained/goal", env!("CARGO_MANIFEST_DIR"));
    let export = |out: &Path| {
        mmrl(&[
            "export",
            "--checkpoint",
            &checkpoint,
            "--out",
            out.to_str().unwrap(),
            "--golden",
            "5",
        ])
    };
    // A folder with other files is not overwritten.
    let other = dir.path().join("notes");
    std::fs::create_dir(&other).unwrap();
    std::fs::write(other.join("keep.txt"), "mine").unwrap();
    let (code, _, err) = export(&other);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("not a bundle") && err.trim().lines().count() == 1,
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(other.join("keep.txt")).unwrap(),
        "mine"
    );
    // A bundle is replaced, and nothing of the write is left beside it.
    let out = dir.path().join("bundle");
    for _ in 0..2 {
        let (code, _, err) = export(&out);
        assert_eq!(code, 0, "{err}");
    }
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left.len(), 2, "{left:?}");
    // A checkpoint that is not one.
    let new = dir.path().join("new");
    let (code, _, err) = mmrl(&[
        "export",
        "--checkpoint",
        dir.path().to_str().unwrap(),
        "--out",
        new.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!new.exists());
}
