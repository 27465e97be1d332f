//! The built-in synthetic locomotion database, so that motion matching works with no
//! download.
//!
//! Each clip is made in stages, one per file: a steering script ([`clips`], [`control`]) is
//! integrated into a root trajectory ([`trajectory`]); the gait cycle follows its speed
//! ([`gait`]); footsteps are planted along it ([`footsteps`]) and the feet move between them
//! ([`foot`]); the pelvis moves over them ([`pelvis`]) and the body is posed around it with
//! leg IK ([`pose`], [`ik`]), then written as BVH channels ([`encode`]) on the skeleton of
//! [`skeleton`].
//!
//! ```
//! let clips = mmrl::motion::synth::generate();
//! let seconds: f32 = clips.iter().map(|c| c.bvh.frame_count() as f32 * c.bvh.frame_time).sum();
//! assert!(seconds >= 600.0);
//! ```

mod clips;
mod control;
mod encode;
mod foot;
mod footsteps;
mod gait;
mod ik;
mod math;
mod noise;
mod pelvis;
mod pose;
mod skeleton;
mod trajectory;

use crate::motion::source::SourceClip;
use noise::Idle;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use trajectory::Trajectory;

/// Frames per second of every clip.
pub const FPS: f32 = 30.0;
/// Simulated before and after each clip and cut off, so that it starts and ends mid-motion.
const RUN_UP_SECONDS: f32 = 3.0;

/// The whole database, about 14 minutes at 30 fps, as database clips: metres, Y up, the
/// character's left = +X, each starting over the origin facing +Z. Deterministic: same output
/// every call.
pub fn generate() -> Vec<SourceClip> {
    clips::all()
        .iter()
        .map(|spec| SourceClip {
            name: spec.name.clone(),
            bvh: encode::to_bvh(&animate(spec).0, 1.0 / FPS),
        })
        .collect()
}

/// A clip's frames, and where its feet were meant to be in each.
fn animate(spec: &clips::ClipSpec) -> (Vec<pose::Pose>, Vec<[foot::FootPose; 2]>) {
    let dt = 1.0 / FPS;
    let frames = (control::duration(&spec.segments) * FPS).round() as usize;
    let run_up = (RUN_UP_SECONDS * FPS) as usize;
    let count = run_up + frames + run_up;
    let mut traj = Trajectory::integrate(&spec.segments, -RUN_UP_SECONDS, count, dt);
    traj.recentre(run_up);
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let gait = gait::Gait::new(&traj, rng.random());
    let contacts = [0, 1].map(|side| footsteps::plan(&traj, &gait, side));
    let feet = [0, 1].map(|side| foot::track(&contacts[side], &contacts[1 - side], &traj, &gait));
    let idle = Idle::new(&mut rng, traj.start, count as f32 * dt);
    let pelvis = pelvis::track(&traj, &gait, &idle, &feet);
    let clip = run_up..run_up + frames;
    clip.map(|i| {
        let f = [feet[0][i], feet[1][i]];
        (pose::pose(&traj, &gait, &idle, i, &pelvis[i], f), f)
    })
    .unzip()
}

#[cfg(test)]
mod tests {
    use super::*;
    use skeleton::{FOOT, TOE};

    /// Through the whole pipeline and the BVH encoding, forward kinematics puts the ankles
    /// and toes where the foot planner meant them.
    #[test]
    fn encoded_clips_put_the_feet_where_planned() {
        for spec in clips::all().iter().step_by(3) {
            let (poses, planned) = animate(spec);
            let bvh = encode::to_bvh(&poses, 1.0 / FPS);
            for (f, feet) in planned.iter().enumerate() {
                let world = bvh.world_positions(f);
                for side in 0..2 {
                    let foot = feet[side];
                    let toe = foot.ankle + foot.rotation() * bvh.joints[TOE[side]].offset;
                    let err = (world[FOOT[side]] - foot.ankle)
                        .length()
                        .max((world[TOE[side]] - toe).length());
                    assert!(err < 1e-3, "{} frame {f} side {side}: {err} m", spec.name);
                }
            }
        }
    }
}
