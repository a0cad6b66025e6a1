//! [`RapierSimulator`]: the [`Simulator`] trait on a Rapier world.

use inhand_core::glam::DVec3;
use inhand_core::math::{is_finite_vec, Pose, Twist};
use inhand_core::scene::{BodyId, JointKind, Scene};
use inhand_core::simulator::point_twist;
use inhand_core::{
    BallJointState, Contact, DynamicsParams, FreeBodyState, ModelLayout, SimError, SimState,
    Simulator, StepReport,
};
use rapier3d::prelude::*;

use crate::contact_filter::ContactFilter;
use crate::convert::{vec_from_rapier, vec_to_rapier};
use crate::dynamics::apply_dynamics;
use crate::model::{build, BodyKind, ModelMap, BACKEND};
use crate::rapier_api::set_implicit_coriolis;
use crate::readout;
use crate::snapshot::{self, WorldParts};
use crate::tuning::{IterationMapping, RapierTuning};

mod ball_limits;
mod joints;
mod soft_rows;

use soft_rows::SoftRow;

/// Joint speeds above this (about 95 000 rpm, or 10 km/s on a prismatic joint) are a numerical
/// blow-up.
const MAX_JOINT_SPEED_RAD_S: f64 = 1e4;
/// A revolute joint this far outside its range has torn through its limit.
const MAX_LIMIT_VIOLATION_RAD: f64 = std::f64::consts::TAU;
/// A prismatic joint this far outside its range, m, has torn through its limit.
const MAX_LIMIT_VIOLATION_M: f64 = 1.0;
/// Mechanical energy per unit mass, J/kg, that a body may gain over its value at the last
/// restore before it counts as a blow-up: ½·(100 m/s)². Fingers impart a few m/s, so only a
/// solver blow-up gets near it, while free fall (any distance, any duration) gains nothing.
const MAX_ENERGY_GAIN_J_KG: f64 = 0.5 * 100.0 * 100.0;

/// Position servo gains in force (see [`inhand_core::scene::Actuator`]).
#[derive(Clone, Debug)]
pub(crate) struct ActuatorGains {
    pub joint: usize,
    pub kp: f64,
    pub kd: f64,
    pub force_limit: f64,
    /// `(joint, coef)` terms of the fixed tendon it drives; empty for a joint servo.
    pub tendon: Vec<(usize, f64)>,
}

/// A coupling in joint indices (see [`inhand_core::scene::JointCoupling`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct CouplingTerms {
    pub follower: usize,
    pub leader: usize,
    pub ratio: f64,
    pub stiffness: f64,
    pub damping: f64,
}

/// Joint positions and velocities, free bodies and ball joints: what `state()` shows besides
/// the time, the targets and the engine cache.
type VisibleState = (Vec<f64>, Vec<f64>, Vec<FreeBodyState>, Vec<BallJointState>);

