//! Steering scripts: what speed and turn rate the character is asked for, and when.
//!
//! A script is a list of segments with constant targets, like a gamepad held still for a
//! while; the trajectory's springs turn the steps into smooth motion. Wandering scripts draw
//! the segments at random (deterministically) to cover every speed and turn rate.

use super::math::lerp;
use rand::Rng;

/// Targets held for `seconds`: ground speed (m/s) and turn rate (rad/s, positive = left).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub seconds: f32,
    pub speed: f32,
    pub turn: f32,
}

pub fn seg(seconds: f32, speed: f32, turn: f32) -> Segment {
    Segment {
        seconds,
        speed,
        turn,
    }
}

/// A turn by `degrees` (positive = left) over `seconds` at `speed`.
pub fn turn_by(degrees: f32, seconds: f32, speed: f32) -> Segment {
    seg(seconds, speed, degrees.to_radians() / seconds)
}

/// The fastest turn asked for at speed `v` (rad/s): in place up to 1.5 rad/s, sideways
/// acceleration up to 3 m/s² when moving, never tighter than 2.5 rad/s.
pub fn max_turn(v: f32) -> f32 {
    let tight = lerp(1.5, 2.5, (v / 0.8).clamp(0.0, 1.0));
    tight.min(3.0 / v.max(1e-3))
}

/// What a random wander draws from.
pub struct Wander {
    pub seconds: f32,
    pub min_speed: f32,
    pub max_speed: f32,
    /// Chance that a segment is a stop (standing for a moment).
    pub stop_chance: f32,
    /// Chance that a segment goes straight.
    pub straight_chance: f32,
}

impl Wander {
    /// Random segments of 1-4 s filling `seconds`: uniform speeds, uniform turn rates up to
    /// the limit for the speed.
    pub fn segments(&self, rng: &mut impl Rng) -> Vec<Segment> {
        let mut out = Vec::new();
        let mut total = 0.0;
        while total < self.seconds {
            let seconds = rng.random_range(1.0..4.0f32).min(self.seconds - total);
            let speed = if rng.random::<f32>() < self.stop_chance {
                0.0
            } else {
                rng.random_range(self.min_speed..=self.max_speed)
            };
            let turn = if rng.random::<f32>() < self.straight_chance {
                0.0
            } else {
                rng.random_range(-1.0..=1.0f32) * max_turn(speed)
            };
            out.push(seg(seconds, speed, turn));
            total += seconds;
        }
        out
    }
}

/// Total length of a script (s).
pub fn duration(segments: &[Segment]) -> f32 {
    segments.iter().map(|s| s.seconds).sum()
}

/// The segment in force at time `t` (s from the script's start); the first before the start,
/// the last after the end.
pub fn at(segments: &[Segment], t: f32) -> Segment {
    let mut end = 0.0;
    for s in segments {
        end += s.seconds;
        if t < end {
            return *s;
        }
    }
    segments[segments.len() - 1]
}
