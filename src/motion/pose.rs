//! Full-pose synthesis: the inertialized local pose of every joint and its world positions.
//!
//! When playback jumps, the difference between the pose being shown and the destination pose
//! (and of their velocities) becomes an offset that decays with a critically damped spring, so
//! the jump never pops (Bollo's inertialization, as in Holden's motion-matching demo). Top-level
//! joints are stored relative to the character root, so the root is blended too.
//!
//! Blending moves planted feet, so (as in games) feet that are down are then held where they
//! landed and the legs reach them with two-bone IK; when a foot lifts, the hold's offset
//! decays with the same spring. A held foot can be farther from the hips than the animated leg
//! is long (the blend was carrying the foot elsewhere), so the whole body is lowered just
//! enough for both legs to reach, up to a limit ([`FootHold::max_body_lowering_m`]); beyond
//! it the foot rises a little (a heel coming up), and beyond that it is dragged. Which feet
//! are held depends on the data (`motion.foot_hold`): every foot that is down when the
//! database's contacts are clean, only planted ones when its feet also move on the ground
//! (mocap heel strikes), since holding those would stretch the legs.

use crate::motion::database::{forward_kinematics, Database};
use crate::motion::envelope::{feet_of, foot_heights, FeetJoints, SPEED_MARGIN};
use crate::motion::ik::two_bone;
use crate::motion::matching::FrameEvent;
use crate::motion::settings::{BlendVelocity, FootHold, MotionConfig};
use crate::motion::spring::{decay_spring, decay_spring_rotation, shortest, shrinking_velocity};
use glam::{Quat, Vec3};
use std::sync::Arc;

/// Legs are not stretched straighter than this fraction of their length: a straight knee
/// snaps in IK.
const LEG_REACH_FRACTION: f32 = 0.995;

/// How long after a jump (in blend half-lives) the feet are kept below the two clips': by
/// then the offset is a sixteenth of what it was.
const CEILING_HALFLIVES: f32 = 4.0;

/// The blend, the body's lowering and the legs' IK keep each joint under this share of the
/// speed the envelope allows (its fastest in the clips, with the meter's margin).
const SPEED_HEADROOM: f32 = 0.97;

/// A foot brought down from above the database's highest is brought this far (m) under it,
/// so that the leg's IK, exact to a fraction of a millimetre, leaves it inside.
const CEILING_SLACK_M: f32 = 0.001;

/// Where leg `side`'s IK would put it: its hip's and knee's world rotations and its knee's and
/// foot's world positions.
#[derive(Debug, Clone, Copy)]
struct LegPose {
    hip_rotation: Quat,
    knee_rotation: Quat,
    knee: Vec3,
    foot: Vec3,
}

/// A held foot the leg cannot reach rises up to this far (m) above where the animation has it
/// before it is dragged, as a heel comes up when the body passes over the foot: a foot
/// dragged along the floor is the slide an eye catches first.
const HEEL_RISE_M: f32 = 0.02;

/// One foot's lock: where it is held while planted, how far it is raised to stay within the
/// leg's reach, and the offset that decays after.
#[derive(Debug, Clone, Copy, Default)]
struct FootLock {
    locked: bool,
    position: Vec3,
    rise: f32,
    offset: Vec3,
    offset_velocity: Vec3,
}

/// The blend's offsets of every joint: translation, its velocity, rotation, its velocity.
struct Offsets {
    t: Vec<Vec3>,
    v: Vec<Vec3>,
    r: Vec<Quat>,
    w: Vec<Vec3>,
}

impl Offsets {
    /// No offset on any of `n` joints.
    fn zero(n: usize) -> Self {
        Self {
            t: vec![Vec3::ZERO; n],
            v: vec![Vec3::ZERO; n],
            r: vec![Quat::IDENTITY; n],
            w: vec![Vec3::ZERO; n],
        }
    }

    fn clear(&mut self) {
        self.t.fill(Vec3::ZERO);
        self.v.fill(Vec3::ZERO);
        self.r.fill(Quat::IDENTITY);
        self.w.fill(Vec3::ZERO);
    }

