//! An instance's exact state, for runs that resume as if they had never stopped: the
//! simulator's state with the physics parameters in force, the random stream's position and
//! every episode counter. Observations are not here; the batched environment keeps its buffers
//! (`vec_env::snapshot`).

use glam::DQuat;
use inhand_core::rng::RngState;
use inhand_core::{DynamicsParams, SimState};
use serde::{Deserialize, Serialize};

use super::Instance;
use crate::control::target_bounds;
use crate::error::TaskError;
use crate::observation::NUM_ACTIONS;

/// Everything of an [`Instance`] that its next step depends on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InstanceSnapshot {
    /// The object the instance holds (checked on restore).
    pub object_index: usize,
    /// The simulator's complete state, solver warm start included.
    pub sim: SimState,
    /// Physics parameters in force: the last randomization sample, or the nominal ones.
    pub dynamics: DynamicsParams,
    /// Vertical gravity, m/s².
    pub gravity_z_m_s2: f64,
    /// The instance's random stream (resets, goals, randomization, noise).
    pub rng: RngState,
    /// Actuator position targets, rad (m on prismatic joints).
    pub targets_rad: Vec<f64>,
    /// The last action applied, normalized.
    pub prev_action: [f32; NUM_ACTIONS],
    /// The current goal orientation.
    pub goal: DQuat,
    /// Control steps into the episode.
    pub steps: usize,
    /// Sum of the episode's rewards.
    pub episode_return: f64,
    /// Goals reached in the episode.
    pub goals_reached: u32,
    /// Resets since construction (randomization resamples every `resample_every`).
    pub resets: usize,
    /// Consecutive lifted steps (lifting task).
    pub lift_hold: usize,
    /// Policy-driven settling steps left before the goal is drawn.
    pub settle_left: usize,
    /// Rotation distance to the goal after the previous step, rad.
    pub previous_error_rad: Option<f64>,
}

impl Instance {
    /// Where the instance stands, exactly.
    pub fn snapshot(&self) -> InstanceSnapshot {
        InstanceSnapshot {
            object_index: self.object_index,
            sim: self.sim.state(),
            dynamics: self.sim.dynamics(),
            gravity_z_m_s2: self.gravity_z_m_s2,
            rng: RngState::of(&self.rng),
            targets_rad: self.targets_rad.clone(),
            prev_action: self.prev_action,
            goal: self.goal,
            steps: self.steps,
            episode_return: self.episode_return,
            goals_reached: self.goals_reached,
            resets: self.resets,
            lift_hold: self.lift_hold,
            settle_left: self.settle_left,
            previous_error_rad: self.previous_error_rad,
        }
    }

    /// Puts the instance back where `snapshot` says; its next step is the one the saved
    /// instance would have taken. A snapshot of another object or model is an error, and the
    /// engine's own checks ([`SimState::validate`]) run before anything changes.
    pub fn restore(&mut self, snapshot: &InstanceSnapshot) -> Result<(), TaskError> {
        if snapshot.object_index != self.object_index {
            return Err(TaskError::InvalidConfig {
                field: "run_state.instances",
                reason: format!(
                    "instance {} holds object {}, the saved state object {}",
                    self.index, self.object_index, snapshot.object_index
                ),
            });
        }
        if snapshot.targets_rad.len() != self.targets_rad.len() {
            return Err(TaskError::WrongLength {
                what: "saved actuator targets",
                expected: self.targets_rad.len(),
                got: snapshot.targets_rad.len(),
            });
        }
        snapshot.sim.validate(self.sim.layout())?;
        if self.sim.dynamics() != snapshot.dynamics {
            self.sim.set_dynamics(&snapshot.dynamics)?;
        }
        let layout = self.sim.layout();
        self.bounds_rad = target_bounds(
            &layout.actuator_target_ranges_rad,
            &layout.actuator_joints,
            &snapshot.dynamics.joint_range_rad,
        );
        self.set_gravity_z(snapshot.gravity_z_m_s2)?;
        self.sim.set_state(&snapshot.sim)?;
        self.rng = snapshot.rng.restore();
        self.targets_rad.clone_from(&snapshot.targets_rad);
        self.prev_action = snapshot.prev_action;
        self.goal = snapshot.goal;
        self.steps = snapshot.steps;
        self.episode_return = snapshot.episode_return;
        self.goals_reached = snapshot.goals_reached;
        self.resets = snapshot.resets;
        self.lift_hold = snapshot.lift_hold;
        self.settle_left = snapshot.settle_left;
        self.previous_error_rad = snapshot.previous_error_rad;
        self.read_raw();
        Ok(())
    }
}
