//! The frames one control step plays, kept for the game to show one by one.

use crate::motion::database::Database;
use crate::motion::matching::FrameEvent;
use crate::motion::pose::PoseTracker;
use glam::{Quat, Vec3};

/// One frame of the character: its root, and every joint's local transform (the top joint's
/// relative to the root).
#[derive(Debug, Clone, PartialEq)]
pub struct PoseFrame {
    pub database_frame: usize,
    pub root_position: Vec3,
    pub root_rotation: Quat,
    pub local_rotations: Vec<Quat>,
    pub local_translations: Vec<Vec3>,
}

impl PoseFrame {
    pub fn new(joints: usize) -> Self {
        Self {
            database_frame: 0,
            root_position: Vec3::ZERO,
            root_rotation: Quat::IDENTITY,
            local_rotations: vec![Quat::IDENTITY; joints],
            local_translations: vec![Vec3::ZERO; joints],
        }
    }

    pub fn copy_from(&mut self, other: &PoseFrame) {
        self.database_frame = other.database_frame;
        self.root_position = other.root_position;
        self.root_rotation = other.root_rotation;
        self.local_rotations.copy_from_slice(&other.local_rotations);
        self.local_translations
            .copy_from_slice(&other.local_translations);
    }

    /// `from` blended towards `to` by `t` in [0, 1]: positions straight, rotations along the
    /// shorter arc; the database frame is the nearer one's.
    pub fn blend(&mut self, from: &PoseFrame, to: &PoseFrame, t: f32) {
        self.database_frame = if t < 0.5 {
            from.database_frame
        } else {
            to.database_frame
        };
        self.root_position = from.root_position.lerp(to.root_position, t);
        self.root_rotation = from.root_rotation.slerp(to.root_rotation, t);
        let rotations = from.local_rotations.iter().zip(&to.local_rotations);
        for (out, (a, b)) in self.local_rotations.iter_mut().zip(rotations) {
            *out = a.slerp(*b, t);
        }
        let translations = from.local_translations.iter().zip(&to.local_translations);
        for (out, (a, b)) in self.local_translations.iter_mut().zip(translations) {
            *out = a.lerp(*b, t);
        }
    }

    /// Database frame `frame` as it stands, at the given root.
    pub fn set_from_database(&mut self, db: &Database, frame: usize, root: Vec3, rotation: Quat) {
        let (t, r) = db.pose(frame);
        self.database_frame = frame;
        self.root_position = root;
        self.root_rotation = rotation;
        self.local_translations.copy_from_slice(t);
        self.local_rotations.copy_from_slice(r);
    }

    fn set(&mut self, event: &FrameEvent, pose: &PoseTracker) {
        self.database_frame = event.frame;
        self.root_position = event.root_position;
        self.root_rotation = event.root_rotation;
        self.local_rotations.copy_from_slice(&pose.local_rotations);
        self.local_translations
            .copy_from_slice(&pose.local_translations);
    }
}

/// The frames of the last control step, in slots allocated once.
pub(super) struct FrameBuffer {
    frames: Vec<PoseFrame>,
    len: usize,
}

impl FrameBuffer {
    pub fn new(capacity: usize, joints: usize) -> Self {
        Self {
            frames: vec![PoseFrame::new(joints); capacity],
            len: 0,
        }
    }

    pub fn clear(&mut self) {
        self.len = 0;
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn get(&self, i: usize) -> &PoseFrame {
        &self.frames[i.min(self.len.saturating_sub(1))]
    }

    pub fn push(&mut self, event: &FrameEvent, pose: &PoseTracker) {
        if self.len == self.frames.len() {
            self.frames.push(self.frames[0].clone());
        }
        self.frames[self.len].set(event, pose);
        self.len += 1;
    }
}
