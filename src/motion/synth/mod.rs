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

use crate::motion::bvh::Bvh;
use noise::Noise;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use trajectory::Trajectory;

/// Frames per second of every clip.
pub const FPS: f32 = 30.0;
/// Simulated before and after each clip and cut off, so that it starts and ends mid-motion.
const RUN_UP_SECONDS: f32 = 3.0;

/// One clip of the synthetic database: metres, Y up, the character facing +Z at the start
/// and standing on the origin's ground.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthClip {
    pub name: String,
    pub bvh: Bvh,
}

/// The whole database, about 14 minutes at 30 fps. Deterministic: same output every call.
pub fn generate() -> Vec<SynthClip> {
    clips::all().iter().map(make).collect()
}

fn make(spec: &clips::ClipSpec) -> SynthClip {
    let dt = 1.0 / FPS;
    let frames = (control::duration(&spec.segments) * FPS).round() as usize;
    let run_up = (RUN_UP_SECONDS * FPS) as usize;
    let mut traj = Trajectory::integrate(
        &spec.segments,
        -RUN_UP_SECONDS,
        run_up + frames + run_up,
        dt,
    );
    traj.recentre(run_up);
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let gait = gait::Gait::new(&traj, rng.random());
    let feet = [0, 1].map(|side| foot::track(&footsteps::plan(&traj, &gait, side), &traj, &gait));
    let seconds = traj.len() as f32 * dt;
    let idle = pelvis::Idle {
        shift: Noise::new(&mut rng, traj.start, seconds, 2.5),
        look: Noise::new(&mut rng, traj.start, seconds, 3.0),
        lean: Noise::new(&mut rng, traj.start, seconds, 4.0),
    };
    let pelvis = pelvis::track(&traj, &gait, &idle, &feet);
    let poses: Vec<pose::Pose> = (run_up..run_up + frames)
        .map(|i| pose::pose(&traj, &gait, &idle, i, &pelvis[i], [feet[0][i], feet[1][i]]))
        .collect();
    SynthClip {
        name: spec.name.clone(),
        bvh: encode::to_bvh(&poses, dt),
    }
}
