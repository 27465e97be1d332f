//! Foot motion between plants: heel rise at the end of stance, swing arc to the next plant.
//!
//! The sliding meter counts an ankle's horizontal motion while it is within
//! [`CONTACT_HEIGHT_M`] of the floor, and a planted ankle should not move at all. So the ankle
//! only moves horizontally once it is clear of that band: at the end of stance the heel first
//! rises straight up (the toes slip back a little), then the foot rolls over its planted toes;
//! in swing it travels between two vertical moves, lift and set-down.

use super::footsteps::Contact;
use super::gait::Gait;
use super::math::{forward, smoothstep, wrap_angle, yaw};
use super::skeleton::{TOE_DOWN, TOE_FORWARD};
use super::trajectory::Trajectory;
use crate::motion::sliding::CONTACT_HEIGHT_M;
use glam::{Quat, Vec3};
use std::f32::consts::PI;

/// Ankle height above its planted level at which horizontal motion may start.
const CLEAR: f32 = CONTACT_HEIGHT_M + 0.005;
/// Swing height profile `sin(pi s^GAMMA)^SHARPNESS`: peaks early (s = 0.31), as the knee
/// flexes, and drops briskly into touch-down rather than hovering over the landing spot.
const GAMMA: f32 = 0.6;
const SHARPNESS: f32 = 0.7;
/// The least swing height, for small adjusting steps.
const MIN_CLEARANCE: f32 = 0.06;
/// The least horizontal distance of a swinging ankle from the planted one: in turns the
/// straight way to the next plant can pass through the other leg, so the swing bows out.
const PASSING_GAP: f32 = 0.14;

/// Where a foot is and how it is turned at one moment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootPose {
    pub ankle: Vec3,
    /// Heading of the foot (rad) and its pitch (rad, positive = toes down).
    pub yaw: f32,
    pub pitch: f32,
    /// Toe joint bend (rad, negative = toes up relative to the foot).
    pub toe: f32,
}

impl FootPose {
    pub fn rotation(&self) -> Quat {
        yaw(self.yaw) * Quat::from_rotation_x(self.pitch)
    }
}

/// The toe joint relative to the ankle, in the foot's own frame, pitched by `pitch`.
fn toe_offset(pitch: f32) -> Vec3 {
    Quat::from_rotation_x(pitch) * Vec3::new(0.0, -TOE_DOWN, TOE_FORWARD)
}

/// Pitch at which the ankle, rising straight up with the toes on the floor, is `CLEAR` up:
/// solves `TOE_DOWN cos p + TOE_FORWARD sin p = TOE_DOWN + CLEAR`.
fn clear_pitch() -> f32 {
    let r = TOE_DOWN.hypot(TOE_FORWARD);
    ((TOE_DOWN + CLEAR) / r).asin() - TOE_DOWN.atan2(TOE_FORWARD)
}

/// Ankle of a foot planted at `c`, its heel risen by `pitch`.
fn rolled_ankle(c: &Contact, pitch: f32) -> Vec3 {
    let p1 = clear_pitch();
    let lift = |p: f32| -toe_offset(p).y - TOE_DOWN;
    if pitch <= p1 {
        return c.ankle + Vec3::Y * lift(pitch);
    }
    // Past `p1` the toes stay where they are and the ankle turns about them.
    let turn = yaw(c.yaw);
    let toes = c.ankle + Vec3::Y * lift(p1) + turn * toe_offset(p1);
    toes - turn * toe_offset(pitch)
}

fn stance(c: &Contact, t: f32) -> FootPose {
    let r = if t > c.roll_start {
        ((t - c.roll_start) / (c.off - c.roll_start)).clamp(0.0, 1.0)
    } else {
        0.0
    };
    // Heel rise accelerates into lift-off.
    let pitch = c.roll * r * r;
    FootPose {
        ankle: rolled_ankle(c, pitch),
        yaw: c.yaw,
        pitch,
        toe: -pitch,
    }
}

fn hump(s: f32) -> f32 {
    (PI * s.powf(GAMMA)).sin().max(0.0).powf(SHARPNESS)
}

/// Where `hump` first and last equals `h` (in (0, 1)).
fn hump_crossings(h: f32) -> (f32, f32) {
    let a = h.powf(1.0 / SHARPNESS).asin() / PI;
    (a.powf(1.0 / GAMMA), (1.0 - a).powf(1.0 / GAMMA))
}

/// Ground-frame progress of the swing foot, 0 to 1 over `x` in [0, 1]: `1 - (1-x)^1.5 (1 +
/// 1.5x)`. Still at both ends, but it brakes late and hard, as a leg retracting into
/// touch-down; an even ease would reach the landing spot early and wait there far ahead of
/// the body, out of the leg's reach.
fn travel(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    1.0 - (1.0 - x).powf(1.5) * (1.0 + 1.5 * x)
}

