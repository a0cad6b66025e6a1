//! Engine-agnostic core of inhand.
//!
//! Data flows one way: a [`scene::Scene`] (built by `inhand-assets` or by the user) is compiled
//! by a backend into its engine's native model and driven through the [`simulator::Simulator`]
//! trait. Tasks and learners only ever see that trait and the [`env::VecEnv`] trait; nothing in
//! this crate names a physics engine.
//!
//! # Example
//!
//! A one-link pendulum: a 1 kg bob 0.3 m below a hinge about the world y axis.
//!
//! ```
//! use inhand_core::glam::{DQuat, DVec3};
//! use inhand_core::math::Pose;
//! use inhand_core::scene::{Actuator, Body, Geom, Inertial, Joint, RevoluteJoint, Shape};
//! use inhand_core::{ModelLayout, Scene};
//!
//! let mut scene = Scene::new("pendulum");
//! let bob = DVec3::new(0.0, 0.0, -0.3);
//! scene.add_body(Body {
//!     name: "link".into(),
//!     parent: None,
//!     pose_in_parent: Pose::IDENTITY,
//!     joint: Joint::Revolute(RevoluteJoint {
//!         name: "hinge".into(),
//!         axis: DVec3::Y,
//!         range_rad: Some([-1.5, 1.5]),
//!         damping_nm_s_per_rad: 0.01,
//!         armature_kg_m2: 0.0,
//!         friction_loss_nm: 0.0,
//!     }),
//!     geoms: vec![Geom::new(
//!         "bob",
//!         Shape::Sphere { radius_m: 0.05 },
//!         Pose::from_position(bob),
//!         1.0,
//!     )],
//!     inertial: Inertial {
//!         mass_kg: 1.0,
//!         com_m: bob,
//!         principal_inertia_kg_m2: DVec3::splat(1e-3),
//!         principal_axes: DQuat::IDENTITY,
//!     },
//!     sites: Vec::new(),
//! });
//! scene.actuators.push(Actuator {
//!     name: "servo".into(),
//!     joint: "hinge".into(),
//!     kp_nm_per_rad: 5.0,
//!     kd_nm_s_per_rad: 0.1,
//!     force_limit_nm: 2.0,
//!     target_range_rad: [-1.5, 1.5],
//!     tendon: Vec::new(),
//! });
//! scene.validate()?;
//!
//! let layout = ModelLayout::new(&scene);
//! assert_eq!(layout.joint_names, ["hinge"]);
//! assert_eq!(layout.actuator_joints, [0]);
//! assert_eq!(layout.geom("bob")?, 0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(missing_docs)]

pub mod atomic_file;
pub mod comparison;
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
pub mod rng;
pub mod scene;
pub mod simulator;
pub mod state;
pub mod stop;
pub mod strict_json;
pub mod trajectory;

pub use error::{SceneError, SimError};
pub use layout::ModelLayout;
pub use math::{Pose, Twist};
pub use scene::Scene;
pub use simulator::{Contact, DynamicsParams, Simulator, StepReport};
pub use state::{BallJointState, FreeBodyState, SimState};

/// Re-exported so downstream crates use the same glam version as the scene types.
pub use glam;
