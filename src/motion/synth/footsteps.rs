//! Footstep planning: when each foot is planted, and where.
//!
//! A foot touches down when the gait phase crosses its offset and lifts off `duty` of a stride
//! later. It is planted where the root will be at the `bias` point of that stance, beside the
//! path, pointing along the heading there. A step that would move the foot only a little is
//! skipped, so a standing character keeps its feet still and only steps to catch up with a
//! drifting or turning root.

use super::gait::Gait;
use super::math::{left, smoothstep, wrap_angle};
use super::skeleton::{ANKLE_HEIGHT, SIDE_SIGN};
use super::trajectory::Trajectory;
use glam::Vec3;

/// Steps shorter than this, turning less than `SKIP_YAW`, are not taken.
const SKIP_DISTANCE: f32 = 0.04;
const SKIP_YAW: f32 = 0.17;
/// Toes point out a little (rad).
const TOE_OUT: f32 = 0.08;

/// One planted interval of one foot.
#[derive(Debug, Clone, Copy)]
pub struct Contact {
    /// Touch-down and lift-off times (s).
    pub on: f32,
    pub off: f32,
    /// Planted ankle position and foot heading.
    pub ankle: Vec3,
    pub yaw: f32,
    /// Heel rise at lift-off (rad; 0 if the foot stays) and the time it starts.
    pub roll: f32,
    pub roll_start: f32,
}

/// Contacts of foot `side` (0 left, 1 right) covering the whole trajectory and a step beyond.
pub fn plan(traj: &Trajectory, gait: &Gait, side: usize) -> Vec<Contact> {
    let offset = 0.5 * side as f32;
    let first = (gait.phase[0] - offset).floor() as i64;
    let last = (gait.phase[gait.phase.len() - 1] - offset).floor() as i64 + 1;
    let mut contacts: Vec<Contact> = Vec::new();
    for k in first..=last {
        let on = gait.time_of_phase(traj, k as f32 + offset);
        let g = gait.at(traj, on);
        let off = gait.lift_off(traj, k as f32 + offset);
        let planted = on + g.bias * (off - on);
        let (root, heading) = traj.at(planted);
        let p = gait.at(traj, planted);
        let i = traj.index(planted);
        // In a turn the body leans in (sideways acceleration over g): feet land towards the
        // outside of the curve.
        let outward = (-0.3 * traj.speed[i] * traj.turn[i] / 9.81).clamp(-0.08, 0.08);
        let lateral = SIDE_SIGN[side] * p.width + outward;
        let ankle = root + left(heading) * lateral + Vec3::Y * ANKLE_HEIGHT;
        let yaw = heading + SIDE_SIGN[side] * TOE_OUT;
        if let Some(prev) = contacts.last_mut() {
            let moved = (ankle - prev.ankle).length();
            if moved < SKIP_DISTANCE && wrap_angle(yaw - prev.yaw).abs() < SKIP_YAW {
                prev.off = off;
                continue;
            }
        }
        contacts.push(Contact {
            on,
            off,
            ankle,
            yaw,
            roll: 0.0,
            roll_start: off,
        });
    }
    // The heel rises only before a real step, more for a longer one, over a normal stance's
    // last part (not a long standing one's).
    for c in 0..contacts.len() - 1 {
        let step = (contacts[c + 1].ankle - contacts[c].ankle).length();
        let g = gait.at(traj, contacts[c].off);
        let stance = g.duty / g.freq;
        contacts[c].roll = g.roll * smoothstep(0.1, 0.5, step);
        contacts[c].roll_start = (contacts[c].off - g.roll_frac * stance).max(contacts[c].on);
    }
    contacts
}
