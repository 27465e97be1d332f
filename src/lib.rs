//! mmrl: a deep-RL policy steering motion matching.
//!
//! Layers, from the bottom up:
//! - [`motion`]: BVH, skeleton, 27-d features, nearest-neighbour search, inertialized
//!   motion-matching playback, the synthetic database. Knows nothing of RL.
//! - [`tasks`]: the goal and obstacle tasks and the scripted (gamepad-like) controller,
//!   built on `motion`, exposed to learning through [`rl::env::Env`].
//! - [`rl`]: networks, PPO, rollouts, checkpoints. Uses tasks only through the `Env` trait.
//! - [`output`]: files that show a recorded rollout (BVH, JSON, an HTML viewer, PNG plots).
//! - [`config`] and the `mmrl` binary wire them together; [`validate`] and [`atomic_file`]
//!   serve every layer.

// Index loops read like the math they implement (matrices, per-joint arrays).
#![allow(clippy::needless_range_loop)]

pub mod atomic_file;
pub mod config;
pub mod export;
pub mod motion;
pub mod output;
pub mod policy;
pub mod profile;
pub mod rl;
pub mod runtime;
pub mod tasks;
pub mod validate;
