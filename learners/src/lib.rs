//! Learners: PPO (MLP and GRU actor-critics), online DAgger, checkpoints, metrics.
//!
//! Everything consumes an `inhand_core::env::VecEnv` and never names a physics engine. The
//! networks, kernels and sparse conv engine are `inhand-nn`'s; this crate holds the algorithms
//! and the run I/O around them.
//!
//! # Example
//!
//! A config is the paper's table plus `key=value` overrides; `validate` refuses values out of
//! their domain:
//!
//! ```
//! use inhand_learners::{Config, NetworkKind};
//!
//! let cfg = Config::default().with_overrides(&["num_envs=16", "network.kind=gru"])?;
//! cfg.validate()?;
//! assert_eq!(cfg.network.kind, NetworkKind::Gru);
//! assert_eq!(cfg.rollout_steps_for(NetworkKind::Gru), 50);
//!
//! let bad = Config { num_envs: 0, ..Config::default() };
//! assert!(bad.validate().is_err());
//! # Ok::<(), inhand_learners::LearnError>(())
//! ```

#![warn(missing_docs)]

pub mod agent;
pub mod bench_support;
pub mod checkpoint;
pub mod cluster;
pub mod config;
mod dagger;
pub mod device;
pub mod distributions;
mod error;
pub mod eval;
pub mod metrics;
mod normalizer;
pub mod optim;
pub mod plot;
pub mod ppo;
mod progress;
pub mod rollout;
pub mod run_dir;
pub mod runner;
mod vision_dagger;
pub mod vision_student;

pub use candle_core::Device;
pub use config::{Config, NetworkConfig, PpoConfig, StudentConfig, UpdateConfig};
pub use dagger::Dagger;
pub use error::{LearnError, Result};
pub use inhand_nn::NetworkKind;
pub use normalizer::RunningNorm;
pub use ppo::Ppo;
pub use vision_dagger::{VisionDagger, VisionTiming};
pub use vision_student::VisionStudent;
