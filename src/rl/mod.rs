//! Reinforcement learning: environment boundary, networks, PPO, checkpoints.
//!
//! - [`env`]: the [`Env`](env::Env) trait tasks implement.
//! - [`config`]: `[policy]`, `[ppo]`, `[checkpoint]` sections.
//! - [`networks`]: Gaussian policy, value net, conv encoder ([`init`], [`activation`]).
//! - [`mixture`]: choosing one component of a mixture policy.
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

pub mod activation;
pub mod backend;
pub mod bench;
pub mod checkpoint;
pub mod config;
pub mod env;
pub mod error;
pub mod gradients;
pub mod imitation;
pub mod init;
pub mod loss;
pub mod mixture;
pub mod networks;
pub mod normalizer;
pub mod point_mass;
pub mod ppo;
pub mod rollout;
pub mod run_lock;
pub mod seeding;
pub mod teacher_memory;
pub mod train;

pub use bench::{bench_ppo, BenchPpoOptions, BenchPpoReport};
pub use checkpoint::{inspect, load_policy, InspectReport, LoadedPolicy};
pub use config::{
    Activation, CheckpointConfig, EncoderConfig, PolicyConfig, PpoConfig, TeacherFollows,
};
pub use error::RlError;
pub use point_mass::{PointMass, PointMassConfig};
pub use train::{train, TrainSetup, TrainSummary};