/// A scene running on Rapier (reduced-coordinate multibodies, f32).
///
/// Semantics, per physics step of `timestep_s`:
/// - actuators apply `τ = clamp(kp·(target − q) − kd·q̇, ±force_limit)` from the state at the
///   start of the step, with the stiffness term explicit and, while the force is inside its
///   limit, the damping term implicit (`dt·kd` on the mass-matrix diagonal) — what MuJoCo's
///   position actuators do under the `implicitfast` integrator the MJCF export selects;
/// - the multibodies' Coriolis, centrifugal and gyroscopic forces are explicit, as under
///   `implicitfast` ([`RapierTuning::implicit_coriolis`] restores Rapier's linearized ones);
/// - couplings apply `τ_f = −(k·e + c·ė)`, `τ_l = +ratio·(k·e + c·ė)` (explicit);
/// - joint springs apply `τ = −k·(q − q_ref)` (explicit, as MuJoCo's joint stiffness);
/// - a ball joint's rotation-angle limit is a one-sided spring-damper (`sim::ball_limits`);
/// - tendon limits and joint equalities are spring-dampers along their rows, sized by the
///   row's effective mass (`sim::soft_rows`); `connect` and `weld` are impulse joints;
/// - joint damping, armature and friction loss are Rapier's native multibody terms: damping
///   is implicit (`dt·d` on the mass-matrix diagonal, like MuJoCo's Euler integrator),
///   armature adds to the joint's own diagonal, friction loss is a bounded velocity
///   constraint.
///
/// Generalized forces enter as equal and opposite torques about the joint axis on the child
/// and parent links (revolute joints), or as equal and opposite forces along the axis at one
/// point, the child's centre of mass (prismatic joints); either projects onto exactly that one
/// joint coordinate.
pub struct RapierSimulator {
    scene: Scene,
    layout: ModelLayout,
    world: PhysicsWorld,
    /// The freshly built world, never stepped: the base of every cold restore.
    template: WorldParts,
    map: ModelMap,
    /// The scene's body-pair rule, the hooks of every step.
    contact_filter: ContactFilter,
    dynamics: DynamicsParams,
    actuators: Vec<ActuatorGains>,
    couplings: Vec<CouplingTerms>,
    /// Joint springs: (joint index, stiffness, reference), in the joint's units.
    springs: Vec<(usize, f64, f64)>,
    /// Tendon limits and joint equalities (`sim::soft_rows`).
    soft_rows: Vec<SoftRow>,
    gravity: DVec3,
    targets_rad: Vec<f64>,
    torques_nm: Vec<f64>,
    time_s: f64,
    /// Per scene body: its mechanical energy per unit mass at the last restore (the baseline
    /// of the blow-up check; see [`specific_energy`]).
    energy_ref_j_kg: Vec<f64>,
    /// Per-joint scratch: q, q̇, generalized force and the servo damping of this step
    /// (N·m·s/rad or N·s/m).
    q: Vec<f64>,
    qd: Vec<f64>,
    tau: Vec<f64>,
    servo_damping: Vec<f64>,
    /// [`RapierTuning::implicit_servo_damping`].
    implicit_servo_damping: bool,
}

impl RapierSimulator {
    /// Compiles a scene with the default [`RapierTuning`]; fails with a typed error if the
    /// scene is invalid or unsupported.
    pub fn new(scene: &Scene) -> Result<Self, SimError> {
        Self::with_tuning(scene, &RapierTuning::default())
    }

