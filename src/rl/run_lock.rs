//! One training per run folder: `RUN/lock`, an operating-system file lock held while a
//! training writes the folder. A second training of the same folder refuses at once; the lock
//! goes with the process, so a run that was killed can be resumed straight away.
//!
//! ```
//! let dir = std::env::temp_dir().join(format!("mmrl-lock-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let held = mmrl::rl::run_lock::RunLock::acquire(&dir).unwrap();
//! assert!(mmrl::rl::run_lock::RunLock::acquire(&dir).is_err());
//! drop(held);
//! assert!(mmrl::rl::run_lock::RunLock::acquire(&dir).is_ok());
//! ```

use super::error::RlError;
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::Path;

/// The lock file's name inside the run folder.
pub const LOCK_FILE: &str = "lock";

/// Holds a run folder's lock until dropped.
#[derive(Debug)]
pub struct RunLock {
    _file: File,
}

impl RunLock {
    /// Takes `dir/lock`, or fails naming the process that holds it.
    pub fn acquire(dir: &Path) -> Result<RunLock, RlError> {
        let path = dir.join(LOCK_FILE);
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(|e| RlError::io(&path, e))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                let holder = holder.trim();
                let who = if holder.is_empty() {
                    "another mmrl training".to_string()
                } else {
                    format!("another mmrl training (process {holder})")
                };
                return Err(RlError::RunInUse {
                    path: dir.to_path_buf(),
                    message: format!(
                        "{who} is writing this run folder; wait for it or pick another"
                    ),
                });
            }
            Err(TryLockError::Error(e)) => return Err(RlError::io(&path, e)),
        }
        let pid = std::process::id().to_string();
        file.set_len(0)
            .and_then(|_| file.seek(SeekFrom::Start(0)))
            .and_then(|_| file.write_all(pid.as_bytes()))
            .map_err(|e| RlError::io(&path, e))?;
        Ok(RunLock { _file: file })
    }
}
