//! The `Simulator` trait: the whole physics interface tasks are allowed to see.
//!
//! Modelled on Brax's tiny pipeline interface: build from a scene, set/read state, set
//! actuator targets, step one control period. Everything is in the scene's canonical order
//! (see [`ModelLayout`]), in SI units, world frame.

use glam::DVec3;

use crate::error::SimError;
use crate::layout::ModelLayout;
use crate::math::{Pose, Twist};
use crate::scene::{BodyId, Scene};
use crate::state::{BallJointState, SimState};

/// A contact point between two geoms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Global geom indices (see `ModelLayout::geom_names`).
    pub geom_a: usize,
    /// Global geom index of the other geom.
    pub geom_b: usize,
    /// Owning bodies; `None` for static geoms.
    pub body_a: Option<BodyId>,
    /// Owning body of `geom_b`; `None` for a static geom.
    pub body_b: Option<BodyId>,
    /// Contact point, world frame, m.
    pub position_m: DVec3,
    /// Unit normal pointing from `a` towards `b`.
    pub normal: DVec3,
    /// Penetration depth, m (positive when overlapping).
    pub depth_m: f64,
    /// Normal contact force magnitude, N, over the last physics step.
    pub normal_force_n: f64,
}

/// What happened during one control step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepReport {
    /// Physics steps taken.
    pub physics_steps: u32,
    /// Engine warnings seen (each also turns the step into `SimError::Unstable`).
    pub warnings: u32,
}

/// Dynamics parameters that domain randomization changes at run time.
///
/// Start from [`DynamicsParams::nominal`], change what you want, pass it to
/// [`Simulator::set_dynamics`]. Vectors are in the layout's canonical orders.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DynamicsParams {
    /// Per body; the inertia tensor is scaled by the same factor as the mass.
    pub body_mass_kg: Vec<f64>,
    /// Per global geom.
    pub geom_friction: Vec<f64>,
    /// Per joint, N·m·s/rad (N·s/m for a prismatic joint).
    pub joint_damping: Vec<f64>,
    /// Per joint, rad (m for a prismatic joint).
    pub joint_range_rad: Vec<[f64; 2]>,
    /// Per actuator, N·m/rad (N/m on a prismatic joint).
    pub actuator_kp: Vec<f64>,
    /// Per actuator, N·m·s/rad (N·s/m on a prismatic joint).
    pub actuator_kd: Vec<f64>,
    /// Per joint coupling (tendon), N·m/rad (N/m for a prismatic follower): the spring on the
    /// coupling error.
    pub coupling_stiffness_nm_per_rad: Vec<f64>,
    /// Per joint coupling (tendon), N·m·s/rad (N·s/m for a prismatic follower).
    pub coupling_damping_nm_s_per_rad: Vec<f64>,
}

impl DynamicsParams {
    /// The values written in the scene.
    pub fn nominal(scene: &Scene) -> Self {
        let layout = ModelLayout::new(scene);
        let mut geom_friction = Vec::with_capacity(layout.geom_names.len());
        for body in &scene.bodies {
            geom_friction.extend(body.geoms.iter().map(|g| g.friction));
        }
        geom_friction.extend(scene.static_geoms.iter().map(|g| g.friction));
        Self {
            body_mass_kg: scene.bodies.iter().map(|b| b.inertial.mass_kg).collect(),
            geom_friction,
            joint_damping: scene.scalar_joints().map(|(_, j)| j.damping()).collect(),
            joint_range_rad: layout.joint_ranges_rad.clone(),
            actuator_kp: scene.actuators.iter().map(|a| a.kp_nm_per_rad).collect(),
            actuator_kd: scene.actuators.iter().map(|a| a.kd_nm_s_per_rad).collect(),
            coupling_stiffness_nm_per_rad: scene
                .couplings
                .iter()
                .map(|c| c.stiffness_nm_per_rad)
                .collect(),
            coupling_damping_nm_s_per_rad: scene
                .couplings
                .iter()
                .map(|c| c.damping_nm_s_per_rad)
                .collect(),
        }
    }

    /// Checks lengths against a layout and that every value is physical.
    pub fn check(&self, layout: &ModelLayout) -> Result<(), SimError> {
        let len = SimError::check_length;
        len(
            "body masses",
            layout.body_names.len(),
            self.body_mass_kg.len(),
        )?;
        len(
            "geom frictions",
            layout.geom_names.len(),
            self.geom_friction.len(),
        )?;
        len(
            "joint dampings",
            layout.num_joints(),
            self.joint_damping.len(),
        )?;
        len(
            "joint ranges",
            layout.num_joints(),
            self.joint_range_rad.len(),
        )?;
        len(
            "actuator kp",
            layout.num_actuators(),
            self.actuator_kp.len(),
        )?;
        len(
            "actuator kd",
            layout.num_actuators(),
            self.actuator_kd.len(),
        )?;
        len(
            "coupling stiffness",
            layout.coupling_names.len(),
            self.coupling_stiffness_nm_per_rad.len(),
        )?;
        len(
            "coupling damping",
            layout.coupling_names.len(),
            self.coupling_damping_nm_s_per_rad.len(),
        )?;
        let check = |what: &'static str, names: &[String], values: &[f64], min_exclusive: bool| {
            for (i, &value) in values.iter().enumerate() {
                let ok = value.is_finite()
                    && if min_exclusive {
                        value > 0.0
                    } else {
                        value >= 0.0
                    };
                if !ok {
                    return Err(SimError::OutOfRange {
                        what,
                        index: i,
                        name: names[i].clone(),
                        value,
                        min: 0.0,
                        max: f64::INFINITY,
                    });
                }
            }
            Ok(())
        };
        check("body mass", &layout.body_names, &self.body_mass_kg, true)?;
        check(
            "geom friction",
            &layout.geom_names,
            &self.geom_friction,
            false,
        )?;
        check(
            "joint damping",
            &layout.joint_names,
            &self.joint_damping,
            false,
        )?;
        check(
            "actuator kp",
            &layout.actuator_names,
            &self.actuator_kp,
            true,
        )?;
        check(
            "actuator kd",
            &layout.actuator_names,
            &self.actuator_kd,
            false,
        )?;
        check(
            "coupling stiffness",
            &layout.coupling_names,
            &self.coupling_stiffness_nm_per_rad,
            true,
        )?;
        check(
            "coupling damping",
            &layout.coupling_names,
            &self.coupling_damping_nm_s_per_rad,
            false,
        )?;
        for (i, &[lo, hi]) in self.joint_range_rad.iter().enumerate() {
            if lo.is_nan() || hi.is_nan() || lo >= hi {
                return Err(SimError::OutOfRange {
                    what: "joint range",
                    index: i,
                    name: layout.joint_names[i].clone(),
                    value: lo,
                    min: f64::NEG_INFINITY,
                    max: hi,
                });
            }
        }
        Ok(())
    }
}

