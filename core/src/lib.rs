//! Engine-agnostic core of inhand.
//!
//! Data flows one way: a [`scene::Scene`] (built by `inhand-assets` or by the user) is compiled
//! by a backend into its engine's native model and driven through the [`simulator::Simulator`]
//! trait. Tasks and learners only ever see that trait and the [`env::VecEnv`] trait; nothing in
//! this crate names a physics engine.

#[cfg(feature = "conformance")]
pub mod conformance;
pub mod env;
pub mod error;
pub mod geometry;
pub mod inertia;
pub mod kinematics;
pub mod layout;
pub mod math;
pub mod overrides;
pub mod scene;
pub mod simulator;
pub mod state;
pub mod trajectory;

pub use error::{SceneError, SimError};
pub use layout::ModelLayout;
pub use math::{Pose, Twist};
pub use scene::Scene;
pub use simulator::{Contact, DynamicsParams, Simulator, StepReport};
pub use state::{BallJointState, FreeBodyState, SimState};

/// Re-exported so downstream crates use the same glam version as the scene types.
pub use glam;
