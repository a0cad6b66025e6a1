//! The MuJoCo backend: compiles a [`Scene`] to MJCF (`inhand_assets::mjcf`), loads it into
//! MuJoCo 3.17 through mujoco-rs and drives it through the [`Simulator`] trait.
//!
//! Behaviour worth knowing:
//! - Readouts are consistent with the state after the step: after the `substeps` calls of
//!   `mj_step`, forward kinematics and body velocities are recomputed (`mj_kinematics`,
//!   `mj_comPos`, `mj_comVel`; no collision or solve). Contacts and actuator torques are the
//!   ones of the last physics step (computed at its start, as MuJoCo does).
//! - Instability: MuJoCo resets the data and only warns when the state turns bad. Each control
//!   step clears MuJoCo's warning counters, reads them after every `mj_step` and checks the
//!   state for non-finite values; either turns the step into [`SimError::Unstable`]. Messages
//!   go to the `log` crate (target `mujoco`), never to `MUJOCO_LOG.TXT`.
//! - `set_dynamics` scales `body_mass` and `body_inertia` together, and writes
//!   `geom_friction[0]`, `dof_damping`, `jnt_range` and the actuators' `gainprm`/`biasprm`.
//!   When masses change, MuJoCo's mass-derived constants are recomputed (`mj_setConst`, with
//!   the state saved and restored around it, bit for bit).
//!
//! # Example
//!
//! A 0.1 kg ball dropped from 1 m (`falling_ball_scene` comes from `inhand_core::conformance`,
//! behind inhand-core's `conformance` feature) falls `½·g·t²`:
//!
//! ```
//! use inhand_core::conformance::falling_ball_scene;
//! use inhand_core::Simulator;
//! use inhand_mujoco::MujocoSimulator;
//!
//! let scene = falling_ball_scene();
//! let mut sim = MujocoSimulator::new(&scene)?;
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

mod dynamics;
mod index;
mod logging;
mod state;

use glam::{DQuat, DVec3};
use inhand_core::math::{is_finite_vec, Pose, Twist};
use inhand_core::scene::BodyId;
use inhand_core::simulator::point_twist;
use inhand_core::{
    Contact, DynamicsParams, ModelLayout, Scene, SceneError, SimError, SimState, Simulator,
    StepReport,
};
use mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};

pub use logging::install_log_routing;

use index::IndexMap;

/// Name reported by [`Simulator::backend_name`].
pub const BACKEND_NAME: &str = "mujoco";

const WARNING_NAMES: [&str; 8] = [
    "inertia matrix is too close to singular (mjWARN_INERTIA)",
    "contact buffer full (mjWARN_CONTACTFULL)",
    "constraint buffer full (mjWARN_CNSTRFULL)",
    "visual geom buffer full (mjWARN_VGEOMFULL)",
    "bad qpos (mjWARN_BADQPOS)",
    "bad qvel (mjWARN_BADQVEL)",
    "bad qacc (mjWARN_BADQACC)",
    "bad ctrl (mjWARN_BADCTRL)",
];

/// A scene running in MuJoCo.
///
/// `Send` without any `unsafe impl`: `MjData<Box<MjModel>>` owns both its data and its model
/// exclusively, and mujoco-rs implements `Send` for it.
pub struct MujocoSimulator {
    scene: Scene,
    layout: ModelLayout,
    data: MjData<Box<MjModel>>,
    map: IndexMap,
    dynamics: DynamicsParams,
    /// Nominal `body_inertia` per MuJoCo body, for mass scaling.
    nominal_inertia: Vec<[f64; 3]>,
    /// Pose of each site in its body's frame.
    site_local: Vec<Pose>,
    substeps: u32,
}

fn backend_err(reason: impl std::fmt::Display) -> SimError {
    SimError::Backend {
        backend: BACKEND_NAME,
        reason: reason.to_string(),
    }
}

impl MujocoSimulator {
    /// Compiles `scene` (validated first) and places it at its rest state: hinge and slide
    /// joints at zero (MuJoCo's `qpos0`), free bodies at their `pose_in_parent`, zero
    /// velocities, each actuator target at zero clamped into its target range.
    pub fn new(scene: &Scene) -> Result<Self, SimError> {
        install_log_routing();
        let xml = inhand_assets::mjcf::scene_to_mjcf(scene)?;
        let model = MjModel::from_xml_string(&xml).map_err(|e| SceneError::Unsupported {
            backend: BACKEND_NAME,
            reason: format!("MuJoCo rejected the compiled MJCF: {e}"),
        })?;
        let model = Box::new(model);
        let layout = ModelLayout::new(scene);
        let map = IndexMap::new(scene, &layout, &model)?;
        let nominal_inertia = model.body_inertia().to_vec();
        let data = MjData::try_new(model).map_err(backend_err)?;
        let site_local = scene
            .bodies
            .iter()
            .flat_map(|b| b.sites.iter().map(|s| s.pose))
            .collect();
        let mut sim = Self {
            site_local,
            scene: scene.clone(),
            dynamics: DynamicsParams::nominal(scene),
            layout,
            data,
            map,
            nominal_inertia,
            substeps: scene.options.substeps,
        };
        let targets: Vec<f64> = sim
            .layout
            .actuator_target_ranges_rad
            .iter()
            .map(|&[lo, hi]| 0.0f64.clamp(lo, hi))
            .collect();
        for (a, &t) in targets.iter().enumerate() {
            sim.data.ctrl_mut()[sim.map.actuator_id[a]] = t;
        }
        sim.data.forward();
        Ok(sim)
    }

