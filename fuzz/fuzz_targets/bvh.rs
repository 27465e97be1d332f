//! `cargo +nightly fuzz run bvh`: see tests/fuzz_harness/mod.rs for what one input does.
#![no_main]

#[path = "../../tests/fuzz_harness/mod.rs"]
mod fuzz_harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| fuzz_harness::bvh(data));
