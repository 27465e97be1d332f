//! The clip list: what each clip of the database asks the character to do.
//!
//! Long random wanders give coverage of every speed and turn rate; the scripted clips make
//! sure of the rarer things a controller asks for: standing, turning on the spot, arcs of
//! set radius, sharp turns, starts, stops and walk-run changes.

use super::control::{max_turn, seg, turn_by, Segment, Wander};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A named clip script; `seed` also drives the clip's idle motions.
pub struct ClipSpec {
    pub name: String,
    pub seed: u64,
    pub segments: Vec<Segment>,
}

pub fn all() -> Vec<ClipSpec> {
    let mut clips = vec![
        scripted("idle", 1, vec![seg(20.0, 0.0, 0.0)]),
        scripted("idle_turns", 2, idle_turns()),
    ];
    let wanders = [
        ("walk_wander", 3, 0.5, 1.8, 0.0),
        ("run_wander", 2, 2.5, 4.0, 0.0),
        ("mixed_wander", 3, 0.3, 4.0, 0.12),
    ];
    for (kind, count, min_speed, max_speed, stop_chance) in wanders {
        for n in 1..=count {
            let seed = 100 * clips.len() as u64 + n;
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let wander = Wander {
                seconds: 60.0,
                min_speed,
                max_speed,
                stop_chance,
                straight_chance: 0.25,
            };
            clips.push(scripted(
                &format!("{kind}_{n}"),
                seed,
                wander.segments(&mut rng),
            ));
        }
    }
    clips.extend([
        scripted("walk_arcs_slow", 10, arcs(0.8, &[1.5, 3.0, 6.0])),
        scripted("walk_arcs", 11, arcs(1.4, &[1.5, 3.0, 6.0])),
        scripted("walk_arcs_fast", 12, arcs(1.8, &[1.5, 3.0, 6.0])),
        scripted("run_arcs_slow", 13, arcs(2.6, &[3.0, 6.0, 12.0])),
        scripted("run_arcs", 14, arcs(3.3, &[3.0, 6.0, 12.0])),
        scripted("run_arcs_fast", 15, arcs(4.0, &[3.0, 6.0, 12.0])),
        scripted("walk_sharp_turns", 16, walk_sharp_turns()),
        scripted("run_sharp_turns", 17, run_sharp_turns()),
        scripted("starts_stops", 18, starts_stops()),
        scripted("speed_changes", 19, speed_changes()),
    ]);
    clips
}

fn scripted(name: &str, seed: u64, segments: Vec<Segment>) -> ClipSpec {
    ClipSpec {
        name: name.to_string(),
        seed,
        segments,
    }
}

/// Standing, turning on the spot by 45-180 degrees both ways.
fn idle_turns() -> Vec<Segment> {
    let mut s = vec![seg(2.0, 0.0, 0.0)];
    for (degrees, seconds) in [
        (90.0, 1.5),
        (-90.0, 1.5),
        (180.0, 2.2),
        (-180.0, 2.2),
        (45.0, 1.0),
        (-135.0, 1.8),
    ] {
        s.push(turn_by(degrees, seconds, 0.0));
        s.push(seg(2.0, 0.0, 0.0));
    }
    s
}

/// At speed `v`, arcs of each radius (m; none tighter than `max_turn` allows), left then
/// right, with straight stretches between.
fn arcs(v: f32, radii: &[f32]) -> Vec<Segment> {
    let mut s = vec![seg(2.0, v, 0.0)];
    for &r in radii {
        let turn = (v / r).min(max_turn(v));
        s.extend([
            seg(3.0, v, turn),
            seg(1.0, v, 0.0),
            seg(3.0, v, -turn),
            seg(1.0, v, 0.0),
        ]);
    }
    s
}

/// Walking, slowing into a 90-180 degree turn and walking on.
fn walk_sharp_turns() -> Vec<Segment> {
    let mut s = vec![seg(3.0, 1.3, 0.0)];
    for degrees in [90.0, -90.0, 135.0, -135.0, 180.0, -180.0, 120.0, -60.0] {
        let f32_degrees: f32 = degrees;
        s.push(turn_by(f32_degrees, f32_degrees.abs() / 110.0, 0.7));
        s.push(seg(3.5, 1.3, 0.0));
    }
    s
}

/// Running, slowing hard into a 90 or 180 degree turn and accelerating out of it.
fn run_sharp_turns() -> Vec<Segment> {
    let mut s = vec![seg(3.0, 3.2, 0.0)];
    for degrees in [90.0f32, -90.0, 180.0, -180.0] {
        s.push(seg(0.8, 1.6, 0.0));
        s.push(turn_by(degrees, degrees.abs() / 90.0, 1.4));
        s.push(seg(4.0, 3.2, 0.0));
    }
    s
}

/// From standing to walking or running and back to standing.
fn starts_stops() -> Vec<Segment> {
    let mut s = vec![seg(2.0, 0.0, 0.0)];
    for v in [1.4, 3.5, 0.8, 2.8, 1.8, 4.0, 1.1, 3.0] {
        s.push(seg(4.0, v, 0.0));
        s.push(seg(3.0, 0.0, 0.0));
    }
    s
}

/// Walk-run transitions and accelerations between speeds.
fn speed_changes() -> Vec<Segment> {
    [
        1.0, 3.5, 1.5, 4.0, 0.6, 2.5, 1.8, 3.0, 1.2, 3.8, 2.0, 0.9, 2.7, 1.4, 4.0,
    ]
    .map(|v| seg(4.0, v, 0.0))
    .to_vec()
}
