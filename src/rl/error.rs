//! The one error type of the RL layer. Every message is one line and names the file, key or
//! quantity it is about.

use crate::validate::ConfigError;
use std::path::{Path, PathBuf};

/// Errors from training, checkpoints and inspection.
#[derive(Debug, thiserror::Error)]
pub enum RlError {
    /// A configuration value is out of range; the message names the full key
    /// (e.g. `ppo.gamma must be in (0, 1], got 1.5`).
    #[error("invalid config: {0}")]
    Config(#[from] ConfigError),
    /// Reading or writing a file failed.
    #[error("{}: {message}", path.display())]
    Io { path: PathBuf, message: String },
    /// The folder holds no checkpoint (no `meta.json`, no `checkpoints/latest.txt`).
    #[error("{}: not a checkpoint ({message})", path.display())]
    NotACheckpoint { path: PathBuf, message: String },
    /// A checkpoint file is unreadable, or its contents do not match `meta.json`.
    #[error("{}: {message}", path.display())]
    Checkpoint { path: PathBuf, message: String },
    /// Another training is writing the run folder (it holds `RUN/lock`).
    #[error("{}: {message}", path.display())]
    RunInUse { path: PathBuf, message: String },
    /// A NaN or infinity appeared in an observation, reward, loss or gradient. Training stops;
    /// the checkpoints written before are left untouched. `update` is the 1-based number of the
    /// update that failed.
    #[error("non-finite {what} in update {update}: training stopped, last good checkpoint kept")]
    NonFinite { what: String, update: u64 },
    /// The environments disagree with each other or with the checkpoint.
    #[error("env: {0}")]
    Env(String),
}

impl RlError {
    pub(crate) fn io(path: &Path, err: impl std::fmt::Display) -> Self {
        RlError::Io {
            path: path.to_path_buf(),
            message: one_line(err),
        }
    }

    pub(crate) fn checkpoint(path: &Path, err: impl std::fmt::Display) -> Self {
        RlError::Checkpoint {
            path: path.to_path_buf(),
            message: one_line(err),
        }
    }
}

/// Collapses a multi-line message (burn's record errors list every tensor) onto one line.
pub(crate) fn one_line(err: impl std::fmt::Display) -> String {
    let text = err.to_string();
    let mut out = String::with_capacity(text.len());
    for (i, line) in text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .enumerate()
    {
        if i > 0 {
            out.push_str("; ");
        }
        out.push_str(line);
    }
    out
}
