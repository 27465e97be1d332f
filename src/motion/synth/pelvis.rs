//! The pelvis: where the hips joint is and how it is turned, every frame.
//!
//! It follows the root with the gait's sway (over the stance foot), list, yaw (the forward
//! leg's hip ahead) and bob (twice a stride), leans into turns and forward with speed, and
//! shifts its weight slowly when standing. Its height is the gait's nominal height capped so
//! that both ankles stay within reach: that lowers it where the legs are spread (double
//! support, touch-down), as a stance leg cannot stretch.

use super::foot::FootPose;
use super::gait::Gait;
use super::math::{left, smin, yaw};
use super::noise::Idle;
use super::skeleton::{hip_offset, SHIN, THIGH};
use super::trajectory::Trajectory;
use glam::{Quat, Vec3};
use std::f32::consts::PI;

/// Hips height the gait asks for when standing: above the reach cap, so standing (and the
/// walking stance leg at mid-stance) keeps its knee just off straight.
const STAND_HEIGHT: f32 = 1.0;
/// Farthest hip-ankle distance allowed.
const REACH: f32 = 0.999 * (THIGH + SHIN);
/// The cap is anticipated over this many frames either side, so the pelvis eases down
/// before a leg would be stretched rather than dropping when it is.
const CAP_FRAMES: usize = 3;
/// Rounding where the nominal height meets the cap (m).
const CAP_SMOOTHING: f32 = 0.02;

/// The pelvis at one frame, and the gait-driven angles the rest of the body follows.
#[derive(Debug, Clone, Copy)]
pub struct Pelvis {
    pub position: Vec3,
    pub rotation: Quat,
    /// Heading of the pelvis itself, with its gait yaw.
    pub heading: f32,
    /// Forward lean of the trunk and sideways list of the pelvis (rad).
    pub lean: f32,
    pub list: f32,
}

/// The pelvis along the trajectory, with the feet at `feet[side][sample]`.
pub fn track(
    traj: &Trajectory,
    gait: &Gait,
    idle: &Idle,
    feet: &[Vec<FootPose>; 2],
) -> Vec<Pelvis> {
    let mut pelvis = Vec::with_capacity(traj.len());
    let mut nominal = Vec::with_capacity(traj.len());
    let mut cap = Vec::with_capacity(traj.len());
    for (i, (left_foot, right_foot)) in feet[0].iter().zip(&feet[1]).enumerate() {
        let g = gait.params[i];
        let t = traj.time(i);
        let (v, turn, heading) = (traj.speed[i], traj.turn[i], traj.heading[i]);
        let still = 1.0 - g.activity;
        // Stride angle (left touch-down at 0), and the same from the left mid-stance.
        let stride = 2.0 * PI * gait.phase[i];
        let mid = stride - PI * g.duty;

        // Bank into turns as the sideways acceleration asks; lean forward with speed and
        // acceleration.
        let bank = -0.7 * (v * turn / 9.81).atan();
        let lean = g.lean + 0.04 * traj.accel[i].clamp(-3.0, 3.0) + 0.02 * still * idle.lean.at(t);
        let shift = still * 0.03 * idle.shift.at(t);
        let list = g.pelvis_list * mid.cos() + 0.6 * shift;
        let pelvis_heading = heading - g.pelvis_yaw * stride.cos();
        let rotation = yaw(pelvis_heading)
            * Quat::from_rotation_z(bank + list)
            * Quat::from_rotation_x(0.3 * lean);
        let ground = traj.pos[i] + left(heading) * (g.sway * mid.cos() + shift);

        // Highest hips height with ankle `side` within reach.
        let limit = |side: usize| {
            let hip = rotation * hip_offset(side);
            let a = [left_foot, right_foot][side].ankle;
            let across = (ground + hip - a).with_y(0.0).length().min(REACH);
            a.y + (REACH * REACH - across * across).sqrt() - hip.y
        };
        cap.push(smin(limit(0), limit(1), 0.01));
        nominal.push(STAND_HEIGHT - g.crouch + g.bob * (2.0 * mid).cos());
        pelvis.push(Pelvis {
            position: ground,
            rotation,
            heading: pelvis_heading,
            lean,
            list,
        });
    }
    let cap = smooth_cap(&cap, CAP_FRAMES);
    for (i, p) in pelvis.iter_mut().enumerate() {
        p.position.y = smin(nominal[i], cap[i], CAP_SMOOTHING);
    }
    pelvis
}

/// A smooth curve never above `cap`: its running minimum, then running mean, over
/// `radius` samples either side. (Each mean is over minima of windows that contain the
/// sample itself, so none exceeds the cap there.)
fn smooth_cap(cap: &[f32], radius: usize) -> Vec<f32> {
    let window = |i: usize| i.saturating_sub(radius)..(i + radius + 1).min(cap.len());
    let low: Vec<f32> = (0..cap.len())
        .map(|i| cap[window(i)].iter().copied().fold(f32::MAX, f32::min))
        .collect();
    (0..cap.len())
        .map(|i| {
            let w = &low[window(i)];
            w.iter().sum::<f32>() / w.len() as f32
        })
        .collect()
}
