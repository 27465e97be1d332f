//! Full-pose synthesis: the inertialized local pose of every joint and its world positions.
//!
//! When playback jumps, the difference between the pose being shown and the destination pose
//! (and of their velocities) becomes an offset that decays with a critically damped spring, so
//! the jump never pops (Bollo's inertialization, as in Holden's motion-matching demo). Top-level
//! joints are stored relative to the character root, so the root is blended too.
//!
//! Blending moves planted feet, so (as in games) planted feet are then locked where they
//! landed and the legs reach them with two-bone IK; when a foot lifts, the lock's offset
//! decays with the same spring.

use crate::motion::database::{forward_kinematics, Database};
use crate::motion::ik::two_bone;
use crate::motion::matching::FrameEvent;
use crate::motion::settings::MotionConfig;
use crate::motion::spring::{decay_spring, decay_spring_rotation, shortest};
use glam::{Quat, Vec3};
use std::sync::Arc;

/// One foot's lock: where it is held while planted, and the offset that decays after.
#[derive(Debug, Clone, Copy, Default)]
struct FootLock {
    locked: bool,
    position: Vec3,
    offset: Vec3,
    offset_velocity: Vec3,
    /// The blended foot's position last frame, to tell whether it is resting.
    last_animated: Option<Vec3>,
}

/// Tracks the displayed pose frame by frame.
pub struct PoseTracker {
    db: Arc<Database>,
    halflife: f32,
    foot_lock: bool,
    unlock_radius: f32,
    contact_height: f32,
    contact_speed: f32,
    locks: [FootLock; 2],
    /// Up-leg, knee, foot joints of each leg, and the joints below each foot.
    legs: [[usize; 3]; 2],
    below_feet: [Vec<usize>; 2],
    offset_t: Vec<Vec3>,
    offset_v: Vec<Vec3>,
    offset_r: Vec<Quat>,
    offset_w: Vec<Vec3>,
    /// The displayed local pose and its velocities.
    pub local_translations: Vec<Vec3>,
    pub local_rotations: Vec<Quat>,
    velocities: Vec<Vec3>,
    angular_velocities: Vec<Vec3>,
    /// World pose of every joint (m).
    pub world_positions: Vec<Vec3>,
    pub world_rotations: Vec<Quat>,
    // Scratch for the database pose of the current frame.
    in_t: Vec<Vec3>,
    in_r: Vec<Quat>,
    in_v: Vec<Vec3>,
    in_w: Vec<Vec3>,
}

impl PoseTracker {
    pub fn new(db: Arc<Database>, config: &MotionConfig) -> Self {
        let n = db.joint_count();
        let sk = &db.skeleton;
        let r = sk.roles;
        let leg = |foot: usize, up_leg: usize| {
            [up_leg, sk.parents[foot].expect("a foot has a knee"), foot]
        };
        let below = |foot: usize| -> Vec<usize> {
            (0..n)
                .filter(|&j| {
                    let mut a = sk.parents[j];
                    while let Some(p) = a {
                        if p == foot {
                            return true;
                        }
                        a = sk.parents[p];
                    }
                    false
                })
                .collect()
        };
        let legs = [
            leg(r.left_foot, r.left_up_leg),
            leg(r.right_foot, r.right_up_leg),
        ];
        let below_feet = [below(r.left_foot), below(r.right_foot)];
        Self {
            halflife: config.blend_halflife_s,
            foot_lock: config.foot_lock,
            unlock_radius: config.foot_unlock_radius_m,
            contact_height: config.contact_height_m,
            contact_speed: config.contact_speed_m_per_s,
            locks: [FootLock::default(); 2],
            legs,
            below_feet,
            db,
            offset_t: vec![Vec3::ZERO; n],
            offset_v: vec![Vec3::ZERO; n],
            offset_r: vec![Quat::IDENTITY; n],
            offset_w: vec![Vec3::ZERO; n],
            local_translations: vec![Vec3::ZERO; n],
            local_rotations: vec![Quat::IDENTITY; n],
            velocities: vec![Vec3::ZERO; n],
            angular_velocities: vec![Vec3::ZERO; n],
            world_positions: vec![Vec3::ZERO; n],
            world_rotations: vec![Quat::IDENTITY; n],
            in_t: vec![Vec3::ZERO; n],
            in_r: vec![Quat::IDENTITY; n],
            in_v: vec![Vec3::ZERO; n],
            in_w: vec![Vec3::ZERO; n],
        }
    }

    /// Database pose of `frame` and its velocities into the scratch arrays.
    fn load_database_pose(&mut self, frame: usize) {
        let db = &self.db;
        let clip = db.clip(frame);
        let (a, b) = if frame + 1 < clip.end {
            (frame, frame + 1)
        } else {
            (frame - 1, frame)
        };
        let (t0, r0) = db.pose(a);
        let (t1, r1) = db.pose(b);
        let (t, r) = db.pose(frame);
        self.in_t.copy_from_slice(t);
        self.in_r.copy_from_slice(r);
        for j in 0..t.len() {
            self.in_v[j] = (t1[j] - t0[j]) * db.fps;
            self.in_w[j] = shortest(r1[j] * r0[j].inverse()).to_scaled_axis() * db.fps;
        }
    }