/// Sideways offset bowing a swing from `a` to `b` (horizontal) around the planted ankle
/// `p`, at most, where it passes closest, what it lacks of `PASSING_GAP`; zero at both ends.
fn bow(a: Vec3, b: Vec3, p: Vec3, u: f32) -> Vec3 {
    let ab = b - a;
    let along = if ab.length_squared() > 1e-8 {
        ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0)
    } else {
        0.5
    };
    let away = a + ab * along - p;
    let lack = PASSING_GAP - away.length();
    if lack <= 0.0 {
        return Vec3::ZERO;
    }
    // Straight through the planted ankle: go round on the swinging foot's own side.
    let side = away
        .try_normalize()
        .unwrap_or(Vec3::new(ab.z, 0.0, -ab.x).normalize_or_zero());
    side * lack * (PI * u).sin() / (PI * along).sin().max(0.5)
}

/// The swing of a foot from contact `from` to `to` at time `t`, passing the other foot
/// planted at `other`; `dt` is the frame time.
#[allow(clippy::too_many_arguments)]
fn swing(
    from: &Contact,
    to: &Contact,
    other: Vec3,
    t: f32,
    dt: f32,
    clearance: f32,
    dorsiflex: f32,
) -> FootPose {
    let duration = to.on - from.off;
    let s = ((t - from.off) / duration).clamp(0.0, 1.0);
    let start = rolled_ankle(from, from.roll);
    let lift0 = start.y - to.ankle.y;
    let step = (to.ankle - start).with_y(0.0).length();
    let height = (clearance * smoothstep(0.0, 0.3, step)).max(MIN_CLEARANCE);
    // Horizontal travel only while the swing arc alone keeps the ankle above `CLEAR`. The
    // meter takes a frame step's height at its midpoint, so the last horizontal move must
    // end higher, by half the drop of the frame step that follows it.
    let (rise, _) = hump_crossings(CLEAR / height);
    let mut fall = 1.0;
    let mut level = CLEAR;
    for _ in 0..3 {
        fall = hump_crossings((level / height).min(0.95)).1;
        let drop = hump(fall) - hump((fall + dt / duration).min(1.0));
        level = CLEAR + 0.5 * height * drop;
    }
    let begin = if lift0 >= CLEAR { 0.0 } else { rise };
    let u = travel((s - begin) / (fall - begin));
    let h = lift0 * (1.0 - smoothstep(0.0, 0.5, s)) + height * hump(s);
    let (a, b) = (start.with_y(0.0), to.ankle.with_y(0.0));
    let ground = a.lerp(b, u) + bow(a, b, other.with_y(0.0), u);
    FootPose {
        ankle: ground + Vec3::Y * (to.ankle.y + h),
        yaw: from.yaw + wrap_angle(to.yaw - from.yaw) * u,
        // Toes swing down from push-off, then up before landing flat.
        pitch: from.roll * (1.0 - smoothstep(0.0, 0.35, s))
            - dorsiflex * smoothstep(0.3, 0.7, s) * (1.0 - smoothstep(0.8, 1.0, s)),
        toe: -from.roll * (1.0 - smoothstep(0.0, 0.3, s)),
    }
}

/// Pose of one foot at every trajectory sample, given its contacts and the other foot's.
pub fn track(
    contacts: &[Contact],
    other: &[Contact],
    traj: &Trajectory,
    gait: &Gait,
) -> Vec<FootPose> {
    let mut c = 0;
    (0..traj.len())
        .map(|i| {
            let t = traj.time(i);
            while c + 1 < contacts.len() && contacts[c + 1].on <= t {
                c += 1;
            }
            let now = &contacts[c];
            if t < now.off || c + 1 == contacts.len() {
                return stance(now, t);
            }
            let next = &contacts[c + 1];
            let g = gait.at(traj, now.off);
            let dorsiflex = 0.2 - 0.15 * g.run;
            // The other foot as it stands while this one passes it.
            let passing = 0.5 * (now.off + next.on);
            let k = other.partition_point(|o| o.on <= passing).max(1) - 1;
            swing(
                now,
                next,
                other[k].ankle,
                t,
                traj.dt,
                g.clearance,
                dorsiflex,
            )
        })
        .collect()
}

/// Direction the knee should point for a foot: between the foot's and the pelvis' heading.
pub fn knee_direction(foot: &FootPose, pelvis_heading: f32) -> Vec3 {
    (forward(foot.yaw) + forward(pelvis_heading)).normalize_or(forward(pelvis_heading))
}