    fn copy_from(&mut self, other: &Self) {
        self.t.copy_from_slice(&other.t);
        self.v.copy_from_slice(&other.v);
        self.r.copy_from_slice(&other.r);
        self.w.copy_from_slice(&other.w);
    }
}

/// Tracks the displayed pose frame by frame.
pub struct PoseTracker {
    db: Arc<Database>,
    halflife: f32,
    blend_velocity: BlendVelocity,
    foot_lock: bool,
    /// `motion.foot_ceiling`, the foot and toe joints of each foot, and while a jump is blended
    /// the frame the clip jumped from shows now (to its last) and the time since the jump.
    foot_ceiling: bool,
    feet: FeetJoints,
    jump_source: Option<usize>,
    since_jump_s: f32,
    /// `motion.foot_hold` resolved for the database: hold feet whose database foot moves on the
    /// ground too (`Down`), or not (`Planted`).
    hold: FootHold,
    max_lowering: f32,
    contact_height: f32,
    locks: [FootLock; 2],
    /// How far the whole body is lowered so both legs reach their held feet (m), and its rate:
    /// it eases back up with the blend spring.
    lowering: Vec3,
    lowering_velocity: Vec3,
    /// Length of each leg (hip to knee to foot, m), a little short of straight.
    leg_reach: [f32; 2],
    /// Up-leg, knee, foot joints of each leg, and the joints below each foot.
    legs: [[usize; 3]; 2],
    /// The way each knee bends (its front), in the knee's own frame, from the clips.
    knee_bends: [Vec3; 2],
    below_feet: [Vec<usize>; 2],
    /// Each foot's toe joint, which stays down while its heel rises.
    toes: [Option<usize>; 2],
    /// The blend's offsets now.
    offsets: Offsets,
    /// The offsets before this frame's decay, kept to decay them again by less time
    /// ([`Self::blend_within_envelope`]), and the blended world pose of the last frame and of
    /// this one (before the body's lowering and the feet's IK), which joint speeds are
    /// measured from.
    offsets_before: Offsets,
    blended_before: Vec<Vec3>,
    blended_now: Vec<Vec3>,
    /// Each leg's knee and foot as last shown (after the IK), which the next frame's IK keeps
    /// within the envelope's speeds ([`Self::reach`]).
    legs_shown_before: [[Vec3; 2]; 2],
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

/// The direction leg `[up_leg, knee, foot]` bends its knee to, in the knee's frame: where the
/// knee stands off the line from hip to ankle, summed over (up to 2,000 of) the clips' frames,
/// so bent legs count most. Zero for a leg the clips never bend.
fn knee_bend(db: &Database, [_, knee, foot]: [usize; 3]) -> Vec3 {
    let stride = (db.frame_count() / 2000).max(1);
    let mut sum = Vec3::ZERO;
    for frame in (0..db.frame_count()).step_by(stride) {
        let (t, r) = db.pose(frame);
        // In the up-leg's frame: the knee at its offset, the ankle below it.
        let ankle = t[knee] + r[knee] * t[foot];
        let along = ankle.normalize_or_zero();
        let off_line = t[knee] - along * t[knee].dot(along);
        sum += r[knee].inverse() * off_line;
    }
    sum.normalize_or_zero()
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
        let toes = [r.left_toe, r.right_toe];
        let hold = db.foot_hold(config.foot_hold);
        // Bone lengths from the first frame's local offsets (they do not change).
        let (rest, _) = db.pose(0);
        let leg_reach = legs.map(|[_, knee, foot]| {
            LEG_REACH_FRACTION * (rest[knee].length() + rest[foot].length())
        });
        let knee_bends = legs.map(|leg| knee_bend(&db, leg));
        Self {
            halflife: config.blend_halflife_s,
            blend_velocity: config.blend_velocity,
            foot_lock: config.foot_lock,
            foot_ceiling: config.foot_ceiling,
            feet: feet_of(&db),
            jump_source: None,
            since_jump_s: 0.0,
            hold,
            max_lowering: hold.max_body_lowering_m(),
            contact_height: config.contact_height_m,
            locks: [FootLock::default(); 2],
            lowering: Vec3::ZERO,
            lowering_velocity: Vec3::ZERO,
            leg_reach,
            legs,
            knee_bends,
            below_feet,
            toes,
            db,
            offsets: Offsets::zero(n),
            offsets_before: Offsets::zero(n),
            blended_before: vec![Vec3::ZERO; n],
            blended_now: vec![Vec3::ZERO; n],
            legs_shown_before: [[Vec3::ZERO; 2]; 2],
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
        self.offsets.clear();
        self.locks = [FootLock::default(); 2];
        self.jump_source = None;
        self.lowering = Vec3::ZERO;
        self.lowering_velocity = Vec3::ZERO;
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
        self.follow_jump_source(event, dt);
        if event.jumped_from.is_some() {
            // The offset takes the displayed pose onto the destination pose.
            for j in 0..self.in_t.len() {
                self.offsets.t[j] = self.local_translations[j] - self.in_t[j];
                self.offsets.v[j] = self.velocities[j] - self.in_v[j];
                self.offsets.r[j] = shortest(self.local_rotations[j] * self.in_r[j].inverse());
                self.offsets.w[j] = self.angular_velocities[j] - self.in_w[j];
                if self.blend_velocity == BlendVelocity::Shrink {
                    let (t, r) = (self.offsets.t[j], self.offsets.r[j].to_scaled_axis());
                    self.offsets.v[j] = shrinking_velocity(t, self.offsets.v[j], self.halflife);
                    self.offsets.w[j] = shrinking_velocity(r, self.offsets.w[j], self.halflife);
                }
            }
        }
        self.blend_within_envelope(event, dt);
        let excess = self.feet_above_ceiling(event.frame);
        if self.foot_lock {
            let mut targets = [0, 1].map(|side| self.hold_foot(side, event, dt));
            for side in 0..2 {
                targets[side].y -= excess[side];
            }
            self.lower_body(&targets, dt);
            for (side, target) in targets.iter_mut().enumerate() {
                self.raise_out_of_reach(side, target);
            }
            for (side, target) in targets.into_iter().enumerate() {
                self.reach(side, target, dt);
                self.keep_toe_down(side);
            }
        } else {
            for side in (0..2).filter(|&side| excess[side] > 0.0) {
                let foot = self.world_positions[self.legs[side][2]];
                self.reach(side, foot - Vec3::Y * excess[side], dt);
            }
        }
        for side in 0..2 {
            let [_, knee, foot] = self.legs[side];
            self.legs_shown_before[side] = [self.world_positions[knee], self.world_positions[foot]];
        }
        std::mem::swap(&mut self.blended_before, &mut self.blended_now);
    }

    /// Decays the blend's offsets by `dt` and poses the body. Where that would move a joint
    /// faster than any clip moves it (the envelope's fastest, with the meter's margin), the
    /// offsets decay by half that time instead, a quarter, or not at all this frame: the
    /// blend waits while the clip itself moves fast, rather than adding its own speed to it.
    fn blend_within_envelope(&mut self, event: &FrameEvent, dt: f32) {
        let checked = dt > 0.0;
        if checked {
            self.offsets_before.copy_from(&self.offsets);
        }
        for share in [1.0, 0.5, 0.25, 0.0] {
            if share < 1.0 {
                self.offsets.copy_from(&self.offsets_before);
            }
            self.blend(event, share * dt);
            if !checked || !self.blend_too_fast(dt) {
                break;
            }
        }
        self.blended_now.copy_from_slice(&self.world_positions);
    }

    /// Decays the offsets by `dt` and writes the blended pose, local and world.
    fn blend(&mut self, event: &FrameEvent, dt: f32) {
        for j in 0..self.in_t.len() {
            decay_spring(
                &mut self.offsets.t[j],
                &mut self.offsets.v[j],
                self.halflife,
                dt,
            );
            decay_spring_rotation(
                &mut self.offsets.r[j],
                &mut self.offsets.w[j],
                self.halflife,
                dt,
            );
            self.local_translations[j] = self.in_t[j] + self.offsets.t[j];
            self.velocities[j] = self.in_v[j] + self.offsets.v[j];
            self.local_rotations[j] = (self.offsets.r[j] * self.in_r[j]).normalize();
            self.angular_velocities[j] = self.in_w[j] + self.offsets.w[j];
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
    }

    /// The farthest (m) joint `j` may move in `dt` seconds: the clips' fastest, with the
    /// meter's margin, less [`SPEED_HEADROOM`].
    fn allowed_move(&self, j: usize, dt: f32) -> f32 {
        SPEED_HEADROOM * SPEED_MARGIN * self.db.envelope().max_joint_speed[j] * dt
    }

    /// Whether a joint of the blended pose moved faster than the envelope allows since the
    /// last frame's blended pose, `dt` seconds ago.
    fn blend_too_fast(&self, dt: f32) -> bool {
        (self.world_positions.iter().zip(&self.blended_before))
            .enumerate()
            .any(|(j, (p, q))| p.distance_squared(*q) > self.allowed_move(j, dt).powi(2))
    }

    /// Keeps `jump_source` on the frame the clip jumped from would show now, for
    /// [`CEILING_HALFLIVES`] blend half-lives after a jump.
    fn follow_jump_source(&mut self, event: &FrameEvent, dt: f32) {
        let next = |db: &Database, f: usize| (f + 1).min(db.clip(f).end - 1);
        if let Some(from) = event.jumped_from {
            self.jump_source = Some(next(&self.db, from));
            self.since_jump_s = 0.0;
        } else if let Some(source) = self.jump_source {
            self.since_jump_s += dt;
            self.jump_source = (self.since_jump_s < CEILING_HALFLIVES * self.halflife)
                .then(|| next(&self.db, source));
        }
    }

    /// How far (m) each foot of the blended pose must come down: to just under the highest
    /// the database ever lifts that foot (a blend that adds two clips' offsets can lift it
    /// higher), and with `motion.foot_ceiling`, while a jump is blended, to the higher of the
    /// clip jumped from and the one jumped to at this frame. 0 where it is under both.
    fn feet_above_ceiling(&self, frame: usize) -> [f32; 2] {
        let envelope = self.db.envelope();
        let shown = foot_heights(&self.feet, &self.world_positions);
        let source = self.jump_source.filter(|_| self.foot_ceiling);
        [0, 1].map(|side| {
            let highest = envelope.max_foot_height[side];
            let mut above = if shown[side] > highest {
                shown[side] - highest + CEILING_SLACK_M
            } else {
                0.0
            };
            if let Some(source) = source {
                let heights = &envelope.frame_foot_heights;
                let ceiling = heights[frame][side].max(heights[source][side]);
                above = above.max(shown[side] - ceiling);
            }
            above
        })
    }

    /// Where foot `side` should be shown: held in place while it is down (within
    /// `contact_height_m` of its ground level), else where the animation has it plus the decaying
    /// offset of the last hold. A held foot moves only as the database's own foot moves on the
    /// ground at this frame (`planted_steps`), and only while that foot is no higher than the
    /// one shown: a foot shown lower than the database's (a blend) is nearer the ground, and
    /// stays. So blending never drags a planted foot, and a database whose feet creep keeps
    /// that. The hold lets go when the foot lifts.
    fn hold_foot(&mut self, side: usize, event: &FrameEvent, dt: f32) -> Vec3 {
        let animated = self.world_positions[self.legs[side][2]];
        let ground = self.db.foot_ground[side];
        let database_height = self.db.foot_heights[event.frame][side];
        let moving_on_ground =
            self.db.low_feet[event.frame][side] && !self.db.contacts[event.frame][side];
        let down = animated.y - ground < self.contact_height
            && !(self.hold == FootHold::Planted && moving_on_ground);
        let lock = &mut self.locks[side];
        if lock.locked && !down {
            // Let go without a pop: the lock's offset decays from here.
            lock.locked = false;
            lock.offset = (lock.position - animated).with_y(lock.rise);
            lock.rise = 0.0;
            lock.offset_velocity = Vec3::ZERO;
        }
        if lock.locked {
            if dt > 0.0 && animated.y >= database_height {
                lock.position += event.root_rotation * self.db.planted_steps[event.frame][side];
            }
        } else if down {
            lock.locked = true;
            lock.position = animated + lock.offset;
        }
        if lock.locked {
            Vec3::new(lock.position.x, animated.y, lock.position.z)
        } else {
            decay_spring(
                &mut lock.offset,
                &mut lock.offset_velocity,
                self.halflife,
                dt,
            );
            animated + lock.offset
        }
    }

    /// Raises held foot `side`'s `target` (up to [`HEEL_RISE_M`]) where the leg, with the body
    /// lowered, still cannot reach it, so the foot stays where it is held; the rise is kept
    /// for the offset the hold lets go with.
    fn raise_out_of_reach(&mut self, side: usize, target: &mut Vec3) {
        let lock = &mut self.locks[side];
        lock.rise = 0.0;
        if !lock.locked {
            return;
        }
        let hip = self.world_positions[self.legs[side][0]];
        let reach = self.leg_reach[side];
        let d = *target - hip;
        let across = d.x * d.x + d.z * d.z;
        if d.length_squared() <= reach * reach || across >= reach * reach {
            return;
        }
        // The height at which the target is `reach` from the hip, above it.
        let reachable = hip.y - (reach * reach - across).sqrt();
        lock.rise = (reachable - target.y).clamp(0.0, HEEL_RISE_M);
        target.y += lock.rise;
    }

    /// Turns foot `side` (and what hangs below it) about its ankle so that its toe stays as
    /// low as the animation has it while the heel is raised ([`Self::raise_out_of_reach`],
    /// and the rise's offset after the hold lets go): a heel rise, not a hovering foot.
    fn keep_toe_down(&mut self, side: usize) {
        let lock = &self.locks[side];
        let rise = if lock.locked {
            lock.rise
        } else {
            lock.offset.y.max(0.0)
        };
        let Some(toe) = self.toes[side].filter(|_| rise > 1e-5) else {
            return;
        };
        let foot = self.legs[side][2];
        let ankle = self.world_positions[foot];
        let to_toe = self.world_positions[toe] - ankle;
        let turn = Quat::from_rotation_arc(
            to_toe.normalize_or_zero(),
            (to_toe - Vec3::Y * rise).normalize_or_zero(),
        );
        self.world_rotations[foot] = (turn * self.world_rotations[foot]).normalize();
        for &j in &self.below_feet[side] {
            self.world_positions[j] = ankle + turn * (self.world_positions[j] - ankle);
            self.world_rotations[j] = (turn * self.world_rotations[j]).normalize();
        }
    }

    /// Lowers the whole body just enough that both legs reach their feet' `targets` (a held
    /// foot can be farther from the hips than the animation's leg is long), at most
    /// `max_lowering`, easing back up with the blend spring once it need not be lowered.
    fn lower_body(&mut self, targets: &[Vec3; 2], dt: f32) {
        let mut needed = 0f32;
        for (side, target) in targets.iter().enumerate() {
            let hip = self.world_positions[self.legs[side][0]];
            let reach = self.leg_reach[side];
            let d = *target - hip;
            let across = (d.x * d.x + d.z * d.z).min(reach * reach);
            // Lower the hip until the target is `reach` away, if the target is below it.
            let drop = -d.y - (reach * reach - across).sqrt();
            needed = needed.max(drop);
        }
        let needed = needed.min(self.max_lowering);
        let before = self.lowering.y;
        decay_spring(
            &mut self.lowering,
            &mut self.lowering_velocity,
            self.halflife,
            dt,
        );
        let needed = if dt > 0.0 {
            needed.min(before + self.deepest_lowering_step(dt))
        } else {
            needed
        };
        if needed > self.lowering.y {
            self.lowering = Vec3::new(0.0, needed, 0.0);
            self.lowering_velocity = Vec3::ZERO;
        }
        if self.lowering.y > 1e-5 {
            for p in &mut self.world_positions {
                p.y -= self.lowering.y;
            }
        }
    }

    /// How much deeper (m) the body can be lowered this frame than last (`dt` seconds ago)
    /// with no joint of the blended pose moving faster than the envelope allows: lowering by
    /// `d` moves joint `j` by `e - d Y`, with `e` its blend's move, so `d` is at most
    /// `e.y + sqrt(limit^2 - e.x^2 - e.z^2)` for every joint.
    fn deepest_lowering_step(&self, dt: f32) -> f32 {
        let mut deepest = f32::INFINITY;
        for (j, (now, then)) in self
            .blended_now
            .iter()
            .zip(&self.blended_before)
            .enumerate()
        {
            let e = *now - *then;
            let limit = self.allowed_move(j, dt);
            let room = (limit * limit - e.x * e.x - e.z * e.z).max(0.0).sqrt();
            deepest = deepest.min(e.y + room);
        }
        deepest
    }

    /// Bends leg `side` (two-bone IK) so its foot reaches `target`, if it is not there. A held
    /// foot the leg cannot reach is dragged: the hold moves to where the foot got.
    ///
    /// A leg near straight turns its knee far for a small change in reach, so when a foot held
    /// out of reach lets go, or a target sweeps past the hip, the knee could swing faster than
    /// any clip moves it. Then the foot goes half the way from where it was last shown, a
    /// quarter, or stays (`dt` seconds after the last frame); the target is there to follow
    /// next frame.
    fn reach(&mut self, side: usize, target: Vec3, dt: f32) {
        let foot = self.legs[side][2];
        if (target - self.world_positions[foot]).length_squared() < 1e-10 {
            return;
        }
        let mut pose = self.solve_leg(side, target);
        if dt > 0.0 && self.leg_too_fast(side, &pose, dt) {
            let from = self.legs_shown_before[side][1];
            for share in [0.5, 0.25, 0.0] {
                pose = self.solve_leg(side, from.lerp(target, share));
                if !self.leg_too_fast(side, &pose, dt) {
                    break;
                }
            }
        }
        self.pose_leg(side, &pose);
    }

    /// Leg `side`'s two-bone IK towards `target`, bending its knee to its front.
    fn solve_leg(&self, side: usize, target: Vec3) -> LegPose {
        let [hip, knee, foot] = self.legs[side];
        let (wp, wr) = (&self.world_positions, &self.world_rotations);
        let (hip_local, knee_local) = two_bone(
            wp[hip],
            wp[knee],
            wp[foot],
            target,
            wr[knee] * self.knee_bends[side],
            wr[hip],
            wr[knee],
            self.local_rotations[hip],
            self.local_rotations[knee],
        );
        let parent = self.db.skeleton.parents[hip].map_or(Quat::IDENTITY, |p| wr[p]);
        let hip_rotation = parent * hip_local;
        let knee_rotation = hip_rotation * knee_local;
        let knee_position = wp[hip] + hip_rotation * self.local_translations[knee];
        LegPose {
            hip_rotation,
            knee_rotation,
            knee: knee_position,
            foot: knee_position + knee_rotation * self.local_translations[foot],
        }
    }

    /// Whether `pose` moves leg `side`'s knee or foot faster than the clips ever move them
    /// (with the blend's headroom) since they were last shown, `dt` seconds ago.
    fn leg_too_fast(&self, side: usize, pose: &LegPose, dt: f32) -> bool {
        let [_, knee, foot] = self.legs[side];
        let [knee_before, foot_before] = self.legs_shown_before[side];
        let too_far =
            |p: Vec3, q: Vec3, j: usize| p.distance_squared(q) > self.allowed_move(j, dt).powi(2);
        too_far(pose.knee, knee_before, knee) || too_far(pose.foot, foot_before, foot)
    }

    /// Shows leg `side` as `pose`; the foot keeps its world orientation and what hangs below
    /// it moves with it. A held foot's hold moves to where the foot got.
    fn pose_leg(&mut self, side: usize, pose: &LegPose) {
        let [hip, knee, foot] = self.legs[side];
        let (wp, wr) = (&mut self.world_positions, &mut self.world_rotations);
        wr[hip] = pose.hip_rotation;
        wr[knee] = pose.knee_rotation;
        wp[knee] = pose.knee;
        let shift = pose.foot - wp[foot];
        wp[foot] = pose.foot;
        for &j in &self.below_feet[side] {
            wp[j] += shift;
        }
        let lock = &mut self.locks[side];
        if lock.locked {
            lock.position = Vec3::new(pose.foot.x, lock.position.y, pose.foot.z);
        }
    }

    /// How far (m) the body is lowered now so the legs reach held feet.
    pub fn body_lowering_m(&self) -> f32 {
        self.lowering.y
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
