//! inhand: engine-independent learning of in-hand object reorientation.
//!
//! The facade re-exports the member crates and knows which physics backends were compiled in
//! (cargo features `rapier`, the default, and `mujoco`).
//!
//! # Example
//!
//! Pick a compiled-in backend by name and build a scene through its factory, without naming
//! the engine:
//!
//! ```
//! use inhand::assets::{shadow_hand_scene, HandOptions};
//! use inhand::backends::{compiled_backends, default_backend, factory};
//!
//! let name = default_backend();
//! assert!(compiled_backends().contains(&name));
//! let make_sim = factory(name)?;
//! let sim = make_sim(&shadow_hand_scene(&HandOptions::default()))?;
//! assert_eq!(sim.backend_name(), name);
//! assert_eq!(sim.layout().num_actuators(), 20);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(missing_docs)]

// The CLI's modules name the library `inhand::`, as the binary they were written for does.
extern crate self as inhand;

pub mod backends;
/// The `inhand` command line's subcommands, in the library so that other front ends (the
/// Python package's distributed trainer) run them with the same options and run directories.
#[allow(missing_docs)]
pub mod cli;
pub mod compare;
pub mod envs;
pub mod scenes;

pub use inhand_assets as assets;
pub use inhand_core as core;
pub use inhand_learners as learners;
#[cfg(feature = "mujoco")]
pub use inhand_mujoco as mujoco;
pub use inhand_nn as nn;
#[cfg(feature = "rapier")]
pub use inhand_rapier as rapier;
pub use inhand_tasks as tasks;