    /// The compiled MuJoCo model (read-only), e.g. to inspect what MuJoCo made of the scene.
    pub fn mj_model(&self) -> &MjModel {
        self.data.model()
    }

    /// The MuJoCo data (read-only).
    pub fn mj_data(&self) -> &MjData<Box<MjModel>> {
        &self.data
    }

    /// Writes actuator targets straight into `ctrl` (no checks): the raw baseline's input, so
    /// the baseline runs the same controls as [`Simulator::set_actuator_targets`] would.
    pub fn write_controls_raw(&mut self, targets_rad: &[f64]) {
        let ctrl = self.data.ctrl_mut();
        for (&id, &t) in self.map.actuator_id.iter().zip(targets_rad) {
            ctrl[id] = t;
        }
    }

    /// `physics_steps` bare `mj_step` calls on the same model and data: no checks, no
    /// readout refresh. The baseline for measuring the wrapper's overhead.
    pub fn step_raw(&mut self, physics_steps: usize) {
        for _ in 0..physics_steps {
            self.data.step();
        }
    }

    fn unstable(time_s: f64, reason: String) -> SimError {
        SimError::Unstable { time_s, reason }
    }

    /// Zeroes MuJoCo's warning counters so that any count after a step is new.
    fn clear_warnings(&mut self) {
        // SAFETY: plain integer fields of the owned mjData; no pointer or size changes.
        let warnings = unsafe { &mut self.data.ffi_mut().warning };
        for w in warnings.iter_mut() {
            w.number = 0;
        }
    }

    fn first_warning(&self) -> Option<(usize, i32)> {
        self.data
            .warning()
            .iter()
            .enumerate()
            .find(|(_, w)| w.number > 0)
            .map(|(i, w)| (i, w.lastinfo))
    }

    fn state_is_finite(&self) -> bool {
        self.data.qpos().iter().all(|v| v.is_finite())
            && self.data.qvel().iter().all(|v| v.is_finite())
    }

    /// Recomputes poses and velocities of bodies and sites from qpos/qvel (no collision, no
    /// solver), so readouts match the state after `mj_step`.
    fn refresh_readouts(&mut self) {
        self.data.kinematics();
        self.data.com_pos();
        self.data.com_vel();
    }

    fn body_world_pose(&self, mj_body: usize) -> Pose {
        let p = self.data.xpos()[mj_body];
        let q = self.data.xquat()[mj_body];
        Pose::new(
            DVec3::from_array(p),
            DQuat::from_xyzw(q[1], q[2], q[3], q[0]),
        )
    }
}

