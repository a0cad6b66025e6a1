//! Rapier backend for inhand.
//!
//! [`RapierSimulator`] compiles a [`inhand_core::Scene`] into a rapier3d 0.36 world: the
//! jointed tree becomes reduced-coordinate multibodies (impulse joints cannot hold a hand of
//! 10 g links together), loose objects become ordinary dynamic bodies, and every mass property
//! comes from the scene (colliders have zero density). Rapier works in f32; the boundary
//! converts to the core's f64.
//!
//! Semantics shared with the other backends (see the core's scene docs):
//! - revolute joints are multibody revolute joints (coordinate in rad), prismatic joints
//!   multibody prismatic joints (coordinate in m), both about/along the joint frame's x axis;
//! - position actuators: `τ = clamp(kp·(target − q) − kd·q̇, ±force_limit)`, evaluated at the
//!   start of each physics step and applied as a generalized joint force (a torque pair about a
//!   hinge, a force pair along a slide at one point); while the force is inside its limit the
//!   `kd` term is integrated implicitly through Rapier's per-DoF damping, as MuJoCo's
//!   `implicitfast` integrates a position actuator's `kv` (an explicit `−kd·q̇` diverges once
//!   `kd·dt` exceeds twice the joint's inertia, as an arm's `kd` = 40 N·m·s/rad does on a
//!   shoulder turning the upright arm, 0.027 kg·m², at dt = 1/120 s);
//! - a free body with bodies jointed to it (a floating base) is the free root of their
//!   multibody;
//! - couplings: the spring-damper tendon of `JointCoupling`, same evaluation;
//! - joint damping (implicit), armature and friction loss: Rapier's native per-DoF multibody
//!   terms, which mean what MuJoCo's `damping`, `armature` and `frictionloss` mean;
//! - contacts: friction combined by the maximum, no restitution, collision groups by the AND
//!   rule, and the scene's body-pair rule ([`inhand_core::scene::BodyFilter`]: bodies welded
//!   together never collide, nor do the pairs of `Scene::collision_excludes`), through a
//!   contact-pair hook on the colliders that need it;
//! - `state()` carries a whole-world snapshot so `set_state` reproduces runs bit for bit
//!   (see [`snapshot`]).
//! - no speed caps: Rapier's default 400 m/s linear clamp is off, so a body falls as ½gt²
//!   for as long as it falls; a step is `Unstable` only when the state is non-finite, a joint
//!   is impossibly fast or far out of range, or a body gained ½·(100 m/s)² of mechanical
//!   energy per kg (½v² − g·x) since the last restore — which no free fall ever does.
//!
//! # Example
//!
//! A 0.1 kg ball dropped from 1 m (`falling_ball_scene` comes from `inhand_core::conformance`,
//! behind inhand-core's `conformance` feature) falls `½·g·t²`:
//!
//! ```
//! use inhand_core::conformance::falling_ball_scene;
//! use inhand_core::Simulator;
//! use inhand_rapier::RapierSimulator;
//!
//! let scene = falling_ball_scene();
//! let mut sim = RapierSimulator::new(&scene)?;
//! let ball = sim.layout().body("ball")?;
//! let z0_m = sim.body_pose(ball).position_m.z;
//! for _ in 0..10 {
//!     sim.step()?;
//! }
//! let t_s = sim.time_s();
//! let fallen_m = z0_m - sim.body_pose(ball).position_m.z;
//! assert!((fallen_m - 0.5 * 9.81 * t_s * t_s).abs() < 0.01);
//! # Ok::<(), inhand_core::SimError>(())
//! ```

#![warn(missing_docs)]

mod contact_filter;
mod convert;
mod dynamics;
mod model;
mod rapier_api;
mod readout;
mod sim;
pub mod snapshot;
mod tuning;

pub use sim::RapierSimulator;
pub use tuning::{IterationMapping, RapierTuning};

/// Which rapier3d this crate was compiled against: the crate published on crates.io (what a
/// dependent crate outside this repository gets), or this repository's patched fast path
/// (`scripts/setup.sh`; see `docs/backends.md`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RapierBuild {
    /// rapier3d 0.36.1 as published. The velocity-product forces are Rapier's own linearized
    /// implicit ones ([`RapierTuning::implicit_coriolis`] is always `true`).
    Published,
    /// rapier3d 0.36.1 with the patches of `patches/rapier3d-0.36.1/`.
    Patched {
        /// How many patches the series has.
        patches: &'static str,
        /// SHA-256 of the patch files concatenated in name order.
        digest: &'static str,
    },
}

impl RapierBuild {
    /// Whether the patched fast path is compiled in.
    pub fn is_patched(self) -> bool {
        matches!(self, RapierBuild::Patched { .. })
    }
}

impl std::fmt::Display for RapierBuild {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RapierBuild::Published => write!(f, "rapier3d 0.36.1 (published)"),
            RapierBuild::Patched { patches, digest } => write!(
                f,
                "rapier3d 0.36.1 (patched: {patches} patches of patches/rapier3d-0.36.1, series {})",
                &digest[..digest.len().min(12)]
            ),
        }
    }
}

/// The rapier3d of this build.
#[cfg(inhand_rapier_patched)]
pub const RAPIER_BUILD: RapierBuild = RapierBuild::Patched {
    patches: env!("INHAND_RAPIER_PATCH_COUNT"),
    digest: env!("INHAND_RAPIER_PATCH_DIGEST"),
};
/// The rapier3d of this build.
#[cfg(not(inhand_rapier_patched))]
pub const RAPIER_BUILD: RapierBuild = RapierBuild::Published;
