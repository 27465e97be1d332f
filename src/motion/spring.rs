//! Critically damped springs (Holden, "Spring-It-On"): inertialization offsets decay with
//! them, and the scripted controller predicts the future trajectory with them.

use glam::{Quat, Vec3};

/// Damping of a critically damped spring that halves its offset in `halflife` seconds.
#[inline]
pub fn halflife_to_damping(halflife: f32) -> f32 {
    (4.0 * std::f32::consts::LN_2) / (halflife + 1e-5)
}

/// Decays an offset `x` with velocity `v` towards zero for `dt` seconds, exactly.
#[inline]
pub fn decay_spring(x: &mut Vec3, v: &mut Vec3, halflife: f32, dt: f32) {
    let y = halflife_to_damping(halflife) / 2.0;
    let j1 = *v + *x * y;
    let eydt = (-y * dt).exp();
    *x = eydt * (*x + j1 * dt);
    *v = eydt * (*v - j1 * y * dt);
}

/// The part of an offset's velocity `v` that only shrinks the offset `x`, at most as fast
/// as a spring of `halflife` brings it to zero without crossing: with it, [`decay_spring`]
/// never lets the offset grow nor overshoot (the velocity across the offset, or away from
/// zero, is dropped).
#[inline]
pub fn shrinking_velocity(x: Vec3, v: Vec3, halflife: f32) -> Vec3 {
    let length = x.length();
    if length < 1e-6 {
        return Vec3::ZERO;
    }
    let y = halflife_to_damping(halflife) / 2.0;
    let towards = x / length;
    towards * v.dot(towards).clamp(-y * length, 0.0)
}

/// Like [`decay_spring`] for a rotation offset (decayed as a scaled axis).
#[inline]
pub fn decay_spring_rotation(q: &mut Quat, w: &mut Vec3, halflife: f32, dt: f32) {
    let mut x = shortest(*q).to_scaled_axis();
    decay_spring(&mut x, w, halflife, dt);
    *q = Quat::from_scaled_axis(x);
}

/// The same rotation with a non-negative real part (the shorter way round).
#[inline]
pub fn shortest(q: Quat) -> Quat {
    if q.w < 0.0 {
        -q
    } else {
        q
    }
}

/// Position, velocity and acceleration of a point whose velocity follows `target_velocity`
/// through a critically damped spring, `t` seconds ahead (closed form).
#[inline]
pub fn predict_position(
    x: Vec3,
    v: Vec3,
    a: Vec3,
    target_velocity: Vec3,
    halflife: f32,
    t: f32,
) -> (Vec3, Vec3, Vec3) {
    let y = halflife_to_damping(halflife) / 2.0;
    let j0 = v - target_velocity;
    let j1 = a + j0 * y;
    let eydt = (-y * t).exp();
    let x = eydt * ((-j1) / (y * y) + (-j0 - j1 * t) / y)
        + j1 / (y * y)
        + j0 / y
        + target_velocity * t
        + x;
    let v = eydt * (j0 + j1 * t) + target_velocity;
    let a = eydt * (a - j1 * y * t);
    (x, v, a)
}

/// Rotation and angular velocity of a rotation springing towards `target`, `t` seconds ahead.
#[inline]
pub fn predict_rotation(q: Quat, w: Vec3, target: Quat, halflife: f32, t: f32) -> (Quat, Vec3) {
    let y = halflife_to_damping(halflife) / 2.0;
    let j0 = shortest(q * target.inverse()).to_scaled_axis();
    let j1 = w + j0 * y;
    let eydt = (-y * t).exp();
    let q = Quat::from_scaled_axis(eydt * (j0 + j1 * t)) * target;
    let w = eydt * (w - j1 * y * t);
    (q, w)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_offset_with_its_shrinking_velocity_never_grows_nor_crosses_zero() {
        let halflife = 0.1;
        for v in [
            Vec3::X * 30.0,
            Vec3::X * -30.0,
            Vec3::Y * 30.0,
            Vec3::new(-2.0, 5.0, 0.0),
        ] {
            let mut x = Vec3::X * 0.2;
            let mut v = shrinking_velocity(x, v, halflife);
            let mut last = x.length();
            for _ in 0..60 {
                decay_spring(&mut x, &mut v, halflife, 1.0 / 60.0);
                assert!(
                    x.length() <= last + 1e-6 && x.x >= -1e-6,
                    "{x} after {last}"
                );
                last = x.length();
            }
        }
        assert_eq!(
            shrinking_velocity(Vec3::ZERO, Vec3::X, halflife),
            Vec3::ZERO
        );
    }

    #[test]
    fn an_offset_halves_in_one_halflife_from_rest_roughly_and_vanishes_later() {
        let (mut x, mut v) = (Vec3::X, Vec3::ZERO);
        decay_spring(&mut x, &mut v, 0.1, 2.0);
        assert!(x.length() < 1e-4);
        // Stepping in small steps equals one big step (the decay is exact).
        let (mut a, mut av) = (Vec3::X, Vec3::Y);
        let (mut b, mut bv) = (Vec3::X, Vec3::Y);
        for _ in 0..10 {
            decay_spring(&mut a, &mut av, 0.1, 0.01);
        }
        decay_spring(&mut b, &mut bv, 0.1, 0.1);
        assert!((a - b).length() < 1e-5 && (av - bv).length() < 1e-4);
    }

    #[test]
    fn predicted_velocity_reaches_the_target() {
        let (x, v, _) =
            predict_position(Vec3::ZERO, Vec3::ZERO, Vec3::ZERO, Vec3::Z * 2.0, 0.2, 3.0);
        assert!((v - Vec3::Z * 2.0).length() < 1e-3);
        assert!(x.z > 5.0 && x.z < 6.0, "{x}");
        let (q, _) = predict_rotation(
            Quat::IDENTITY,
            Vec3::ZERO,
            Quat::from_rotation_y(1.0),
            0.2,
            3.0,
        );
        assert!(q.angle_between(Quat::from_rotation_y(1.0)) < 1e-3);
    }
}