impl Simulator for MujocoSimulator {
    fn backend_name(&self) -> &'static str {
        BACKEND_NAME
    }

    fn scene(&self) -> &Scene {
        &self.scene
    }

    fn layout(&self) -> &ModelLayout {
        &self.layout
    }

    fn time_s(&self) -> f64 {
        self.data.time()
    }

    fn state(&self) -> SimState {
        self.read_state()
    }

    fn set_state(&mut self, state: &SimState) -> Result<(), SimError> {
        self.write_state(state)
    }

    fn set_actuator_targets(&mut self, targets_rad: &[f64]) -> Result<(), SimError> {
        self.layout.check_actuator_targets(targets_rad)?;
        let ctrl = self.data.ctrl_mut();
        for (a, &t) in targets_rad.iter().enumerate() {
            ctrl[self.map.actuator_id[a]] = t;
        }
        Ok(())
    }

    fn step(&mut self) -> Result<StepReport, SimError> {
        self.clear_warnings();
        for _ in 0..self.substeps {
            // MuJoCo resets the time on a bad state: report when the failing step began.
            let time_s = self.data.time();
            self.data.step();
            if let Some((kind, info)) = self.first_warning() {
                let what = WARNING_NAMES
                    .get(kind)
                    .copied()
                    .unwrap_or("unknown warning");
                return Err(Self::unstable(
                    time_s,
                    format!("MuJoCo warning: {what} (index {info}); MuJoCo reset its data"),
                ));
            }
        }
        if !self.state_is_finite() {
            return Err(Self::unstable(
                self.data.time(),
                "non-finite qpos/qvel".into(),
            ));
        }
        self.refresh_readouts();
        Ok(StepReport {
            physics_steps: self.substeps,
            warnings: 0,
        })
    }

    fn joint_positions(&self, out_rad: &mut [f64]) {
        let qpos = self.data.qpos();
        for (o, &adr) in out_rad.iter_mut().zip(&self.map.joint_qpos) {
            *o = qpos[adr];
        }
    }

    fn joint_velocities(&self, out_rad_s: &mut [f64]) {
        let qvel = self.data.qvel();
        for (o, &adr) in out_rad_s.iter_mut().zip(&self.map.joint_dof) {
            *o = qvel[adr];
        }
    }

    fn actuator_torques(&self, out_nm: &mut [f64]) {
        let force = self.data.actuator_force();
        for (o, &id) in out_nm.iter_mut().zip(&self.map.actuator_id) {
            *o = force[id];
        }
    }

    fn ball_joints(&self, out: &mut Vec<inhand_core::BallJointState>) {
        *out = self.read_ball_joints();
    }

    /// # Panics
    /// If `body` is not a body id of the scene.
    fn body_pose(&self, body: BodyId) -> Pose {
        self.body_world_pose(self.map.body_id[body])
    }

    /// # Panics
    /// If `body` is not a body id of the scene.
    fn body_twist(&self, body: BodyId) -> Twist {
        // [angular, linear] at the body frame origin, world orientation (XBODY: the body's
        // regular frame; BODY would be its inertial frame, at the centre of mass).
        let v = self
            .data
            .object_velocity(MjtObjBase::mjOBJ_XBODY, self.map.body_id[body], false);
        Twist {
            linear_m_s: DVec3::new(v[3], v[4], v[5]),
            angular_rad_s: DVec3::new(v[0], v[1], v[2]),
        }
    }

    /// # Panics
    /// If `site` is not a site index of the layout.
    fn site_pose(&self, site: usize) -> Pose {
        let body = self.layout.site_bodies[site];
        let local = self.site_local[site];
        let mut pose = self.body_pose(body).compose(&local);
        pose.position_m = DVec3::from_array(self.data.site_xpos()[self.map.site_id[site]]);
        pose
    }

    /// # Panics
    /// If `site` is not a site index of the layout.
    fn site_twist(&self, site: usize) -> Twist {
        let body = self.layout.site_bodies[site];
        let point = DVec3::from_array(self.data.site_xpos()[self.map.site_id[site]]);
        point_twist(&self.body_pose(body), &self.body_twist(body), point)
    }

    fn set_gravity(&mut self, gravity_m_s2: DVec3) -> Result<(), SimError> {
        if !is_finite_vec(gravity_m_s2) {
            return Err(SimError::NotFinite {
                what: "gravity",
                index: 0,
                name: "gravity".into(),
                value: [gravity_m_s2.x, gravity_m_s2.y, gravity_m_s2.z]
                    .into_iter()
                    .find(|v| !v.is_finite())
                    .unwrap_or(f64::NAN),
            });
        }
        self.data.model_opt_mut().gravity = gravity_m_s2.to_array();
        Ok(())
    }

    fn gravity(&self) -> DVec3 {
        DVec3::from_array(self.data.model_opt().gravity)
    }

    fn set_dynamics(&mut self, params: &DynamicsParams) -> Result<(), SimError> {
        self.apply_dynamics(params)
    }

    fn dynamics(&self) -> DynamicsParams {
        self.dynamics.clone()
    }

    fn contacts(&self, out: &mut Vec<Contact>) {
        out.clear();
        for (i, c) in self.data.contact().iter().enumerate() {
            // Non-zero `exclude`: in the margin gap, fused or between static bodies.
            if c.exclude != 0 {
                continue;
            }
            // Negative ids are flex contacts, which scenes never create.
            let (Ok(mj_a), Ok(mj_b)) = (usize::try_from(c.geom[0]), usize::try_from(c.geom[1]))
            else {
                continue;
            };
            let geom_a = self.map.geom_of_mj[mj_a];
            let geom_b = self.map.geom_of_mj[mj_b];
            let normal_force_n = self.data.try_contact_force(i).map(|f| f[0]).unwrap_or(0.0);
            out.push(Contact {
                geom_a,
                geom_b,
                body_a: self.layout.geom_bodies[geom_a],
                body_b: self.layout.geom_bodies[geom_b],
                position_m: DVec3::from_array(c.pos),
                // The first row of the contact frame: the normal, from geom1 towards geom2.
                normal: DVec3::new(c.frame[0], c.frame[1], c.frame[2]),
                depth_m: -c.dist,
                normal_force_n,
            });
        }
    }
}
