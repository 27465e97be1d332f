//! Reinforcement learning: environment boundary, networks, PPO, checkpoints.
//!
//! - [`env`]: the [`Env`](env::Env) trait tasks implement.
//! - its config sections (`[policy]`, `[ppo]`, `[checkpoint]`) are in [`crate::config::learning`].
//! - [`networks`]: Gaussian policy, value net, conv encoder ([`init`], [`activation`]).
//! - [`normalizer`]: running observation / reward statistics.
//! - [`ppo`]: the algorithm, top to bottom.
//! - [`train`]: the run driver (progress, metrics.csv, checkpoints, resume).
//! - [`run_lock`]: one training per run folder.
//! - [`checkpoint`]: saving, loading ([`load_policy`]) and [`inspect`].
//! - [`point_mass`]: a tiny built-in env for tests.
//! - [`bench`]: update throughput.
//! - [`teacher_memory`]: earlier rollouts' taught states, for the teacher term.
//! - [`imitation`]: how closely the network can fit its teacher, without PPO.
//! - [`backend`]: the device choice.

#[cfg(feature = "train")]
pub mod activation;
#[cfg(feature = "train")]
pub mod backend;
#[cfg(feature = "train")]
pub mod bench;
#[cfg(feature = "train")]
pub mod checkpoint;
#[cfg(feature = "train")]
pub mod chooser;
pub mod env;
#[cfg(feature = "train")]
pub mod error;
#[cfg(feature = "train")]
pub mod export;
#[cfg(feature = "train")]
pub mod gradients;
#[cfg(feature = "train")]
pub mod imitation;
#[cfg(feature = "train")]
pub mod init;
#[cfg(feature = "train")]
pub mod loss;
#[cfg(feature = "train")]
pub mod networks;
pub mod normalizer;
pub mod point_mass;
#[cfg(feature = "train")]
pub mod ppo;
#[cfg(feature = "train")]
pub mod rollout;
#[cfg(feature = "train")]
pub mod run_lock;
#[cfg(feature = "train")]
pub mod seeding;
#[cfg(feature = "train")]
pub mod teacher_memory;
#[cfg(feature = "train")]
pub mod train;

pub use crate::config::learning::{
    Activation, CheckpointConfig, EncoderConfig, PolicyConfig, PpoConfig, TeacherFollows,
};
#[cfg(feature = "train")]
pub use bench::{bench_ppo, BenchPpoOptions, BenchPpoReport};
#[cfg(feature = "train")]
pub use checkpoint::{inspect, load_policy, InspectReport, LoadedPolicy};
#[cfg(feature = "train")]
pub use error::RlError;
pub use point_mass::{PointMass, PointMassConfig};
#[cfg(feature = "train")]
pub use train::{train, TrainSetup, TrainSummary};
