//! Whole-body pose per frame around the pelvis: spine, head and arms driven by the gait
//! phase, legs by IK to the feet.
//!
//! The thorax turns against the pelvis and takes most of the forward lean, the head keeps
//! looking along the path (a little into turns), the arms swing against the legs.

use super::foot::{knee_direction, FootPose};
use super::gait::Gait;
use super::ik::two_bone;
use super::math::yaw;
use super::noise::Idle;
use super::pelvis::Pelvis;
use super::skeleton::*;
use super::trajectory::Trajectory;
use glam::{Quat, Vec3};
use std::f32::consts::PI;

/// Arm swing lags the legs a little (fraction of a stride).
const ARM_LAG: f32 = 0.04;

/// One frame: the root (hips) position and every joint's local rotation (the root's is its
/// world rotation).
#[derive(Debug, Clone, Copy)]
pub struct Pose {
    pub root: Vec3,
    pub rotations: [Quat; JOINT_COUNT],
}

/// The pose at sample `i` with the pelvis and feet given.
pub fn pose(
    traj: &Trajectory,
    gait: &Gait,
    idle: &Idle,
    i: usize,
    pelvis: &Pelvis,
    feet: [FootPose; 2],
) -> Pose {
    let g = gait.params[i];
    let still = 1.0 - g.activity;
    let stride = 2.0 * PI * gait.phase[i];
    let mut r = [Quat::IDENTITY; JOINT_COUNT];
    r[HIPS] = pelvis.rotation;

    // Spine: the thorax turns against the pelvis, undoes most of its list, and takes the
    // rest of the forward lean; three joints share it.
    let chest_yaw = (g.chest_yaw + g.pelvis_yaw) * stride.cos();
    let spine = Quat::from_rotation_y(chest_yaw / 3.0)
        * Quat::from_rotation_z(-0.8 * pelvis.list / 3.0)
        * Quat::from_rotation_x(0.7 * pelvis.lean / 3.0);
    r[SPINE] = spine;
    r[SPINE1] = spine;
    r[SPINE2] = spine;

    // Head: level, looking along the path and a little into the turn; neck and head share it.
    let chest = pelvis.rotation * spine * spine * spine;
    let look = (0.25 * traj.turn[i]).clamp(-0.4, 0.4) + 0.35 * still * idle.look.at(traj.time(i));
    let neck_head = chest.inverse() * yaw(traj.heading[i] + look) * Quat::from_rotation_x(0.1);
    r[NECK] = Quat::IDENTITY.slerp(neck_head, 0.5);
    r[HEAD] = r[NECK];

    // Arms: swing against the legs (left arm forward as the right foot lands), hang plumb
    // despite the trunk lean, bend more at the elbow when forward.
    for side in 0..2 {
        let swing = -SIDE_SIGN[side] * g.arm_swing * (stride - 2.0 * PI * ARM_LAG).cos();
        let pitch = -swing + g.arm_mean + 0.8 * pelvis.lean;
        r[ARM[side]] = Quat::from_rotation_z(SIDE_SIGN[side] * (0.1 + 0.05 * g.run))
            * Quat::from_rotation_x(pitch);
        // The collarbone follows the arm a little forward and back.
        r[SHOULDER[side]] = Quat::from_rotation_y(-SIDE_SIGN[side] * 0.15 * swing);
        let elbow = g.elbow + 0.25 * swing.max(0.0);
        r[FOREARM[side]] = Quat::from_rotation_x(-elbow);
        // Relaxed hands curl in slightly.
        r[HAND[side]] = Quat::from_rotation_x(-0.15);
    }

    // Legs: IK from the hip joint to the ankle, knee towards the foot's heading; foot and toes
    // as planned.
    for side in 0..2 {
        let foot = feet[side];
        let hip = pelvis.position + pelvis.rotation * hip_offset(side);
        let pole = knee_direction(&foot, pelvis.heading);
        let (thigh, shin) = two_bone(hip, foot.ankle, pole, THIGH, SHIN);
        r[UPLEG[side]] = pelvis.rotation.inverse() * thigh;
        r[LEG[side]] = thigh.inverse() * shin;
        r[FOOT[side]] = shin.inverse() * foot.rotation();
        r[TOE[side]] = Quat::from_rotation_x(foot.toe);
    }
    Pose {
        root: pelvis.position,
        rotations: r,
    }
}
