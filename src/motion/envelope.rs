//! What a database spans: its envelope of motion — how fast each joint moves and how high
//! each foot rises anywhere in its clips — with a meter of the shown frames that leave it,
//! and the range of its trajectory features (the queries that mean something).
//!
//! Playback shows database frames blended after each jump; a blend that overshoots (a
//! velocity offset carried on for a few frames) shows motion no clip has: a foot kicked up,
//! a joint faster than any in the data. The meter counts such frames, so a change to the
//! blend can be judged by the motion it shows, not only by the task it serves.

use crate::motion::database::{forward_kinematics, Database};
use crate::motion::features::{POSE_DIM, TRAJECTORY_DIM};
use glam::{Quat, Vec3};

/// The smallest and largest value of each trajectory number (normalized) over the
/// searchable frames: the range of queries that mean something, as a policy's action
/// bounds. A query beyond it matches the same frames as one on its edge.
pub fn trajectory_bounds(db: &Database) -> ([f32; TRAJECTORY_DIM], [f32; TRAJECTORY_DIM]) {
    let mut low = [f32::INFINITY; TRAJECTORY_DIM];
    let mut high = [f32::NEG_INFINITY; TRAJECTORY_DIM];
    for &frame in &db.searchable {
        let trajectory = &db.features[frame as usize][POSE_DIM..];
        for k in 0..TRAJECTORY_DIM {
            low[k] = low[k].min(trajectory[k]);
            high[k] = high[k].max(trajectory[k]);
        }
    }
    (low, high)
}

/// A joint faster than this multiple of its fastest in the clips counts as beyond them.
pub const SPEED_MARGIN: f32 = 1.1;
/// The worst frames a meter keeps.
pub const WORST_FRAMES: usize = 5;

/// The largest joint speeds and foot heights in the database's clips.
#[derive(Debug, Clone, PartialEq)]
pub struct Envelope {
    /// Per joint, its fastest world speed between two consecutive frames of a clip (m/s).
    pub max_joint_speed: Vec<f32>,
    /// Per foot (left, right), the highest its foot or toe joint rises above the ground (m).
    pub max_foot_height: [f32; 2],
    /// Per database frame, each foot's height (the higher of its foot and toe joints, m).
    pub frame_foot_heights: Vec<[f32; 2]>,
}

impl Envelope {
    /// Measures every frame of every clip of `db` (world poses by forward kinematics).
    pub fn of(db: &Database) -> Envelope {
        let joints = db.joint_count();
        let mut envelope = Envelope {
            max_joint_speed: vec![0.0; joints],
            max_foot_height: [0.0; 2],
            frame_foot_heights: vec![[0.0; 2]; db.frame_count()],
        };
        let mut world = WorldPose::new(joints);
        let mut previous = vec![Vec3::ZERO; joints];
        for clip in &db.clips {
            for frame in clip.start..clip.end {
                world.of_frame(db, frame);
                if frame > clip.start {
                    for j in 0..joints {
                        let speed = (world.positions[j] - previous[j]).length() * db.fps;
                        envelope.max_joint_speed[j] = envelope.max_joint_speed[j].max(speed);
                    }
                }
                let heights = foot_heights(&feet_of(db), &world.positions);
                envelope.frame_foot_heights[frame] = heights;
                for side in 0..2 {
                    envelope.max_foot_height[side] =
                        envelope.max_foot_height[side].max(heights[side]);
                }
                previous.copy_from_slice(&world.positions);
            }
        }
        envelope
    }
}

/// World positions of a database frame.
struct WorldPose {
    positions: Vec<Vec3>,
    rotations: Vec<Quat>,
}

impl WorldPose {
    fn new(joints: usize) -> Self {
        Self {
            positions: vec![Vec3::ZERO; joints],
            rotations: vec![Quat::IDENTITY; joints],
        }
    }

    fn of_frame(&mut self, db: &Database, frame: usize) {
        let (t, r) = db.pose(frame);
        forward_kinematics(
            &db.skeleton.parents,
            t,
            r,
            &mut self.positions,
            &mut self.rotations,
        );
        let (root, turn) = (db.root_positions[frame], db.root_rotations[frame]);
        for p in &mut self.positions {
            *p = root + turn * *p;
        }
    }
}

/// The foot and toe joints of each foot (left, right).
pub(crate) type FeetJoints = [[Option<usize>; 2]; 2];

pub(crate) fn feet_of(db: &Database) -> FeetJoints {
    let roles = &db.skeleton.roles;
    [
        [Some(roles.left_foot), roles.left_toe],
        [Some(roles.right_foot), roles.right_toe],
    ]
}

/// How high each foot is: the higher of its foot and toe joints.
pub(crate) fn foot_heights(feet: &FeetJoints, positions: &[Vec3]) -> [f32; 2] {
    feet.map(|pair| {
        pair.iter()
            .flatten()
            .map(|&j| positions[j].y)
            .fold(f32::NEG_INFINITY, f32::max)
    })
}

