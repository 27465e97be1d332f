//! Two-bone inverse kinematics (hip, knee, ankle), as in Holden's "Simple Two Joint IK".

use glam::{DQuat, DVec3, Quat, Vec3};

fn angle_between(a: DVec3, b: DVec3) -> f64 {
    a.normalize_or_zero()
        .dot(b.normalize_or_zero())
        .clamp(-1.0, 1.0)
        .acos()
}

/// New local rotations of the first two joints of a chain `a -> b -> c` (world positions
/// `a`, `b`, `c`, world rotations `a_world`, `b_world`, local rotations `a_local`, `b_local`)
/// so that `c` reaches `target` (or gets as close as the bone lengths allow), bending in the
/// plane the chain bends in now, towards `bend` (the world direction the middle joint bends
/// to, e.g. the knee's front; zero: the side it bends to now).
///
/// A leg the clip holds straight, or a hair past straight, has no bend of its own to keep:
/// without `bend` its knee could fold backwards when the foot comes nearer.
///
/// Solved in double precision: `acos` near a straight or folded joint loses most of `f32`'s
/// digits, and a held foot would jitter by tenths of a millimetre from frame to frame.
#[allow(clippy::too_many_arguments)]
pub fn two_bone(
    a: Vec3,
    b: Vec3,
    c: Vec3,
    target: Vec3,
    bend: Vec3,
    a_world: Quat,
    b_world: Quat,
    a_local: Quat,
    b_local: Quat,
) -> (Quat, Quat) {
    let (ra, rb) = two_bone_f64(
        a.as_dvec3(),
        b.as_dvec3(),
        c.as_dvec3(),
        target.as_dvec3(),
        bend.as_dvec3(),
        a_world.as_dquat(),
        b_world.as_dquat(),
        a_local.as_dquat(),
        b_local.as_dquat(),
    );
    (ra.as_quat(), rb.as_quat())
}

#[allow(clippy::too_many_arguments)]
fn two_bone_f64(
    a: DVec3,
    b: DVec3,
    c: DVec3,
    target: DVec3,
    bend: DVec3,
    a_world: DQuat,
    b_world: DQuat,
    a_local: DQuat,
    b_local: DQuat,
) -> (DQuat, DQuat) {
    let eps = 1e-4;
    let lab = (b - a).length();
    let lcb = (b - c).length();
    let lat = (target - a).length().clamp(eps, lab + lcb - eps);

    let mut ac_ab_0 = angle_between(c - a, b - a);
    let mut ba_bc_0 = angle_between(a - b, c - b);

    let ac_ab_1 = ((lcb * lcb - lab * lab - lat * lat) / (-2.0 * lab * lat))
        .clamp(-1.0, 1.0)
        .acos();
    let ba_bc_1 = ((lat * lat - lab * lab - lcb * lcb) / (-2.0 * lab * lcb))
        .clamp(-1.0, 1.0)
        .acos();

    // The bending plane's normal, on the side `bend` asks for: a knee now bent the other way
    // (past straight) has signed angles past zero and past a half turn.
    let along = (c - a).normalize_or_zero();
    let across = |v: DVec3| v - along * v.dot(along);
    let bend = across(bend);
    let mut axis0 = if bend.length_squared() > 1e-12 {
        if across(b - a).dot(bend) < 0.0 {
            ac_ab_0 = -ac_ab_0;
            ba_bc_0 = std::f64::consts::TAU - ba_bc_0;
        }
        (c - a).cross(bend)
    } else {
        (c - a).cross(b - a)
    };
    // A straight leg with no `bend` has no plane: fall back to the hip's side axis.
    if axis0.length_squared() < 1e-10 {
        axis0 = a_world * DVec3::X;
    }
    let axis0 = axis0.normalize();
    // First bend hip and knee so the chain is as long as the target is far...
    let r0 = DQuat::from_axis_angle(a_world.inverse() * axis0, ac_ab_1 - ac_ab_0);
    let r1 = DQuat::from_axis_angle(b_world.inverse() * axis0, ba_bc_1 - ba_bc_0);
    let a_bent = a_world * r0;
    let b_bent = a_bent * b_local * r1;
    let b1 = a + a_bent * (a_world.inverse() * (b - a));
    let c1 = b1 + b_bent * (b_world.inverse() * (c - b));
    // ...then swing the whole chain about the hip so the ankle points at the target.
    let swing = DQuat::from_rotation_arc((c1 - a).normalize(), (target - a).normalize());
    let r2 = a_bent.inverse() * swing * a_bent;
    ((a_local * r0 * r2).normalize(), (b_local * r1).normalize())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ankle_reaches_a_reachable_target_and_bones_keep_their_length() {
        // A bent leg hanging from the origin, in parent space = world space.
        let a = Vec3::ZERO;
        let (ta, tb) = (Vec3::new(0.0, -0.45, 0.05), Vec3::new(0.0, -0.42, -0.05));
        let (la, lb) = (Quat::IDENTITY, Quat::IDENTITY);
        let b = a + la * ta;
        let c = b + la * lb * tb;
        let target = Vec3::new(0.1, -0.7, 0.15);
        let (na, nb) = two_bone(a, b, c, target, Vec3::ZERO, la, la * lb, la, lb);
        let b1 = a + na * ta;
        let c1 = b1 + na * nb * tb;
        assert!((c1 - target).length() < 1e-3, "{c1} vs {target}");
        assert!(((b1 - a).length() - ta.length()).abs() < 1e-5);
        assert!(((c1 - b1).length() - tb.length()).abs() < 1e-5);
    }

    #[test]
    fn a_leg_a_hair_past_straight_bends_its_knee_the_way_it_is_told() {
        // Thigh and shin along -Y, the knee 2 mm behind the line (-Z): nearly straight, bent
        // backwards. Its front is +Z; bring the foot 10 cm nearer the hip.
        let a = Vec3::ZERO;
        let (ta, tb) = (Vec3::new(0.0, -0.45, -0.002), Vec3::new(0.0, -0.42, 0.002));
        let id = Quat::IDENTITY;
        let (b, c) = (a + ta, a + ta + tb);
        let target = Vec3::new(0.0, -0.77, 0.0);
        for (bend, side) in [(Vec3::Z, 1.0), (Vec3::ZERO, -1.0)] {
            let (na, nb) = two_bone(a, b, c, target, bend, id, id, id, id);
            let b1 = a + na * ta;
            let c1 = b1 + na * nb * tb;
            assert!((c1 - target).length() < 1e-3, "{c1} vs {target}");
            // Told the front, the knee comes forward; left alone, it folds further backwards.
            assert!(b1.z * side > 0.05, "bend {bend}: knee at {b1}");
        }
    }
}
