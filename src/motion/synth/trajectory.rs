//! The root trajectory: ground position and heading integrated from the steering targets.
//!
//! Speed and turn rate follow their targets through critically damped springs, so
//! acceleration and heading changes are smooth; the heading is the facing and the direction
//! of travel.

use super::control::{self, Segment};
use super::math::{forward, lerp, spring, yaw};
use glam::Vec3;

/// How fast speed and turn rate catch up with a new target (s to halve the gap).
const SPEED_HALFLIFE: f32 = 0.5;
const TURN_HALFLIFE: f32 = 0.25;

/// Samples every `dt` seconds from time `start` (negative: a run-up before the clip).
pub struct Trajectory {
    pub dt: f32,
    pub start: f32,
    /// Ground point under the character (y = 0).
    pub pos: Vec<Vec3>,
    /// Radians about +Y, unwrapped.
    pub heading: Vec<f32>,
    pub speed: Vec<f32>,
    /// Heading rate (rad/s).
    pub turn: Vec<f32>,
    /// Rate of change of speed (m/s²).
    pub accel: Vec<f32>,
}

impl Trajectory {
    /// Integrates `script` over `count` samples from `start`, already moving as the first
    /// segment asks.
    pub fn integrate(script: &[Segment], start: f32, count: usize, dt: f32) -> Self {
        let first = script[0];
        let (mut speed, mut accel) = (first.speed, 0.0);
        let (mut turn, mut turn_rate) = (first.turn, 0.0);
        let (mut pos, mut heading) = (Vec3::ZERO, 0.0f32);
        let mut t = Self {
            dt,
            start,
            pos: Vec::with_capacity(count),
            heading: Vec::with_capacity(count),
            speed: Vec::with_capacity(count),
            turn: Vec::with_capacity(count),
            accel: Vec::with_capacity(count),
        };
        for i in 0..count {
            t.pos.push(pos);
            t.heading.push(heading);
            t.speed.push(speed);
            t.turn.push(turn);
            t.accel.push(accel);
            let goal = control::at(script, start + i as f32 * dt);
            let (speed0, heading0) = (speed, heading);
            spring(&mut speed, &mut accel, goal.speed, SPEED_HALFLIFE, dt);
            spring(&mut turn, &mut turn_rate, goal.turn, TURN_HALFLIFE, dt);
            speed = speed.max(0.0);
            heading += turn * dt;
            // Midpoint rule: the step goes along the mean heading at the mean speed.
            let mid = 0.5 * (heading0 + heading);
            pos += forward(mid) * (0.5 * (speed0 + speed) * dt);
        }
        t
    }

    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn time(&self, i: usize) -> f32 {
        self.start + i as f32 * self.dt
    }

    /// Nearest sample to time `t`.
    pub fn index(&self, t: f32) -> usize {
        (((t - self.start) / self.dt).round().max(0.0) as usize).min(self.len() - 1)
    }

    /// Ground position and heading at time `t`, interpolated, held past the ends.
    pub fn at(&self, t: f32) -> (Vec3, f32) {
        let x = ((t - self.start) / self.dt).clamp(0.0, (self.len() - 1) as f32);
        let i = (x.floor() as usize).min(self.len() - 2);
        let f = x - i as f32;
        (
            self.pos[i].lerp(self.pos[i + 1], f),
            lerp(self.heading[i], self.heading[i + 1], f),
        )
    }

    /// Moves and turns the whole trajectory so that sample `i` is at the origin facing +Z.
    pub fn recentre(&mut self, i: usize) {
        let (o, h) = (self.pos[i], self.heading[i]);
        let turn = yaw(-h);
        for p in &mut self.pos {
            *p = turn * (*p - o);
        }
        for x in &mut self.heading {
            *x -= h;
        }
    }
}
