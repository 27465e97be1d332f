//! Two-bone IK for the legs: hip to ankle through a hinged knee.

use glam::{Mat3, Quat, Vec3};

/// World rotations of the upper and lower bone that put the end of the chain at `target`
/// with the knee bending towards `pole`. Both bones point along their local -Y at rest and
/// the knee is a hinge about local X, so the knee's local rotation is a pure X rotation.
/// A target out of reach is approached along the same line.
pub fn two_bone(root: Vec3, target: Vec3, pole: Vec3, upper: f32, lower: f32) -> (Quat, Quat) {
    let to_target = target - root;
    let u = to_target.normalize();
    let d = to_target
        .length()
        .clamp((upper - lower).abs() + 1e-4, upper + lower - 1e-4);
    // Law of cosines: angle between the upper bone and the root-target line.
    let cos_a = ((upper * upper + d * d - lower * lower) / (2.0 * upper * d)).clamp(-1.0, 1.0);
    let sin_a = (1.0 - cos_a * cos_a).sqrt();
    let bend = (pole - u * pole.dot(u)).normalize();
    let knee = root + upper * (cos_a * u + sin_a * bend);
    let end = root + d * u;
    let hinge = bend.cross(u).normalize();
    let frame = |y: Vec3| Quat::from_mat3(&Mat3::from_cols(hinge, y, hinge.cross(y)));
    (
        frame((root - knee) / upper),
        frame((knee - end).normalize()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reaches_target_with_bone_lengths_and_a_hinge_knee() {
        let root = Vec3::new(0.1, 0.9, 0.0);
        let target = Vec3::new(0.15, 0.2, 0.3);
        let (a, b) = two_bone(root, target, Vec3::Z, 0.44, 0.42);
        let knee = root + a * Vec3::new(0.0, -0.44, 0.0);
        let end = knee + b * Vec3::new(0.0, -0.42, 0.0);
        assert!((end - target).length() < 1e-5, "{end} vs {target}");
        assert!(knee.z > root.z.min(target.z), "knee bends forward: {knee}");
        // Knee local rotation: about X only.
        let local = a.inverse() * b;
        assert!(local.y.abs() < 1e-5 && local.z.abs() < 1e-5, "{local}");
    }
}
