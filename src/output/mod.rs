//! Files that show a [`Recording`], chosen by extension: `.bvh` (the motion on the database's
//! skeleton), `.glb` (the same with a skinned body, as glTF), `.json` (the recording itself,
//! for other tools), `.html` (a self-contained 3-D viewer), `.png` (a top-down plot). Also the learning-curve plot of a training run.
//!
//! Every file is written to a temporary name beside it and renamed into place, so a failed
//! write never leaves a half file, nor destroys the one that was there. Errors are one line
//! that names the file.
//!
//! ```no_run
//! # fn demo(recording: &mmrl::tasks::recording::Recording) {
//! mmrl::output::write(recording, "walk.html".as_ref()).unwrap();
//! # }
//! ```

pub mod body;
pub mod bvh;
pub mod capsule;
pub mod gltf;
pub mod html;
pub mod json;
pub mod png;
pub mod three;

use crate::tasks::recording::Recording;
use std::path::{Path, PathBuf};

/// A file that could not be written (or read, for plots): `FILE: message`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: {message}", file.display())]
pub struct OutputError {
    pub file: PathBuf,
    pub message: String,
}

impl OutputError {
    pub fn new(file: &Path, message: impl Into<String>) -> Self {
        Self {
            file: file.to_path_buf(),
            message: message.into(),
        }
    }
}

/// The kinds of file a recording can be written as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Bvh,
    Glb,
    Json,
    Html,
    Png,
}

impl Format {
    /// The format named by `path`'s extension (any case).
    pub fn from_path(path: &Path) -> Result<Format, OutputError> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("bvh") => Ok(Format::Bvh),
            Some("glb") => Ok(Format::Glb),
            Some("json") => Ok(Format::Json),
            Some("html" | "htm") => Ok(Format::Html),
            Some("png") => Ok(Format::Png),
            _ => Err(OutputError::new(
                path,
                "unknown output type: the name must end in .bvh, .glb, .json, .html or .png",
            )),
        }
    }
}

/// Checks, before any work is done, that `path` names a known format in a folder that exists,
/// and is not itself a folder.
pub fn check_output(path: &Path) -> Result<Format, OutputError> {
    let format = Format::from_path(path)?;
    if path.is_dir() {
        return Err(OutputError::new(path, "cannot write: it is a folder"));
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(OutputError::new(
            path,
            format!("cannot write: folder {} does not exist", dir.display()),
        ));
    }
    Ok(format)
}

/// Writes `recording` as the format `path`'s extension names.
pub fn write(recording: &Recording, path: &Path) -> Result<(), OutputError> {
    match Format::from_path(path)? {
        Format::Bvh => bvh::write(recording, path),
        Format::Glb => {
            let bytes = gltf::to_glb(recording).map_err(|e| OutputError::new(path, e))?;
            write_atomic(path, &bytes)
        }
        Format::Json => write_atomic(path, json::to_json(recording).as_bytes()),
        Format::Html => write_atomic(path, html::to_html(recording).as_bytes()),
        Format::Png => write_atomic(path, &png::plot_path(recording).encode()),
    }
}

/// Writes `bytes` to a temporary file beside `path`, flushes it to disk and renames it onto
/// `path`: readers see the old file or the whole new one, never a part.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    crate::atomic_file::write(path, bytes)
        .map_err(|e| OutputError::new(path, format!("cannot write: {e}")))
}