    /// Starts showing `event.frame` with no blending.
    pub fn reset(&mut self, event: &FrameEvent) {
        self.offset_t.fill(Vec3::ZERO);
        self.offset_v.fill(Vec3::ZERO);
        self.offset_r.fill(Quat::IDENTITY);
        self.offset_w.fill(Vec3::ZERO);
        self.locks = [FootLock::default(); 2];
        self.update(
            &FrameEvent {
                jumped_from: None,
                ..*event
            },
            0.0,
        );
    }

    /// Advances to the frame in `event`, `dt` seconds after the previous one.
    pub fn update(&mut self, event: &FrameEvent, dt: f32) {
        self.load_database_pose(event.frame);
        if event.jumped_from.is_some() {
            // The offset takes the displayed pose onto the destination pose.
            for j in 0..self.in_t.len() {
                self.offset_t[j] = self.local_translations[j] - self.in_t[j];
                self.offset_v[j] = self.velocities[j] - self.in_v[j];
                self.offset_r[j] = shortest(self.local_rotations[j] * self.in_r[j].inverse());
                self.offset_w[j] = self.angular_velocities[j] - self.in_w[j];
            }
        }
        for j in 0..self.in_t.len() {
            decay_spring(
                &mut self.offset_t[j],
                &mut self.offset_v[j],
                self.halflife,
                dt,
            );
            decay_spring_rotation(
                &mut self.offset_r[j],
                &mut self.offset_w[j],
                self.halflife,
                dt,
            );
            self.local_translations[j] = self.in_t[j] + self.offset_t[j];
            self.velocities[j] = self.in_v[j] + self.offset_v[j];
            self.local_rotations[j] = (self.offset_r[j] * self.in_r[j]).normalize();
            self.angular_velocities[j] = self.in_w[j] + self.offset_w[j];
        }
        forward_kinematics(
            &self.db.skeleton.parents,
            &self.local_translations,
            &self.local_rotations,
            &mut self.world_positions,
            &mut self.world_rotations,
        );
        for j in 0..self.world_positions.len() {
            self.world_positions[j] =
                event.root_position + event.root_rotation * self.world_positions[j];
            self.world_rotations[j] = event.root_rotation * self.world_rotations[j];
        }
        if self.foot_lock {
            let contacts = self.db.contacts[event.frame];
            for side in 0..2 {
                self.lock_foot(side, contacts[side], dt);
            }
        }
    }

    /// Holds a planted foot where it landed (horizontally) and bends the leg to reach it.
    fn lock_foot(&mut self, side: usize, contact: bool, dt: f32) {
        let [hip, knee, foot] = self.legs[side];
        let animated = self.world_positions[foot];
        let lock = &mut self.locks[side];
        let horizontal = |v: Vec3| Vec3::new(v.x, 0.0, v.z);
        // The foot shown is planted when the frame says so, or when the blended foot is down
        // and slow anyway (right after a jump into a frame whose foot is already lifting).
        let low = animated.y - self.db.foot_ground[side] < self.contact_height;
        let slow = match (lock.last_animated, dt > 0.0) {
            (Some(last), true) => horizontal(animated - last).length() / dt < self.contact_speed,
            _ => false,
        };
        lock.last_animated = Some(animated);
        let contact = contact || (low && slow);
        // A lock holds until the foot has lifted (not merely when the frame shown says so:
        // after a jump that frame may have the foot in the air while the blended foot is
        // still down), or until the leg would have to stretch too far.
        let lifted = !contact && animated.y - self.db.foot_ground[side] >= self.contact_height;
        if lock.locked
            && (lifted || horizontal(lock.position - animated).length() > self.unlock_radius)
        {
            // Let go without a pop: the lock's offset decays from here.
            lock.locked = false;
            lock.offset = horizontal(lock.position - animated);
            lock.offset_velocity = Vec3::ZERO;
        }
        if !lock.locked && contact {
            lock.locked = true;
            lock.position = animated + lock.offset;
        }
        let target = if lock.locked {
            Vec3::new(lock.position.x, animated.y, lock.position.z)
        } else {
            decay_spring(
                &mut lock.offset,
                &mut lock.offset_velocity,
                self.halflife,
                dt,
            );
            animated + lock.offset
        };
        if (target - animated).length_squared() < 1e-10 {
            return;
        }
        let (wp, wr) = (&mut self.world_positions, &mut self.world_rotations);
        let (hip_local, knee_local) = two_bone(
            wp[hip],
            wp[knee],
            wp[foot],
            target,
            wr[hip],
            wr[knee],
            self.local_rotations[hip],
            self.local_rotations[knee],
        );
        let parent = self.db.skeleton.parents[hip].map_or(Quat::IDENTITY, |p| wr[p]);
        wr[hip] = parent * hip_local;
        wr[knee] = wr[hip] * knee_local;
        wp[knee] = wp[hip] + wr[hip] * self.local_translations[knee];
        let reached = wp[knee] + wr[knee] * self.local_translations[foot];
        // The foot keeps its world orientation; what hangs below it moves with it.
        let shift = reached - wp[foot];
        wp[foot] = reached;
        for &j in &self.below_feet[side] {
            wp[j] += shift;
        }
    }

    /// World positions of the left and right foot joints.
    pub fn feet(&self) -> [Vec3; 2] {
        let r = &self.db.skeleton.roles;
        [
            self.world_positions[r.left_foot],
            self.world_positions[r.right_foot],
        ]
    }
}
