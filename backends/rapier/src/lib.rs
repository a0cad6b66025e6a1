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
//!   rule and nothing else (no parent–child exclusion, like the MJCF export's
//!   `filterparent="disable"`), except that bodies welded by a fixed joint never collide;
//! - `state()` carries a whole-world snapshot so `set_state` reproduces runs bit for bit
//!   (see [`snapshot`]).
//! - no speed caps: Rapier's default 400 m/s linear clamp is off, so a body falls as ½gt²
//!   for as long as it falls; a step is `Unstable` only when the state is non-finite, a joint
//!   is impossibly fast or far out of range, or a body gained ½·(100 m/s)² of mechanical
//!   energy per kg (½v² − g·x) since the last restore — which no free fall ever does.

mod convert;
mod dynamics;
mod model;
mod readout;
mod sim;
pub mod snapshot;
mod tuning;

pub use sim::RapierSimulator;
pub use tuning::{IterationMapping, RapierTuning};