    /// Compiles a scene with explicit Rapier settings.
    pub fn with_tuning(scene: &Scene, tuning: &RapierTuning) -> Result<Self, SimError> {
        let mut built = build(scene)?;
        let params = &mut built.world.integration_parameters;
        params.max_ccd_substeps = tuning.max_ccd_substeps;
        params.contact_recycling = tuning.contact_recycling;
        params.normalized_contact_recycle_distance =
            (tuning.contact_recycle_distance_m / params.length_unit as f64) as f32;
        params.contact_clustering = tuning.contact_clustering;
        if tuning.iterations == IterationMapping::PgsIterations {
            params.num_internal_pgs_iterations = params.num_solver_iterations;
            params.num_solver_iterations = 1;
        }
        set_implicit_coriolis(&mut built.world, tuning.implicit_coriolis);
        let layout = ModelLayout::new(scene);
        let dynamics = DynamicsParams::nominal(scene);
        let actuators = scene
            .actuators
            .iter()
            .zip(layout.actuator_joints.iter().zip(&layout.actuator_tendons))
            .map(|(a, (&joint, tendon))| ActuatorGains {
                joint,
                kp: a.kp_nm_per_rad,
                kd: a.kd_nm_s_per_rad,
                force_limit: a.force_limit_nm,
                tendon: tendon.clone(),
            })
            .collect();
        let joint_index = |name: &str| layout.joint(name);
        let couplings = scene
            .couplings
            .iter()
            .map(|c| {
                Ok(CouplingTerms {
                    follower: joint_index(&c.follower)?,
                    leader: joint_index(&c.leader)?,
                    ratio: c.ratio,
                    stiffness: c.stiffness_nm_per_rad,
                    damping: c.damping_nm_s_per_rad,
                })
            })
            .collect::<Result<Vec<_>, SimError>>()?;
        let springs = scene
            .joint_springs
            .iter()
            .map(|s| {
                Ok((
                    joint_index(&s.joint)?,
                    s.stiffness_nm_per_rad,
                    s.reference_rad,
                ))
            })
            .collect::<Result<Vec<_>, SimError>>()?;
        // Targets start at zero, clamped into range (MuJoCo clamps a zero control the same way).
        let targets_rad: Vec<f64> = layout
            .actuator_target_ranges_rad
            .iter()
            .map(|&[lo, hi]| 0.0f64.clamp(lo, hi))
            .collect();
        let n = layout.num_joints();
        let mut sim = Self {
            scene: scene.clone(),
            template: WorldParts::of(&built.world),
            world: built.world,
            map: built.map,
            contact_filter: built.contact_filter,
            dynamics,
            actuators,
            couplings,
            springs,
            soft_rows: SoftRow::of_scene(scene, &layout)?,
            gravity: scene.options.gravity_m_s2,
            torques_nm: vec![0.0; layout.num_actuators()],
            targets_rad,
            time_s: 0.0,
            energy_ref_j_kg: vec![0.0; scene.bodies.len()],
            q: vec![0.0; n],
            qd: vec![0.0; n],
            tau: vec![0.0; n],
            servo_damping: vec![0.0; n],
            implicit_servo_damping: tuning.implicit_servo_damping,
            layout,
        };
        let initial = sim.rest_state();
        sim.restore_cold(&initial)?;
        sim.reset_energy_refs();
        Ok(sim)
    }

    /// The state at zero joint positions, free bodies at their scene poses, at rest.
    fn rest_state(&self) -> SimState {
        let rest = self.scene.rest_poses();
        SimState {
            time_s: 0.0,
            joint_positions_rad: vec![0.0; self.layout.num_joints()],
            joint_velocities_rad_s: vec![0.0; self.layout.num_joints()],
            free_bodies: self
                .layout
                .free_bodies
                .iter()
                .map(|&b| FreeBodyState {
                    pose: rest[b],
                    twist: Twist::default(),
                })
                .collect(),
            ball_joints: vec![Default::default(); self.layout.ball_joint_names.len()],
            actuator_targets_rad: self.targets_rad.clone(),
            engine_cache: Vec::new(),
        }
    }

    /// Restores from the pristine world: deterministic in `state` alone.
    fn restore_cold(&mut self, state: &SimState) -> Result<(), SimError> {
        self.world = self.template.to_world();
        self.world.gravity = vec_to_rapier(self.gravity);
        apply_dynamics(
            &mut self.world,
            &self.map,
            &self.scene,
            &self.template,
            &self.dynamics,
        );
        readout::write_joint_state(
            &mut self.world,
            &self.map,
            &state.joint_positions_rad,
            &state.joint_velocities_rad_s,
            &state.ball_joints,
        );
        for (&body, fb) in self.layout.free_bodies.iter().zip(&state.free_bodies) {
            readout::write_free_body(&mut self.world, &self.map, &self.scene, body, fb);
        }
        // A zero-length step applies the user changes (island membership of new and moved
        // bodies, collider poses) and computes the contacts of the restored configuration;
        // `detect_collisions` alone would leave free bodies outside the active islands.
        let dt = self.world.integration_parameters.dt;
        self.world.integration_parameters.dt = 0.0;
        self.world.step_with_events(&self.contact_filter, &());
        self.world.integration_parameters.dt = dt;
        Ok(())
    }

