//! The backend contract as executable checks: every [`Simulator`] implementation runs this one
//! suite from its own crate's tests (enable the `conformance` feature of `inhand-core` as a
//! dev-dependency).
//!
//! ```ignore
//! // backends/<engine>/tests/conformance.rs
//! fn factory(scene: &Scene) -> Result<Box<dyn Simulator>, SimError> {
//!     Ok(Box::new(MyEngineSimulator::new(scene)?))
//! }
//! inhand_core::conformance_tests!(factory);
//! ```
//!
//! [`conformance_tests!`](crate::conformance_tests) expands to one `#[test]` per entry of
//! [`CHECKS`] (so failures are reported one by one and run in parallel); [`run_all`] runs them
//! in sequence. Every check builds its scenes from the core's own [`Scene`] types, panics with a
//! message naming the backend on failure, and prints what it measured.
//!
//! The contract, check by check:
//! - [`basics_match_the_scene`]: layout, initial state, time, step report, gravity and
//!   dynamics read back as the scene says.
//! - [`state_round_trip_is_bit_exact`]: `state()` after `set_state(s)` is `s`, bit for bit, and
//!   the steps after a restore (on the same or a fresh simulator) are bit-identical to the
//!   steps that followed `state()`.
//! - [`cold_restore_is_deterministic`]: a state with an empty `engine_cache` restores to the
//!   same run every time, on any instance (its free-body twists read back to within 1e-12
//!   relative, everything else bit for bit).
//! - [`restored_states_are_validated`]: [`SimState::validate`]'s rule (lengths, finiteness,
//!   quaternion norm within [`QUATERNION_NORM_TOLERANCE`], target ranges) gives typed errors,
//!   a rejected state leaves the simulator untouched, and accepted near-unit quaternions are
//!   normalized.
//! - [`inputs_are_validated`]: actuator targets, gravity and dynamics parameters are checked
//!   (typed errors, nothing changed on error).
//! - [`gravity_changes_take_effect`]: `set_gravity` changes a free fall from the next step,
//!   survives `set_state`, and zero gravity holds a body still.
//! - [`dynamics_changes_take_effect`]: joint damping, body mass (with inertia) and geom
//!   friction set through `set_dynamics` change the motion as documented and survive
//!   `set_state`.
//! - [`resting_box_reports_contacts`]: a box on a plane reports plane–box contacts with unit
//!   vertical normals, small depths and a total normal force ≈ m·g (also after a mass change),
//!   and none once lifted clear.
//! - [`blow_ups_are_unstable`]: absurd velocities and a diverging servo end in
//!   `SimError::Unstable`, never in a panic or an `Ok` step with non-finite numbers; a
//!   `set_state` afterwards recovers bit-exactly.
//! - [`prismatic_joints_follow_the_scene`]: a slide is a coordinate in metres (body origin
//!   at `q·axis`, velocity `q̇·axis`), its servo force moves it alone and tracks the target,
//!   and its state replays bit for bit.
//! - [`ball_joints_follow_the_scene`]: a ball joint's state (rotation from the rest frame,
//!   body-frame angular velocity) reads back as set and moves the bodies accordingly; a
//!   spherical pendulum keeps its swing plane and its small-angle period (2 %), its damping
//!   removes energy, and its states replay bit for bit (warm) and deterministically (cold).
//! - [`simulators_are_send`]: a simulator moves to another thread and keeps stepping there
//!   (plus the compile-time bound, [`assert_send`]).

use std::time::Instant;

use glam::{DQuat, DVec3};

use crate::error::SimError;
use crate::layout::ModelLayout;
use crate::math::{rotation_distance_rad, Pose, Twist};
use crate::scene::{
    Actuator, Body, FreeJoint, Geom, Inertial, Joint, JointCoupling, PhysicsOptions, RevoluteJoint,
    Scene, Shape,
};
use crate::simulator::{Contact, DynamicsParams, Simulator};
use crate::state::{SimState, QUATERNION_NORM_TOLERANCE};

/// Builds a backend's simulator for a scene.
pub type Factory<'a> = &'a dyn Fn(&Scene) -> Result<Box<dyn Simulator>, SimError>;

/// One named check of the contract.
pub type Check = fn(Factory);

/// Every check, in the order [`run_all`] runs them.
pub const CHECKS: &[(&str, Check)] = &[
    ("basics_match_the_scene", basics_match_the_scene),
    (
        "state_round_trip_is_bit_exact",
        state_round_trip_is_bit_exact,
    ),
    (
        "cold_restore_is_deterministic",
        cold_restore_is_deterministic,
    ),
    (
        "restored_states_are_validated",
        restored_states_are_validated,
    ),
    ("inputs_are_validated", inputs_are_validated),
    ("gravity_changes_take_effect", gravity_changes_take_effect),
    ("dynamics_changes_take_effect", dynamics_changes_take_effect),
    ("resting_box_reports_contacts", resting_box_reports_contacts),
    ("blow_ups_are_unstable", blow_ups_are_unstable),
    (
        "prismatic_joints_follow_the_scene",
        prismatic_joints_follow_the_scene,
    ),
    ("ball_joints_follow_the_scene", ball_joints_follow_the_scene),
    ("constraints_hold", constraints_hold),
    ("simulators_are_send", simulators_are_send),
];

/// Runs every check in sequence, printing each one's wall time. Panics at the first failure.
pub fn run_all(factory: Factory) {
    for (name, check) in CHECKS {
        let start = Instant::now();
        check(factory);
        println!(
            "conformance::{name}: ok in {:.3} s",
            start.elapsed().as_secs_f64()
        );
    }
}

/// One `#[test]` per conformance check, for a factory given as a path to a
/// `fn(&Scene) -> Result<Box<dyn Simulator>, SimError>`.
#[macro_export]
macro_rules! conformance_tests {
    ($factory:path) => {
        $crate::conformance_tests!(@each $factory;
            basics_match_the_scene,
            state_round_trip_is_bit_exact,
            cold_restore_is_deterministic,
            restored_states_are_validated,
            inputs_are_validated,
            gravity_changes_take_effect,
            dynamics_changes_take_effect,
            resting_box_reports_contacts,
            blow_ups_are_unstable,
            prismatic_joints_follow_the_scene,
            ball_joints_follow_the_scene,
            constraints_hold,
            simulators_are_send
        );
        #[test]
        fn every_conformance_check_has_a_test() {
            assert_eq!($crate::conformance::CHECKS.len(), 13);
        }
    };
    (@each $factory:path; $($check:ident),+) => {
        $(
            #[test]
            fn $check() {
                $crate::conformance::$check(&$factory);
            }
        )+
    };
}

/// Compile-time check that a simulator type can move between threads (the trait's bound).
pub fn assert_send<T: Send + ?Sized>() {}

const _: fn() = assert_send::<dyn Simulator>;

mod constraint_checks;
mod faults;
mod joint_checks;
mod physics_checks;
mod scenes;
mod state_checks;
mod support;

pub use constraint_checks::*;
pub use faults::{Fault, FaultySimulator};
pub use joint_checks::*;
pub use physics_checks::*;
pub use scenes::*;
pub use state_checks::*;
pub use support::*;
