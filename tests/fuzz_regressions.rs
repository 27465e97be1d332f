//! Replays every input kept in `tests/data/fuzz/<target>/` through what its fuzz target does
//! (`tests/fuzz_harness/`): 30 inputs drawn from each fuzzer's corpus after 1M runs
//! (`corpus-*`), and every crash a fuzzer finds, once fixed (none so far).

mod fuzz_harness;

use std::path::{Path, PathBuf};

/// The files under `dir` (recursively, hidden ones aside), in name order, with their bytes.
fn files_under(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut found = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display())) {
            let path = entry.unwrap().path();
            let hidden = path
                .file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with('.'));
            if path.is_dir() {
                stack.push(path);
            } else if !hidden {
                found.push(path);
            }
        }
    }
    found.sort();
    found
        .into_iter()
        .map(|p| {
            let data = std::fs::read(&p).unwrap();
            (p, data)
        })
        .collect()
}

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// Runs `one` on each input, naming the one that fails; returns how many ran.
fn replay(inputs: &[(PathBuf, Vec<u8>)], one: impl Fn(&[u8])) -> usize {
    for (path, data) in inputs {
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| one(data)));
        assert!(result.is_ok(), "{} fails again", path.display());
    }
    inputs.len()
}

#[test]
fn bvh_inputs_kept_from_fuzzing_and_the_test_files_parse_or_fail_cleanly() {
    let mut inputs = files_under(&repo("tests/data/fuzz/bvh"));
    inputs.extend(files_under(&repo("tests/data/bvh")));
    assert!(replay(&inputs, fuzz_harness::bvh) >= 20);
}

#[test]
fn config_inputs_kept_from_fuzzing_and_the_shipped_configs_load_or_fail_cleanly() {
    let mut inputs = files_under(&repo("tests/data/fuzz/config"));
    inputs.extend(files_under(&repo("configs")));
    assert!(replay(&inputs, fuzz_harness::config) >= 2);
}

#[test]
fn checkpoint_inputs_kept_from_fuzzing_and_damaged_files_load_or_fail_cleanly() {
    let fixture = fuzz_harness::CheckpointFixture::new();
    let mut inputs = files_under(&repo("tests/data/fuzz/checkpoint"));
    // Every file of the fixture emptied, cut in half, and with one byte flipped.
    for (i, name) in fuzz_harness::CHECKPOINT_FILES.iter().enumerate() {
        let original = std::fs::read(fixture.run.join(name)).unwrap();
        let mut flipped = original.clone();
        let middle = flipped.len() / 2;
        flipped[middle] ^= 0x5a;
        for contents in [&[][..], &original[..original.len() / 2], &flipped] {
            let mut data = vec![i as u8];
            data.extend_from_slice(contents);
            inputs.push((PathBuf::from(format!("{name} damaged")), data));
        }
    }
    assert!(replay(&inputs, |data| fixture.run(data)) >= 15);
}