/// A shown frame beyond the envelope, and what it was showing.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BeyondFrame {
    /// The episode (counted from 0 at the meter's first frame) and its frame shown.
    pub episode: u64,
    pub frame: u64,
    /// The database frame it plays, and how many frames earlier the last jump landed.
    pub database_frame: usize,
    pub frames_since_jump: Option<u32>,
    /// The joint furthest beyond its speed limit and its speed over that limit (1.0: at the
    /// limit), or the foot furthest above its highest and by how much (m).
    pub joint: String,
    pub speed_ratio: f32,
    pub foot_above_m: f32,
}

/// Counts the shown frames beyond a database's envelope.
#[derive(Debug, Clone)]
pub struct EnvelopeMeter {
    envelope: Envelope,
    feet: FeetJoints,
    names: Vec<String>,
    previous: Vec<Vec3>,
    has_previous: bool,
    /// Episodes begun (cuts) and frames shown in the current one.
    episodes: u64,
    episode_frames: u64,
    pub frames: u64,
    pub beyond: u64,
    frames_since_jump: Option<u32>,
    /// The worst frames so far, worst first (by speed ratio, then foot height).
    pub worst: Vec<BeyondFrame>,
    /// The last frame beyond the envelope.
    pub last: Option<BeyondFrame>,
}

impl EnvelopeMeter {
    /// A meter against `db`'s envelope.
    pub fn new(db: &Database) -> Self {
        let envelope = db.envelope().clone();
        let joints = envelope.max_joint_speed.len();
        Self {
            envelope,
            feet: feet_of(db),
            names: db.skeleton.names.clone(),
            previous: vec![Vec3::ZERO; joints],
            has_previous: false,
            episodes: 0,
            episode_frames: 0,
            frames: 0,
            beyond: 0,
            frames_since_jump: None,
            worst: Vec::with_capacity(WORST_FRAMES + 1),
            last: None,
        }
    }

    /// The next shown frame is not continuous with the last (a new episode).
    pub fn cut(&mut self) {
        if self.has_previous {
            self.episodes += 1;
        }
        self.has_previous = false;
        self.episode_frames = 0;
        self.frames_since_jump = None;
    }

    /// Measures one shown frame: world `positions` of database frame `frame`, `dt` after the
    /// previous one, `jumped` when playback jumped to it.
    pub fn add(&mut self, positions: &[Vec3], frame: usize, jumped: bool, dt: f32) {
        self.frames_since_jump = if jumped {
            Some(0)
        } else {
            self.frames_since_jump.map(|n| n + 1)
        };
        let (mut worst_joint, mut worst_ratio) = (0, 0.0f32);
        if self.has_previous && dt > 0.0 {
            for (j, (p, q)) in positions.iter().zip(&self.previous).enumerate() {
                let limit = SPEED_MARGIN * self.envelope.max_joint_speed[j];
                let ratio = (*p - *q).length() / dt / limit.max(1e-3);
                if ratio > worst_ratio {
                    (worst_joint, worst_ratio) = (j, ratio);
                }
            }
        }
        let heights = foot_heights(&self.feet, positions);
        let above = [0, 1].map(|s| heights[s] - self.envelope.max_foot_height[s]);
        let foot_above_m = above[0].max(above[1]);
        self.previous.copy_from_slice(positions);
        self.has_previous = true;
        self.frames += 1;
        self.episode_frames += 1;
        if worst_ratio <= 1.0 && foot_above_m <= 0.0 {
            return;
        }
        self.beyond += 1;
        let foot = if above[0] >= above[1] { 0 } else { 1 };
        let joint = if worst_ratio > 1.0 {
            worst_joint
        } else {
            self.feet[foot][0].expect("every foot has its joint")
        };
        let beyond = BeyondFrame {
            episode: self.episodes,
            frame: self.episode_frames - 1,
            database_frame: frame,
            frames_since_jump: self.frames_since_jump,
            joint: self.names[joint].clone(),
            speed_ratio: worst_ratio,
            foot_above_m: foot_above_m.max(0.0),
        };
        self.keep_worst(beyond.clone());
        self.last = Some(beyond);
    }

    fn keep_worst(&mut self, frame: BeyondFrame) {
        let key = |f: &BeyondFrame| f.speed_ratio.max(1.0) + f.foot_above_m;
        let at = self.worst.partition_point(|w| key(w) >= key(&frame));
        if at < WORST_FRAMES {
            self.worst.insert(at, frame);
            self.worst.truncate(WORST_FRAMES);
        }
    }

    /// Frames beyond the envelope per minute of shown motion at `fps`.
    pub fn per_minute(&self, fps: f32) -> f32 {
        let minutes = self.frames as f32 / fps / 60.0;
        if minutes > 0.0 {
            self.beyond as f32 / minutes
        } else {
            0.0
        }
    }
}
