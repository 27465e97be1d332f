//! Replacing a file atomically: the bytes go to a temporary file beside it, flushed to disk,
//! which is then renamed onto it. Readers see the old file or the whole new one, never a
//! part, and a failed write leaves the old one in place. Used by BVH saves, the output files
//! and the training run's files.
//!
//! ```
//! let path = std::env::temp_dir().join(format!("mmrl-atomic-doc-{}.txt", std::process::id()));
//! mmrl::atomic_file::write(&path, b"new").unwrap();
//! assert_eq!(std::fs::read(&path).unwrap(), b"new");
//! # std::fs::remove_file(&path).unwrap();
//! ```

use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Writes `bytes` to `path` atomically; the error is the operating system's.
pub fn write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    // Tells concurrent writes of one process apart; the pid, those of other processes.
    static WRITES: AtomicUsize = AtomicUsize::new(0);
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a file path"))?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(
        ".{}-{}.tmp",
        std::process::id(),
        WRITES.fetch_add(1, Ordering::Relaxed)
    ));
    let tmp = path.with_file_name(tmp_name);
    let written = std::fs::File::create(&tmp).and_then(|mut f| {
        f.write_all(bytes)?;
        // On disk before the rename, or a crash could leave the new name on empty data.
        f.sync_all()
    });
    let result = written.and_then(|()| std::fs::rename(&tmp, path));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
