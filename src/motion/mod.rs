//! Motion matching: BVH, skeleton, features, search, playback. Knows nothing of RL.

pub mod bvh;
pub mod sliding;
pub mod synth;