    /// The visible (non-cache) part of the state of a world.
    fn visible_state(&self, world: &PhysicsWorld) -> VisibleState {
        let mut q = vec![0.0; self.layout.num_joints()];
        let mut qd = vec![0.0; self.layout.num_joints()];
        readout::joint_state(world, &self.map, &mut q, &mut qd);
        let free = self
            .layout
            .free_bodies
            .iter()
            .map(|&b| readout::free_body_state(world, &self.map, &self.scene, b))
            .collect();
        (q, qd, free, readout::ball_joint_states(world, &self.map))
    }

    /// Takes every body's current mechanical energy as the baseline of the blow-up check.
    fn reset_energy_refs(&mut self) {
        for (e, b) in self.energy_ref_j_kg.iter_mut().zip(&self.map.bodies) {
            *e = self
                .world
                .bodies
                .get(b.handle)
                .map_or(0.0, |rb| specific_energy(rb, self.gravity));
        }
    }

    fn check_finite(&self) -> Result<(), String> {
        if !self.world.quarantine().is_empty() {
            return Err(format!(
                "Rapier quarantined {} non-finite bodies",
                self.world.quarantine().bodies().len()
            ));
        }
        // Rapier zeroes non-finite multibody accelerations instead of propagating NaN, so a
        // blow-up can stay finite: physically impossible joint states count as divergence.
        for (j, (&q, &qd)) in self.q.iter().zip(&self.qd).enumerate() {
            let [lo, hi] = self.dynamics.joint_range_rad[j];
            let outside = (lo - q).max(q - hi);
            let max_violation = match self.layout.joint_kinds[j] {
                JointKind::Revolute => MAX_LIMIT_VIOLATION_RAD,
                JointKind::Prismatic => MAX_LIMIT_VIOLATION_M,
            };
            if !(q.is_finite() && qd.is_finite())
                || qd.abs() > MAX_JOINT_SPEED_RAD_S
                || outside > max_violation
            {
                return Err(format!(
                    "joint `{}` diverged (q = {q}, q̇ = {qd})",
                    self.layout.joint_names[j]
                ));
            }
        }
        for (i, b) in self.map.bodies.iter().enumerate() {
            if b.kind == BodyKind::Fixed {
                continue;
            }
            let Some(rb) = self.world.bodies.get(b.handle) else {
                continue;
            };
            let p = rb.position();
            let finite = p.translation.is_finite()
                && p.rotation.is_finite()
                && rb.linvel().is_finite()
                && rb.angvel().is_finite();
            if !finite {
                return Err(format!(
                    "body `{}` is not finite",
                    self.layout.body_names[i]
                ));
            }
            // Rapier's f32 solver can also blow up to huge but finite speeds. Gravity alone
            // conserves ½v² − g·x, however far and long a body falls; only a blow-up makes
            // that much energy out of nothing.
            let gain = specific_energy(rb, self.gravity) - self.energy_ref_j_kg[i];
            if gain > MAX_ENERGY_GAIN_J_KG {
                return Err(format!(
                    "body `{}` diverged: it gained {gain:.0} J/kg of mechanical energy \
                     (speed {:.0} m/s at {:.0} m from the origin)",
                    self.layout.body_names[i],
                    rb.linvel().length(),
                    p.translation.length()
                ));
            }
        }
        Ok(())
    }
}

