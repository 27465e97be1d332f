//! The hand-made controllers of the path task, the learned policy's rivals (and teachers):
//! the query written straight from the path, as the path-following work of the authors of
//! the original method does, with or without their corner revision, and the game-style
//! springs chasing a point ahead.

use super::PathEnv;
use crate::motion::features::{POSE_DIM, TRAJECTORY_DIM};
use crate::tasks::obstacles::ground;
use crate::tasks::scripted::query::set_future;
use crate::tasks::scripted::{trajectory_towards, PathQuery, ScriptedConfig};
use glam::{Vec2, Vec3};

/// The springs chase the path's point this many seconds of the target speed ahead of the
/// character's projection (at least [`CHASE_MIN_M`]).
pub const CHASE_AHEAD_S: f32 = 0.5;
const CHASE_MIN_M: f32 = 0.5;
/// The controllers look the path up at its nearest point up to this far (m) past the task's
/// projection, as the authors' code searches a window ahead of the last nearest point.
pub const LOOKUP_WINDOW_M: f32 = 3.0;
/// The corner revision acts where the path turns by more than this between the query's
/// first and last points, as in the authors' code.
const REVISED_TURN_DEG: f32 = 90.0;

/// Writes the query (12 normalized numbers into `out`) that `kind` asks for on `env`'s path.
pub fn path_query(env: &PathEnv, kind: PathQuery, scripted: &ScriptedConfig, out: &mut [f32]) {
    match kind {
        PathQuery::Springs => {
            let v = chase_velocity(env);
            trajectory_towards(&env.inner.matcher, v, scripted, out);
        }
        PathQuery::Hand => hand_query(env, false, out),
        PathQuery::Corner => hand_query(env, true, out),
    }
}

/// The world velocity towards the point [`CHASE_AHEAD_S`] ahead, at the target speed.
pub fn chase_velocity(env: &PathEnv) -> Vec3 {
    let speed = env.path.speed;
    let ahead = (speed * CHASE_AHEAD_S).max(CHASE_MIN_M);
    let along = env.nearest_ahead(LOOKUP_WINDOW_M);
    let target = env.path.way.point_at(along + ahead);
    let to = target - ground(env.inner.matcher.root_position);
    let dir = to.normalize_or(env.path.way.direction_at(along));
    Vec3::new(dir.x, 0.0, dir.y) * speed
}

/// The authors' hand query: the path's points the target speed x each future time ahead of
/// the projection, facing along the path there. With `revise_corners`, a sharp corner
/// (the path turning more than 90 degrees over the query) pushes the query past it: the
/// point after the corner goes on along the approach as far as the path would have gone, and
/// the later points follow the path's steps from there, so the character carries its speed
/// into the turn instead of cutting it.
pub fn hand_query(env: &PathEnv, revise_corners: bool, out: &mut [f32]) {
    let m = &env.inner.matcher;
    let db = &m.db;
    let way = &env.path.way;
    let along = env.nearest_ahead(LOOKUP_WINDOW_M);
    let arcs: [f32; 4] = std::array::from_fn(|k| {
        let t = if k == 0 {
            0.0
        } else {
            db.future_frames[k - 1] as f32 / db.fps
        };
        along + env.path.speed * t
    });
    let mut points: [Vec2; 4] = arcs.map(|s| way.point_at(s));
    let turn = way
        .direction_at(arcs[0])
        .angle_to(way.direction_at(arcs[3]));
    if revise_corners && turn.abs().to_degrees() > REVISED_TURN_DEG {
        revise(way, &arcs, &mut points);
    }
    let to_root = m.root_rotation.inverse();
    for k in 0..3 {
        let p = points[k + 1];
        let d = to_root * (Vec3::new(p.x, 0.0, p.y) - m.root_position);
        let f = way.direction_at(arcs[k + 1]);
        set_future(out, k, d, to_root * Vec3::new(f.x, 0.0, f.y));
    }
    db.normalization
        .normalize_part(POSE_DIM, &mut out[..TRAJECTORY_DIM]);
}

/// The corner revision of [`hand_query`] on the query's `points` at `arcs` along `way`.
fn revise(way: &crate::tasks::route::Polyline, arcs: &[f32; 4], points: &mut [Vec2; 4]) {
    let mut revised = false;
    for k in 1..4 {
        let (start, end) = (arcs[k - 1], arcs[k]);
        if revised {
            points[k] = points[k - 1] + (way.point_at(end) - way.point_at(start));
            continue;
        }
        let turn = way.direction_at(start).angle_to(way.direction_at(end));
        if turn.abs().to_degrees() <= REVISED_TURN_DEG {
            continue;
        }
        // The sharpest vertex within the interval: the corner.
        let corner = sharpest_between(way, start, end);
        if corner - start > 1e-3 {
            let stretch = (end - start) / (corner - start);
            points[k] = points[k - 1] + stretch * (way.point_at(corner) - points[k - 1]);
            revised = true;
        }
    }
}

/// The arc length in `[start, end)` where `way` turns most between consecutive samples.
fn sharpest_between(way: &crate::tasks::route::Polyline, start: f32, end: f32) -> f32 {
    let step = super::shapes::SAMPLE_SPACING_M;
    let n = ((end - start) / step).ceil() as usize;
    (0..n)
        .map(|i| start + i as f32 * step)
        .map(|s| {
            let turn = way
                .direction_at(s - 0.5 * step)
                .angle_to(way.direction_at(s + 0.5 * step));
            (s, turn.abs())
        })
        .fold((start, -1.0), |best, x| if x.1 > best.1 { x } else { best })
        .0
}
