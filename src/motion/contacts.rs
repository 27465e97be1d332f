//! Where the clips' feet touch the ground: each foot's ground level, the frames it is low
//! and planted on, how far a low foot moves, and the clips' own foot sliding (built once
//! with the database).

use crate::motion::database::{velocity, Clip};
use crate::motion::settings::MotionConfig;
use crate::motion::sliding::{ground_level, SlidingMeter};
use glam::{Quat, Vec3};

/// What the feet do: their ground levels, when they are low and planted, how far a low foot
/// moves, and the clips' own foot sliding.
pub(super) struct FootContacts {
    pub ground: [f32; 2],
    pub raw_sliding_cm_per_s: f32,
    pub low: Vec<[bool; 2]>,
    pub contacts: Vec<[bool; 2]>,
    pub low_moving_fraction: f32,
    pub planted_steps: Vec<[Vec3; 2]>,
}

pub(super) fn foot_contacts(
    clips: &[Clip],
    feet: &[[Vec3; 2]],
    clip_of: &[u32],
    root_rotations: &[Quat],
    fps: f32,
    config: &MotionConfig,
) -> FootContacts {
    let dt = 1.0 / fps;
    let frames = feet.len();
    let foot_ground =
        [0, 1].map(|s| ground_level(&mut feet.iter().map(|f| f[s].y).collect::<Vec<_>>()));
    let mut meter = SlidingMeter::new(foot_ground);
    for clip in clips {
        meter.cut();
        for f in &feet[clip.start..clip.end] {
            meter.add(*f, dt);
        }
    }
    let left_feet: Vec<Vec3> = feet.iter().map(|f| f[0]).collect();
    let right_feet: Vec<Vec3> = feet.iter().map(|f| f[1]).collect();

    // Low feet: within the contact height of their ground level. Planted: low and slow.
    let low: Vec<[bool; 2]> = feet
        .iter()
        .map(|f| [0, 1].map(|s| f[s].y - foot_ground[s] < config.contact_height_m))
        .collect();
    let contacts: Vec<[bool; 2]> = (0..frames)
        .map(|i| {
            let clip = &clips[clip_of[i] as usize];
            [0, 1].map(|s| {
                let foot: &[Vec3] = if s == 0 { &left_feet } else { &right_feet };
                let v = velocity(foot, i, clip, dt);
                low[i][s] && (v.x * v.x + v.z * v.z).sqrt() < config.contact_speed_m_per_s
            })
        })
        .collect();

    // How often the clips' low feet move faster than a planted foot: clean synthetic
    // contacts almost never, mocap heel strikes and toe-offs often.
    let low_frames = low.iter().flatten().filter(|&&l| l).count();
    let low_moving = (0..frames)
        .flat_map(|i| [0, 1].map(|s| low[i][s] && !contacts[i][s]))
        .filter(|&m| m)
        .count();
    let planted_steps = (0..frames)
        .map(|i| {
            let clip = &clips[clip_of[i] as usize];
            [0, 1].map(|s| {
                if i == clip.start || !low[i][s] || !low[i - 1][s] {
                    return Vec3::ZERO;
                }
                (root_rotations[i].inverse() * (feet[i][s] - feet[i - 1][s])).with_y(0.0)
            })
        })
        .collect();
    FootContacts {
        ground: foot_ground,
        raw_sliding_cm_per_s: meter.cm_per_s(),
        low,
        contacts,
        low_moving_fraction: low_moving as f32 / low_frames.max(1) as f32,
        planted_steps,
    }
}
