//! The full, restorable state of a simulation.

use serde::{Deserialize, Serialize};

use crate::math::{Pose, Twist};

/// Pose and twist of one free body (world frame; the twist's linear part is the velocity of the
/// body origin).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FreeBodyState {
    pub pose: Pose,
    pub twist: Twist,
}

/// Everything needed to put a simulator back exactly where it was.
///
/// `set_state(&s)` followed by the same inputs reproduces, bit for bit on the same backend and
/// build, the steps that followed `state()`. Engine-private solver caches (warm starts) travel
/// in `engine_cache`, which other backends ignore.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SimState {
    pub time_s: f64,
    /// In `ModelLayout::joint_names` order.
    pub joint_positions_rad: Vec<f64>,
    pub joint_velocities_rad_s: Vec<f64>,
    /// In `ModelLayout::free_bodies` order.
    pub free_bodies: Vec<FreeBodyState>,
    /// In `ModelLayout::actuator_names` order.
    pub actuator_targets_rad: Vec<f64>,
    /// Opaque, backend-specific warm-start data; empty means "cold start".
    pub engine_cache: Vec<f64>,
}
