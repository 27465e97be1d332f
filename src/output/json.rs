//! The recording as JSON, for other tools: the [`Recording`] fields as they are named there
//! (vectors as `[x, y, z]`, ground points as `[x, z]`, quaternions as `[x, y, z, w]`).

use crate::tasks::recording::Recording;

/// One compact JSON object.
pub fn to_json(rec: &Recording) -> String {
    serde_json::to_string(rec).expect("a recording serializes")
}
