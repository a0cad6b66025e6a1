//! The joint-space forces of a [`RapierSimulator`] step: servos and couplings as generalized
//! forces (torque pairs on hinges, force pairs on slides), servo damping as Rapier's implicit
//! per-DoF damping, and the joint limits Rapier's solver is given.

use inhand_core::scene::JointKind;

use super::RapierSimulator;
use crate::model::BodyKind;
use crate::readout;

impl RapierSimulator {
    /// Generalized joint forces of actuators, couplings and joint springs at the current state.
    ///
    /// A servo whose force is inside its limit puts its stiffness term `kp·(target − q)` into
    /// `self.tau` and its damping `kd` into `self.servo_damping`, which [`Self::step`] hands to
    /// Rapier's implicit per-DoF damping for one physics step (MuJoCo's `implicitfast` treats a
    /// position actuator's `kv` the same way). A saturated servo applies its clamped force
    /// explicitly and no damping, as MuJoCo does (its force no longer depends on `q̇`). A
    /// servo on a fixed tendon acts on the tendon's length, explicitly.
    pub(super) fn compute_joint_forces(&mut self) {
        readout::joint_state(&self.world, &self.map, &mut self.q, &mut self.qd);
        self.tau.iter_mut().for_each(|t| *t = 0.0);
        self.servo_damping.iter_mut().for_each(|d| *d = 0.0);
        for (a, (gains, &target)) in self.actuators.iter().zip(&self.targets_rad).enumerate() {
            if !gains.tendon.is_empty() {
                // A tendon servo: explicit, its damping included (a rank-one damping across
                // joints has no place in Rapier's per-DoF damping).
                let length: f64 = gains.tendon.iter().map(|&(j, c)| c * self.q[j]).sum();
                let rate: f64 = gains.tendon.iter().map(|&(j, c)| c * self.qd[j]).sum();
                let force = (gains.kp * (target - length) - gains.kd * rate)
                    .clamp(-gains.force_limit, gains.force_limit);
                self.torques_nm[a] = force;
                for &(j, c) in &gains.tendon {
                    self.tau[j] += c * force;
                }
                continue;
            }
            let j = gains.joint;
            let stiffness = gains.kp * (target - self.q[j]);
            let unclamped = stiffness - gains.kd * self.qd[j];
            let torque = unclamped.clamp(-gains.force_limit, gains.force_limit);
            self.torques_nm[a] = torque;
            if self.implicit_servo_damping && gains.kd > 0.0 && unclamped.abs() < gains.force_limit
            {
                self.tau[j] += stiffness;
                self.servo_damping[j] += gains.kd;
            } else {
                self.tau[j] += torque;
            }
        }
        for c in &self.couplings {
            let e = self.q[c.follower] - c.ratio * self.q[c.leader];
            let e_dot = self.qd[c.follower] - c.ratio * self.qd[c.leader];
            let s = c.stiffness * e + c.damping * e_dot;
            self.tau[c.follower] -= s;
            self.tau[c.leader] += c.ratio * s;
        }
        for &(joint, stiffness, reference) in &self.springs {
            self.tau[joint] -= stiffness * (self.q[joint] - reference);
        }
    }

    /// Writes `self.tau` as torque pairs (revolute joints) or force pairs (prismatic joints) on
    /// the link bodies, replacing last step's (Rapier keeps a body's forces until they are
    /// reset: a floating base, the free root of a multibody, is reset too, or the reactions
    /// of its joints would add up step after step). Fixed parents (the world) take no
    /// reaction.
    pub(super) fn apply_joint_forces(&mut self) {
        for b in &self.map.bodies {
            let carries_reactions = match b.kind {
                BodyKind::Link => true,
                BodyKind::Free => self
                    .world
                    .multibody_joints
                    .rigid_body_link(b.handle)
                    .is_some(),
                BodyKind::Fixed => false,
            };
            if carries_reactions {
                if let Some(rb) = self.world.bodies.get_mut(b.handle) {
                    rb.reset_torques(false);
                    rb.reset_forces(false);
                }
            }
        }
        for (joint, &tau) in self.map.joints.iter().zip(&self.tau) {
            if tau == 0.0 {
                continue;
            }
            let Some(child) = self.world.bodies.get_mut(joint.child) else {
                continue;
            };
            let along = *child.rotation() * joint.axis_in_child * tau as f32;
            match joint.kind {
                JointKind::Revolute => {
                    child.add_torque(along, false);
                    if let Some(parent) = self.world.bodies.get_mut(joint.parent) {
                        if parent.is_dynamic() {
                            parent.add_torque(-along, false);
                        }
                    }
                }
                JointKind::Prismatic => {
                    // Both forces act at one point, so they make no moment on the joints
                    // above: only the slide's own coordinate feels them.
                    let point = child.center_of_mass();
                    child.add_force(along, false);
                    if let Some(parent) = self.world.bodies.get_mut(joint.parent) {
                        if parent.is_dynamic() {
                            parent.add_force_at_point(-along, point, false);
                        }
                    }
                }
            }
        }
    }

    /// Adds this step's servo damping to the joints' own damping in Rapier's per-DoF damping
    /// (`on`), or puts the joints' own damping back (`!on`). Rapier integrates that damping
    /// implicitly: `dt·d` on the mass-matrix diagonal, with the force `−d·q̇` (so `kd·dt/I`
    /// may be any size, where an explicit `−kd·q̇` diverges beyond 2).
    pub(super) fn write_servo_damping(&mut self, on: bool) {
        for (j, joint) in self.map.joints.iter().enumerate() {
            let extra = self.servo_damping[j];
            if extra == 0.0 {
                continue;
            }
            let Some(mb) = self
                .world
                .multibody_joints
                .get_multibody_mut(joint.multibody)
            else {
                continue;
            };
            let own = self.dynamics.joint_damping[j];
            mb.damping_mut()[joint.dof] = if on { (own + extra) as f32 } else { own as f32 };
        }
    }

    /// Keeps a joint's limit row in Rapier's solver only while the joint is outside its range.
    ///
    /// Rapier's limit row can only push once the limit is already violated (its impulse bounds
    /// are zero otherwise), yet it costs a solve with the 24×24 mass matrix every step. Adding
    /// it only when it can act gives the same impulses and saves that work.
    pub(super) fn update_active_limits(&mut self) {
        for (j, joint) in self.map.joints.iter().enumerate() {
            let [lo, hi] = self.dynamics.joint_range_rad[j];
            if !(lo.is_finite() || hi.is_finite()) {
                continue;
            }
            // The comparison Rapier makes, in its own precision.
            let q = self.q[j] as f32;
            let violated = q < lo as f32 || q > hi as f32;
            let Some(mb) = self
                .world
                .multibody_joints
                .get_multibody_mut(joint.multibody)
            else {
                continue;
            };
            let Some(link) = mb.link_mut(joint.link_id) else {
                continue;
            };
            let (_, mask) = joint.limit_axis();
            let axes = &mut link.joint.data.limit_axes;
            if axes.contains(mask) != violated {
                axes.set(mask, violated);
            }
        }
    }
}
