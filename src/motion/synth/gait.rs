//! The gait cycle: its phase, and every speed-dependent parameter of walking and running.
//!
//! The phase counts strides: the left foot touches down at whole numbers, the right at halves.
//! Stride frequency and duty factor follow speed; walking and running tables are blended
//! over 1.8-2.3 m/s. Amplitudes of the gait's oscillations fade out towards standing.

use super::math::{lerp, smoothstep, table};
use super::trajectory::Trajectory;

/// Strides per second against speed (m/s). Cadence (steps/s) is twice this.
const WALK_FREQ: [(f32, f32); 6] = [
    (0.0, 0.8),
    (0.5, 0.8),
    (1.0, 0.92),
    (1.4, 1.05),
    (1.8, 1.2),
    (2.4, 1.35),
];
const RUN_FREQ: [(f32, f32); 4] = [(1.9, 1.3), (2.5, 1.35), (3.0, 1.4), (4.0, 1.5)];
/// Fraction of the stride a foot is planted: walking has double support, running flight.
const WALK_DUTY: [(f32, f32); 4] = [(0.5, 0.62), (1.4, 0.59), (1.8, 0.56), (2.4, 0.52)];
const RUN_DUTY: [(f32, f32); 3] = [(2.0, 0.38), (2.5, 0.35), (4.0, 0.3)];

/// Everything the feet and body need to know about the gait at one moment.
#[derive(Debug, Clone, Copy, Default)]
pub struct GaitParams {
    /// Strides per second.
    pub freq: f32,
    pub duty: f32,
    /// 0 walking, 1 running.
    pub run: f32,
    /// 0 standing, 1 stepping: scales the oscillations of the body.
    pub activity: f32,
    /// Half the lateral distance between the feet (m).
    pub width: f32,
    /// Fraction of stance at which the pelvis passes over the planted ankle; below one half
    /// the foot lands closer in front and pushes off further behind, where the heel rise
    /// lengthens the leg.
    pub bias: f32,
    /// Peak height of the ankle in swing above its planted height (m).
    pub clearance: f32,
    /// Heel rise before lift-off: foot pitch (rad) and the fraction of stance it takes.
    pub roll: f32,
    pub roll_frac: f32,
    /// Pelvis: lowering (m), bob amplitude (m, positive = highest at mid-stance), sway (m),
    /// yaw (rad) and list (rad).
    pub crouch: f32,
    pub bob: f32,
    pub sway: f32,
    pub pelvis_yaw: f32,
    pub pelvis_list: f32,
    /// Thorax yaw against the pelvis (rad) and forward lean of the trunk (rad).
    pub chest_yaw: f32,
    pub lean: f32,
    /// Arm swing amplitude and mean (rad, negative = forward), elbow flexion (rad).
    pub arm_swing: f32,
    pub arm_mean: f32,
    pub elbow: f32,
}

/// Gait parameters at speed `v` (m/s) while turning at `turn` (rad/s).
pub fn params(v: f32, turn: f32) -> GaitParams {
    let run = smoothstep(1.8, 2.3, v);
    let activity = smoothstep(0.05, 0.5, v);
    // Turning in place needs steps too, a little quicker the faster it turns.
    let freq = lerp(table(&WALK_FREQ, v), table(&RUN_FREQ, v), run) + 0.15 * turn.abs().min(1.5);
    let w = |walk: f32, running: f32| lerp(walk, running, run);
    GaitParams {
        freq,
        duty: w(table(&WALK_DUTY, v), table(&RUN_DUTY, v)),
        run,
        activity,
        width: lerp(0.09, w(0.075, 0.05), activity),
        bias: w(0.4, 0.3),
        clearance: w(0.06 + 0.02 * v, 0.1 + 0.06 * v),
        roll: w(0.4 + 0.2 * v, 0.9),
        roll_frac: w(0.45, 0.5),
        crouch: activity * w(0.005 + 0.01 * v, 0.05 + 0.02 * (v - 2.5)),
        bob: activity * w(0.012 + 0.005 * v, -0.035),
        sway: activity * w(0.03 - 0.01 * v, 0.008),
        pelvis_yaw: activity * w(0.04 + 0.03 * v, 0.1),
        pelvis_list: activity * w(0.05, 0.03),
        chest_yaw: activity * w(0.05 + 0.02 * v, 0.15),
        lean: activity * w(0.02 + 0.02 * v, 0.06 + 0.03 * v),
        arm_swing: activity * w(0.12 + 0.15 * v, 0.45 + 0.04 * v),
        arm_mean: activity * w(-0.02, -0.2),
        elbow: w(0.2 + 0.12 * v, 1.4),
    }
}

/// The gait along a trajectory, one entry per sample.
pub struct Gait {
    /// Strides since the start, offset by `start_phase`.
    pub phase: Vec<f32>,
    pub params: Vec<GaitParams>,
}

impl Gait {
    pub fn new(traj: &Trajectory, start_phase: f32) -> Self {
        let params: Vec<GaitParams> = (0..traj.len())
            .map(|i| self::params(traj.speed[i], traj.turn[i]))
            .collect();
        let mut phase = Vec::with_capacity(traj.len());
        let mut p = start_phase;
        for g in &params {
            phase.push(p);
            p += g.freq * traj.dt;
        }
        Self { phase, params }
    }

    /// Time at which the phase reaches `x`, extrapolated at the end frequencies outside.
    pub fn time_of_phase(&self, traj: &Trajectory, x: f32) -> f32 {
        let (first, last) = (self.phase[0], self.phase[self.phase.len() - 1]);
        if x <= first {
            return traj.start - (first - x) / self.params[0].freq;
        }
        if x >= last {
            return traj.time(self.phase.len() - 1)
                + (x - last) / self.params[self.phase.len() - 1].freq;
        }
        let i = self.phase.partition_point(|&p| p <= x) - 1;
        let f = (x - self.phase[i]) / (self.phase[i + 1] - self.phase[i]);
        traj.time(i) + f * traj.dt
    }

    /// When a foot that touched down as the phase crossed `x` lifts off: once the phase has
    /// moved on by the duty factor at touch-down or, if smaller, of the moment (a stance
    /// never outlasts the gait it started in, so a foot is not left far behind when the gait
    /// speeds up or slows down); extrapolated past the end.
    pub fn lift_off(&self, traj: &Trajectory, x: f32) -> f32 {
        let first = traj.index(self.time_of_phase(traj, x)).max(1);
        let duty = self.params[first].duty;
        let late = |i: usize| self.phase[i] - x - self.params[i].duty.min(duty);
        match (first..self.phase.len()).find(|&i| late(i) >= 0.0) {
            Some(i) => {
                let (a, b) = (late(i - 1), late(i));
                let f = if a < 0.0 { -a / (b - a) } else { 0.0 };
                traj.time(i - 1) + f * traj.dt
            }
            None => self.time_of_phase(traj, x + self.params[self.phase.len() - 1].duty),
        }
    }

    /// Parameters at time `t` (nearest sample).
    pub fn at(&self, traj: &Trajectory, t: f32) -> GaitParams {
        self.params[traj.index(t)]
    }
}
