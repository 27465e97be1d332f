//! The unit of the jump penalty: how far a jump typically moves the pose in a database.
//!
//! A jump's size is the squared distance between the normalized pose features of the frame
//! left and the frame jumped to ([`crate::motion::matching::StepReport::pose_jump`]).
//! Normalization gives every database's features the same spread, but not its jumps: where
//! few clips cover many styles (Bandai's), the nearest other pose to most frames is far, and
//! every jump a controller makes there is longer than on a dense database. Measured against
//! the database's own typical jump, one penalty weight fits every database.

use crate::motion::database::Database;
use crate::motion::features::pose_distance;

/// [`typical_pose_jump`] of the embedded synthetic database (default `[motion]`): the
/// configs' jump penalties were tuned on it, so there a jump counts as itself.
pub const EMBEDDED_TYPICAL_POSE_JUMP: f32 = 0.029903626;

/// How many frames, spread evenly through the searchable ones, the typical jump is measured
/// from.
const SAMPLES: usize = 256;

/// The mean, over [`SAMPLES`] frames spread through the searchable ones, of the squared
/// distance from a frame's pose features to the nearest searchable pose more than a second
/// away from it in its own clip (or in another clip): the smallest jump that leaves where
/// the character is.
pub fn typical_pose_jump(db: &Database) -> f32 {
    let searchable = &db.searchable;
    if searchable.is_empty() {
        return 0.0;
    }
    let apart = db.fps.round() as usize;
    let stride = (searchable.len() / SAMPLES).max(1);
    let mut sum = 0f64;
    let mut count = 0usize;
    for &from in searchable.iter().step_by(stride) {
        let from = from as usize;
        let mut nearest = f32::INFINITY;
        for &to in searchable {
            let to = to as usize;
            if db.clip_of[to] == db.clip_of[from] && to.abs_diff(from) <= apart {
                continue;
            }
            nearest = nearest.min(pose_distance(&db.features[from], &db.features[to]));
        }
        if nearest.is_finite() {
            sum += nearest as f64;
            count += 1;
        }
    }
    if count == 0 {
        0.0
    } else {
        (sum / count as f64) as f32
    }
}

/// What one unit of a jump on `db` counts in the configs' unit (the embedded database's
/// typical jump over this one's): 1 on the embedded database, about 0.2 on Bandai's.
pub fn pose_jump_unit(typical: f32) -> f32 {
    if typical > 0.0 {
        EMBEDDED_TYPICAL_POSE_JUMP / typical
    } else {
        1.0
    }
}
