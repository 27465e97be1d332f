//! Reinforcement learning: environment boundary, networks, PPO, checkpoints.

pub mod env;