impl Simulator for RapierSimulator {
    fn backend_name(&self) -> &'static str {
        BACKEND
    }

    fn scene(&self) -> &Scene {
        &self.scene
    }

    fn layout(&self) -> &ModelLayout {
        &self.layout
    }

    fn time_s(&self) -> f64 {
        self.time_s
    }

    fn state(&self) -> SimState {
        let (q, qd, free, balls) = self.visible_state(&self.world);
        let engine_cache = match snapshot::encode(&self.world) {
            Ok(cache) => cache,
            Err(e) => {
                log::warn!("rapier: snapshot failed ({e}); this state restores cold");
                Vec::new()
            }
        };
        SimState {
            time_s: self.time_s,
            joint_positions_rad: q,
            joint_velocities_rad_s: qd,
            free_bodies: free,
            ball_joints: balls,
            actuator_targets_rad: self.targets_rad.clone(),
            engine_cache,
        }
    }

    fn set_state(&mut self, state: &SimState) -> Result<(), SimError> {
        state.validate(&self.layout)?;
        let warm = match snapshot::decode(&state.engine_cache) {
            Ok(world) => {
                let visible = self.visible_state(&world);
                // Only a snapshot of exactly this state may stand in for it.
                (visible
                    == (
                        state.joint_positions_rad.clone(),
                        state.joint_velocities_rad_s.clone(),
                        state.free_bodies.clone(),
                        state.ball_joints.clone(),
                    )
                    && world.bodies.len() == self.template.bodies.len())
                .then_some(world)
            }
            Err(snapshot::SnapshotError::NotASnapshot) => None,
            Err(e) => {
                log::warn!("rapier: ignoring engine cache ({e}); restoring cold");
                None
            }
        };
        match warm {
            Some(world) => {
                self.world = world;
                self.world.gravity = vec_to_rapier(self.gravity);
                apply_dynamics(
                    &mut self.world,
                    &self.map,
                    &self.scene,
                    &self.template,
                    &self.dynamics,
                );
            }
            None => self.restore_cold(state)?,
        }
        // The settings are this simulator's, whatever world the snapshot came from.
        self.world.integration_parameters = self.template.integration_parameters;
        self.reset_energy_refs();
        self.targets_rad
            .copy_from_slice(&state.actuator_targets_rad);
        self.time_s = state.time_s;
        self.torques_nm.iter_mut().for_each(|t| *t = 0.0);
        Ok(())
    }

    fn set_actuator_targets(&mut self, targets_rad: &[f64]) -> Result<(), SimError> {
        self.layout.check_actuator_targets(targets_rad)?;
        for (t, (&v, &[lo, hi])) in self.targets_rad.iter_mut().zip(
            targets_rad
                .iter()
                .zip(&self.layout.actuator_target_ranges_rad),
        ) {
            *t = v.clamp(lo, hi);
        }
        Ok(())
    }

    fn step(&mut self) -> Result<StepReport, SimError> {
        let substeps = self.scene.options.substeps;
        let dt = self.scene.options.timestep_s;
        for _ in 0..substeps {
            self.compute_joint_forces();
            self.add_soft_row_forces();
            self.apply_joint_forces();
            self.apply_ball_limits();
            self.update_active_limits();
            self.write_servo_damping(true);
            self.world.step_with_events(&self.contact_filter, &());
            self.write_servo_damping(false);
            self.time_s += dt;
            readout::joint_state(&self.world, &self.map, &mut self.q, &mut self.qd);
            if let Err(reason) = self.check_finite() {
                return Err(SimError::Unstable {
                    time_s: self.time_s,
                    reason,
                });
            }
        }
        Ok(StepReport {
            physics_steps: substeps,
            warnings: 0,
        })
    }

    fn joint_positions(&self, out_rad: &mut [f64]) {
        let mut qd = vec![0.0; self.layout.num_joints()];
        readout::joint_state(&self.world, &self.map, out_rad, &mut qd);
    }

    fn joint_velocities(&self, out_rad_s: &mut [f64]) {
        let mut q = vec![0.0; self.layout.num_joints()];
        readout::joint_state(&self.world, &self.map, &mut q, out_rad_s);
    }

    fn actuator_torques(&self, out_nm: &mut [f64]) {
        for (o, &t) in out_nm.iter_mut().zip(&self.torques_nm) {
            *o = t;
        }
    }

    fn ball_joints(&self, out: &mut Vec<BallJointState>) {
        *out = readout::ball_joint_states(&self.world, &self.map);
    }

    fn body_pose(&self, body: BodyId) -> Pose {
        readout::body_pose(&self.world, &self.map, body)
    }

    fn body_twist(&self, body: BodyId) -> Twist {
        readout::body_twist(&self.world, &self.map, &self.scene, body)
    }

    fn site_pose(&self, site: usize) -> Pose {
        let Some(&body) = self.layout.site_bodies.get(site) else {
            return Pose::IDENTITY;
        };
        let local = site_local_pose(&self.scene, &self.layout, site);
        self.body_pose(body).compose(&local)
    }

    fn site_twist(&self, site: usize) -> Twist {
        let Some(&body) = self.layout.site_bodies.get(site) else {
            return Twist::default();
        };
        let pose = self.body_pose(body);
        let site_world = self.site_pose(site).position_m;
        point_twist(&pose, &self.body_twist(body), site_world)
    }

    fn set_gravity(&mut self, gravity_m_s2: DVec3) -> Result<(), SimError> {
        if !is_finite_vec(gravity_m_s2) {
            return Err(SimError::NotFinite {
                what: "gravity",
                index: 0,
                name: "gravity".into(),
                value: f64::NAN,
            });
        }
        // ½v² − g·x jumps by −Δg·x: move the baselines with it, so that changing gravity
        // neither hides nor fakes a blow-up.
        let dg = gravity_m_s2 - self.gravity;
        for (e, b) in self.energy_ref_j_kg.iter_mut().zip(&self.map.bodies) {
            if let Some(rb) = self.world.bodies.get(b.handle) {
                *e -= dg.dot(vec_from_rapier(rb.center_of_mass()));
            }
        }
        self.gravity = gravity_m_s2;
        self.world.gravity = vec_to_rapier(gravity_m_s2);
        Ok(())
    }

    fn gravity(&self) -> DVec3 {
        self.gravity
    }

    fn set_dynamics(&mut self, params: &DynamicsParams) -> Result<(), SimError> {
        params.check(&self.layout)?;
        self.dynamics = params.clone();
        for (gains, (&kp, &kd)) in self
            .actuators
            .iter_mut()
            .zip(params.actuator_kp.iter().zip(&params.actuator_kd))
        {
            gains.kp = kp;
            gains.kd = kd;
        }
        for (coupling, (&stiffness, &damping)) in self.couplings.iter_mut().zip(
            params
                .coupling_stiffness_nm_per_rad
                .iter()
                .zip(&params.coupling_damping_nm_s_per_rad),
        ) {
            coupling.stiffness = stiffness;
            coupling.damping = damping;
        }
        apply_dynamics(
            &mut self.world,
            &self.map,
            &self.scene,
            &self.template,
            &self.dynamics,
        );
        Ok(())
    }

    fn dynamics(&self) -> DynamicsParams {
        self.dynamics.clone()
    }

    fn contacts(&self, out: &mut Vec<Contact>) {
        readout::contacts(&self.world, &self.layout, out);
    }
}

/// Mechanical energy per unit mass of a body's centre of mass, J/kg: ½|v|² − g·x.
fn specific_energy(rb: &RigidBody, gravity: DVec3) -> f64 {
    let v = vec_from_rapier(rb.linvel());
    let x = vec_from_rapier(rb.center_of_mass());
    0.5 * v.length_squared() - gravity.dot(x)
}

fn site_local_pose(scene: &Scene, layout: &ModelLayout, site: usize) -> Pose {
    let body = layout.site_bodies[site];
    let first = layout
        .site_bodies
        .iter()
        .position(|&b| b == body)
        .unwrap_or(site);
    scene.bodies[body]
        .sites
        .get(site - first)
        .map_or(Pose::IDENTITY, |s| s.pose)
}

/// Keeps the compiler honest about the trait's `Send` bound.
#[allow(dead_code)]
fn assert_send() {
    fn is_send<T: Send>() {}
    is_send::<RapierSimulator>();
}

#[cfg(test)]
mod tests;
