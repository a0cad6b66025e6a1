//! Vectorized environments written once against `inhand_core::Simulator` and `VecEnv`.
//! Nothing here names a physics engine: a `SimulatorFactory` passed in by the caller builds
//! the simulators.
//!
//! # Example
//!
//! Gymnasium's Pendulum-v1, four instances, one step with a 0.5 N·m torque on each:
//!
//! ```
//! use inhand_core::env::VecEnv;
//! use inhand_tasks::pendulum::PendulumVecEnv;
//!
//! let mut env = PendulumVecEnv::new(4, 0)?;
//! let full = env.spec().space("full")?;
//! env.step(&[0.5; 4])?;
//! assert_eq!(env.observations(full).len(), 4 * 3); // [cos θ, sin θ, θ̇] per instance
//! assert!(env.rewards().iter().all(|&r| r <= 0.0)); // a cost, never positive
//! # Ok::<(), inhand_core::env::EnvError>(())
//! ```

#![warn(missing_docs)]

pub mod config;
mod control;
pub mod curriculum;
pub mod down_air;
pub mod down_table;
mod error;
pub mod evaluation;
pub mod goal_curriculum;
pub mod goals;
pub mod grasp;
mod instance;
pub mod lift;
mod object_points;
pub mod observation;
pub mod pendulum;
pub mod points_env;
pub mod randomization;
mod reward;
mod scene_setup;
mod spawn;
pub mod state_bank;
pub mod throughput;
pub mod up;
pub mod vec_env;
pub mod vision_rig;
mod worker_pool;

pub use config::{PointsConfig, TaskConfig, TaskKind};
pub use error::TaskError;
pub use inhand_core::simulator::SimulatorFactory;
pub use instance::Instance;
pub use reward::{LiftReward, ReorientReward};
pub use vec_env::{
    EnvStats, HandVecEnv, FULL_GOAL_ERROR_SPACE, FULL_SPACE, POINTS_SPACE, REDUCED_SPACE,
};
