//! `cargo +nightly fuzz run checkpoint`: see tests/fuzz_harness/mod.rs for what one input does.
#![no_main]

#[path = "../../tests/fuzz_harness/mod.rs"]
mod fuzz_harness;

use std::sync::OnceLock;

static FIXTURE: OnceLock<fuzz_harness::CheckpointFixture> = OnceLock::new();

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    FIXTURE
        .get_or_init(fuzz_harness::CheckpointFixture::new)
        .run(data)
});
