//! inhand: engine-independent learning of in-hand object reorientation.
//!
//! The facade re-exports the member crates and knows which physics backends were compiled in
//! (cargo features `rapier`, the default, and `mujoco`).

pub mod backends;
pub mod compare;
pub mod envs;
pub mod fuzz;
pub mod points_env;
pub mod scenes;
pub mod vision;

pub use inhand_assets as assets;
pub use inhand_core as core;
#[cfg(feature = "mujoco")]
pub use inhand_mujoco as mujoco;
#[cfg(feature = "rapier")]
pub use inhand_rapier as rapier;
