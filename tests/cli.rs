//! The `mmrl` binary: exit codes and one-line errors that name what is wrong.

mod common;

use std::process::Command;

fn mmrl(args: &[&str]) -> (i32, String, String) {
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
    assert_eq!(v["queries"], 200);
}
