//! Scalar easing, tables, springs and heading helpers shared by the generator.

use glam::{Quat, Vec3};
use std::f32::consts::PI;

pub fn lerp(a: f32, b: f32, t: f32) -> f32 {
    a + (b - a) * t
}

/// Cubic ease from 0 at `e0` to 1 at `e1`, flat at both ends, clamped outside.
pub fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Piecewise-linear lookup in `(x, y)` knots sorted by `x`, held constant past the ends.
pub fn table(knots: &[(f32, f32)], x: f32) -> f32 {
    let (first, last) = (knots[0], knots[knots.len() - 1]);
    if x <= first.0 {
        return first.1;
    }
    if x >= last.0 {
        return last.1;
    }
    let i = knots.iter().position(|k| k.0 > x).unwrap();
    let (a, b) = (knots[i - 1], knots[i]);
    lerp(a.1, b.1, (x - a.0) / (b.0 - a.0))
}

/// Polynomial smooth minimum (Quilez): `min(a, b)` when they differ by more than `k`, rounded
/// within `k`, and never above `min(a, b)`.
pub fn smin(a: f32, b: f32, k: f32) -> f32 {
    let h = (k - (a - b).abs()).max(0.0) / k;
    a.min(b) - h * h * k * 0.25
}

/// Critically damped spring towards `goal` (Holden, "Spring-It-On"), exact for any `dt`.
pub fn spring(x: &mut f32, v: &mut f32, goal: f32, halflife: f32, dt: f32) {
    let y = 2.0 * std::f32::consts::LN_2 / halflife;
    let j0 = *x - goal;
    let j1 = *v + j0 * y;
    let e = (-y * dt).exp();
    *x = e * (j0 + j1 * dt) + goal;
    *v = e * (*v - j1 * y * dt);
}

/// `a` wrapped to (-pi, pi].
pub fn wrap_angle(a: f32) -> f32 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w == -PI {
        PI
    } else {
        w
    }
}

/// Facing direction of heading `h` (radians about +Y, 0 = +Z, positive turns left).
pub fn forward(h: f32) -> Vec3 {
    Vec3::new(h.sin(), 0.0, h.cos())
}

/// The character's left at heading `h`.
pub fn left(h: f32) -> Vec3 {
    Vec3::new(h.cos(), 0.0, -h.sin())
}

pub fn yaw(h: f32) -> Quat {
    Quat::from_rotation_y(h)
}
