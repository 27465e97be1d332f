//! Motion matching: BVH, skeleton, features, search, playback. Knows nothing of RL.

pub mod block_search;
pub mod bvh;
pub mod contacts;
pub mod database;
pub mod envelope;
pub mod features;
pub mod ik;
pub mod jump_unit;
pub mod matching;
pub mod pca;
pub mod pose;
pub mod search;
pub mod settings;
pub mod skeleton;
pub mod sliding;
pub mod source;
pub mod spring;
pub mod synth;
