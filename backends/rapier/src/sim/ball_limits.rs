//! Rotation-angle limits of ball joints, which Rapier's spherical multibody joint lacks: a
//! one-sided spring-damper on the rotation angle, applied as a torque pair.
//!
//! With `θ` the angle of the joint's rotation from its rest frame, `a` its axis and `ω_a` the
//! rate at which `θ` grows, a joint past its limit `θ_max` gets `f = k·(θ − θ_max) + c·ω_a`,
//! never pulling (`f ≥ 0`), as the torque `−f·a` on the body and `+f·a` on its parent: a
//! critically damped spring of bandwidth `ω_n` on the effective inertia `I = 1/(aᵀ·M⁻¹·a)`
//! that a torque about `a` meets (Rapier's augmented mass matrix, so the joints below count as
//! they move), `k = I·ω_n²`, `c = 2·I·ω_n`.
//!
//! `ω_n` = 30 rad/s (capped at `1/(2·dt)`) is calibrated on MuJoCo's default soft limit
//! (`solref` 0.02 s, `solimp` 0.9–0.95), which resists a throw more softly than a steady load:
//! a spherical pendulum limited to 0.2 rad and thrown to swing to 0.43 rad peaks at 0.225 rad
//! here and at 0.240 rad on MuJoCo (the conformance check `ball_joints_follow_the_scene`), and
//! the humanoid fixture's shoulders, limited to 0.15 rad while the start-up jump of its servos
//! throws them, peak at 0.273 / 0.175 rad here and 0.283 / 0.167 rad on MuJoCo
//! (`tests/ball_joints.rs`). 50 rad/s, the time constant taken literally, gives 0.214 and
//! 0.243 rad; 20 rad/s gives 0.238 rad on the pendulum but lets the shoulder to 0.7 rad.

use inhand_core::glam::{DQuat, DVec3};
use rapier3d::na::DVector;
use rapier3d::prelude::Multibody;

use super::RapierSimulator;
use crate::convert::{quat_from_rapier, vec_to_rapier};
use crate::rapier_api::solve_augmented_mass;

/// Bandwidth of the limit spring, rad/s (see the module docs for how it was chosen).
const LIMIT_BANDWIDTH_RAD_S: f64 = 30.0;

impl RapierSimulator {
    /// Adds the limit torques of every ball joint past its rotation-angle limit (after
    /// [`Self::apply_joint_forces`] reset the bodies' torques for this physics step).
    pub(super) fn apply_ball_limits(&mut self) {
        let dt = self.scene.options.timestep_s;
        let bandwidth = LIMIT_BANDWIDTH_RAD_S.min(0.5 / dt);
        for ball in &self.map.balls {
            let Some(max) = ball.max_angle_rad else {
                continue;
            };
            let Some(mb) = self.world.multibody_joints.get_multibody(ball.multibody) else {
                continue;
            };
            let Some(link) = mb.link(ball.link_id) else {
                continue;
            };
            let r = quat_from_rapier(link.joint().joint_rot());
            let r = if r.w < 0.0 { -r } else { r };
            let (axis, angle) = r.to_axis_angle();
            if angle <= max {
                continue;
            }
            let v = mb.generalized_velocity();
            let u = DVec3::new(
                v[ball.dof] as f64,
                v[ball.dof + 1] as f64,
                v[ball.dof + 2] as f64,
            );
            let inertia = effective_inertia(mb, ball.dof, axis)
                // Before the first step Rapier has no mass matrix yet: the subtree's moment
                // about the axis at rest (the axis of a rotation is its own image, so the
                // rest-pose tensor gives it for the turned subtree too) stands in.
                .unwrap_or_else(|| axis.dot(ball.subtree_inertia_kg_m2 * axis));
            let (k, c) = (inertia * bandwidth * bandwidth, 2.0 * inertia * bandwidth);
            let push = (k * (angle - max) + c * u.dot(axis)).max(0.0);
            if push == 0.0 {
                continue;
            }
            let parent_rotation = self
                .world
                .bodies
                .get(ball.parent)
                .map_or(DQuat::IDENTITY, |p| quat_from_rapier(*p.rotation()));
            let torque = vec_to_rapier(parent_rotation * ball.rest_in_parent * axis * push);
            if let Some(child) = self.world.bodies.get_mut(ball.child) {
                child.add_torque(-torque, false);
            }
            if let Some(parent) = self.world.bodies.get_mut(ball.parent) {
                if parent.is_dynamic() {
                    parent.add_torque(torque, false);
                }
            }
        }
    }
}

/// The inertia a torque about `axis` (rest frame) at the ball joint whose velocity coordinates
/// start at `dof` meets, kg·m²: `1 / (aᵀ·M⁻¹·a)` with Rapier's augmented mass matrix of the
/// last step, so joints below the ball (which move under that torque) count as a constraint
/// solver would count them. `None` while the multibody has no factorization.
fn effective_inertia(mb: &Multibody, dof: usize, axis: DVec3) -> Option<f64> {
    let n = mb.ndofs();
    if dof + 3 > n {
        return None;
    }
    let mut x = DVector::<f32>::zeros(n);
    for (k, v) in axis.to_array().into_iter().enumerate() {
        x[dof + k] = v as f32;
    }
    if !solve_augmented_mass(mb, &mut x) {
        return None;
    }
    let compliance: f64 = (0..3).map(|k| axis[k] * x[dof + k] as f64).sum();
    (compliance.is_finite() && compliance > 0.0).then(|| 1.0 / compliance)
}