/// A physics engine running one scene.
///
/// Backends must be `Send` so many environments can step on parallel threads. Every method
/// that takes user numbers validates them and returns a typed error instead of panicking.
pub trait Simulator: Send {
    /// Short engine name, e.g. `"mujoco"`.
    fn backend_name(&self) -> &'static str;

    /// The scene this simulator was built from (nominal parameters).
    fn scene(&self) -> &Scene;

    /// Name and index tables (canonical orders).
    fn layout(&self) -> &ModelLayout;

    /// Simulated time since construction or the last `set_state`, s.
    fn time_s(&self) -> f64;

    /// The complete state.
    fn state(&self) -> SimState;

    /// Restores a state returned by `state()` (or built by hand with matching lengths; an
    /// empty `engine_cache` means a cold solver start). Contacts are recomputed.
    ///
    /// Every backend checks the state with [`SimState::validate`] (one rule for all engines:
    /// lengths, finiteness, quaternion norms within
    /// [`QUATERNION_NORM_TOLERANCE`](crate::state::QUATERNION_NORM_TOLERANCE), target ranges)
    /// and leaves the simulator untouched when it fails; accepted quaternions are normalized.
    /// Gravity and dynamics parameters are not part of the state and stay as they were set.
    /// `inhand_core::conformance` (feature `conformance`) checks this contract.
    fn set_state(&mut self, state: &SimState) -> Result<(), SimError>;

    /// Sets the position targets of all actuators (rad, or m on prismatic joints), checked by
    /// `ModelLayout::check_actuator_targets`.
    fn set_actuator_targets(&mut self, targets_rad: &[f64]) -> Result<(), SimError>;

    /// Advances one control period (`substeps` physics steps).
    ///
    /// Returns `SimError::Unstable` if the state became non-finite or the engine reported a
    /// divergence; the state is then undefined until `set_state`.
    fn step(&mut self) -> Result<StepReport, SimError>;

    /// Joint positions in canonical order, rad (m for prismatic joints, see
    /// `ModelLayout::joint_kinds`).
    fn joint_positions(&self, out_rad: &mut [f64]);
    /// Joint velocities in canonical order, rad/s (m/s for prismatic joints).
    fn joint_velocities(&self, out_rad_s: &mut [f64]);
    /// Torque each actuator applied during the last physics step, N·m (force, N, on a
    /// prismatic joint).
    fn actuator_torques(&self, out_nm: &mut [f64]);

    /// Every ball joint's rotation and body-frame angular velocity
    /// (`ModelLayout::ball_joint_names` order), as `state().ball_joints` holds them, without
    /// building the rest of the state.
    fn ball_joints(&self, out: &mut Vec<BallJointState>) {
        *out = self.state().ball_joints;
    }

    /// World pose of a body frame.
    fn body_pose(&self, body: BodyId) -> Pose;
    /// Velocity of a body's frame origin and its angular velocity, world frame.
    fn body_twist(&self, body: BodyId) -> Twist;
    /// World pose of a site.
    fn site_pose(&self, site: usize) -> Pose;
    /// Velocity of a site's origin and its body's angular velocity, world frame.
    fn site_twist(&self, site: usize) -> Twist;

    /// Changes gravity, effective from the next step.
    fn set_gravity(&mut self, gravity_m_s2: DVec3) -> Result<(), SimError>;
    /// Current gravity, world frame, m/s².
    fn gravity(&self) -> DVec3;

    /// Applies randomized dynamics parameters, effective from the next step.
    fn set_dynamics(&mut self, params: &DynamicsParams) -> Result<(), SimError>;
    /// The dynamics parameters in force.
    fn dynamics(&self) -> DynamicsParams;

    /// Active contacts after the last step.
    fn contacts(&self, out: &mut Vec<Contact>);
}

/// Builds a simulator for a scene; how tasks and CLIs receive a backend without naming it.
/// Shared by all environment instances (hence `Send + Sync`).
pub type SimulatorFactory =
    std::sync::Arc<dyn Fn(&Scene) -> Result<Box<dyn Simulator>, SimError> + Send + Sync>;

/// Twist of a point rigidly attached to a body, given the body frame's twist.
pub fn point_twist(body_pose: &Pose, body_twist: &Twist, point_world_m: DVec3) -> Twist {
    Twist {
        linear_m_s: body_twist.linear_m_s
            + body_twist
                .angular_rad_s
                .cross(point_world_m - body_pose.position_m),
        angular_rad_s: body_twist.angular_rad_s,
    }
}
