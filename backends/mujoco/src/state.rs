//! Full state save/restore, mapping MuJoCo's `qpos`/`qvel` to the canonical layout.
//!
//! A ball joint's `qpos` is its quaternion `[w x y z]` and its `qvel` the angular velocity in
//! the body frame, exactly [`BallJointState`]'s convention: both are copied untouched.
//!
//! MuJoCo's free joint stores the body origin's position and the orientation `[w x y z]` in
//! `qpos`, and in `qvel` the origin's linear velocity in the world frame followed by the
//! angular velocity in the BODY frame; [`SimState`] holds the angular velocity in the world
//! frame. `engine_cache` carries what a bit-identical restore needs beyond that:
//! `qacc_warmstart` (the solver's warm start, `nv` values), then per free body the raw
//! body-frame angular velocity (3 values), used whenever the state's world-frame value is
//! exactly what it rotates to, so the frame conversion loses no bits on a round trip.

use glam::{DQuat, DVec3};
use inhand_core::math::{Pose, Twist};
use inhand_core::state::unit_rotation;
use inhand_core::{BallJointState, FreeBodyState, SimError, SimState, Simulator};

use crate::MujocoSimulator;

/// MuJoCo keeps quaternions normalized in f64: closer to unit than this, one is kept as is.
const KEEP_UNIT_WITHIN: f64 = 1e-12;

impl MujocoSimulator {
    fn free_rotation(qpos: &[f64], adr: usize) -> DQuat {
        DQuat::from_xyzw(qpos[adr + 4], qpos[adr + 5], qpos[adr + 6], qpos[adr + 3])
    }

    /// The ball joints' `qpos` quaternions and `qvel` body-frame angular velocities.
    pub(crate) fn read_ball_joints(&self) -> Vec<BallJointState> {
        let (qpos, qvel) = (self.data.qpos(), self.data.qvel());
        self.map
            .ball_qpos
            .iter()
            .zip(&self.map.ball_dof)
            .map(|(&qa, &da)| BallJointState {
                rotation: DQuat::from_xyzw(qpos[qa + 1], qpos[qa + 2], qpos[qa + 3], qpos[qa]),
                angular_velocity_rad_s: DVec3::new(qvel[da], qvel[da + 1], qvel[da + 2]),
            })
            .collect()
    }

    pub(crate) fn read_state(&self) -> SimState {
        let qpos = self.data.qpos();
        let qvel = self.data.qvel();
        let mut engine_cache = self.data.qacc_warmstart().to_vec();
        let free_bodies = self
            .map
            .free_qpos
            .iter()
            .zip(&self.map.free_dof)
            .map(|(&qa, &da)| {
                let rotation = Self::free_rotation(qpos, qa);
                let local_angular = DVec3::new(qvel[da + 3], qvel[da + 4], qvel[da + 5]);
                engine_cache.extend_from_slice(&local_angular.to_array());
                FreeBodyState {
                    pose: Pose::new(DVec3::new(qpos[qa], qpos[qa + 1], qpos[qa + 2]), rotation),
                    twist: Twist {
                        linear_m_s: DVec3::new(qvel[da], qvel[da + 1], qvel[da + 2]),
                        angular_rad_s: rotation * local_angular,
                    },
                }
            })
            .collect();
        let ball_joints = self.read_ball_joints();
        let ctrl = self.data.ctrl();
        SimState {
            time_s: self.data.time(),
            joint_positions_rad: self.map.joint_qpos.iter().map(|&a| qpos[a]).collect(),
            joint_velocities_rad_s: self.map.joint_dof.iter().map(|&a| qvel[a]).collect(),
            free_bodies,
            ball_joints,
            actuator_targets_rad: self.map.actuator_id.iter().map(|&a| ctrl[a]).collect(),
            engine_cache,
        }
    }

    /// The core's rule ([`SimState::validate`]) plus the length of MuJoCo's engine cache.
    fn check_state(&self, s: &SimState) -> Result<(), SimError> {
        s.validate(&self.layout)?;
        if !s.engine_cache.is_empty() {
            let nv = self.data.model().ffi().nv as usize;
            let expected = nv + 3 * self.layout.free_bodies.len();
            if s.engine_cache.len() != expected {
                return Err(SimError::WrongLength {
                    what: "engine cache",
                    expected,
                    got: s.engine_cache.len(),
                });
            }
        }
        Ok(())
    }

    pub(crate) fn write_state(&mut self, s: &SimState) -> Result<(), SimError> {
        self.check_state(s)?;
        let nv = self.data.model().ffi().nv as usize;
        let map = &self.map;

        let qpos = self.data.qpos_mut();
        for (&adr, &q) in map.joint_qpos.iter().zip(&s.joint_positions_rad) {
            qpos[adr] = q;
        }
        let mut local_angular = Vec::with_capacity(s.free_bodies.len());
        for (k, (fb, &adr)) in s.free_bodies.iter().zip(&map.free_qpos).enumerate() {
            // Unit quaternions (as MuJoCo keeps them) are stored untouched, bit for bit.
            let rot = unit_rotation(fb.pose.rotation, KEEP_UNIT_WITHIN);
            qpos[adr..adr + 3].copy_from_slice(&fb.pose.position_m.to_array());
            qpos[adr + 3..adr + 7].copy_from_slice(&[rot.w, rot.x, rot.y, rot.z]);
            let wanted = fb.twist.angular_rad_s;
            let cached = (!s.engine_cache.is_empty()).then(|| {
                let c = &s.engine_cache[nv + 3 * k..nv + 3 * k + 3];
                DVec3::new(c[0], c[1], c[2])
            });
            local_angular.push(match cached {
                Some(c) if rot * c == wanted => c,
                _ => rot.conjugate() * wanted,
            });
        }

        for (ball, &adr) in s.ball_joints.iter().zip(&map.ball_qpos) {
            let rot = unit_rotation(ball.rotation, KEEP_UNIT_WITHIN);
            qpos[adr..adr + 4].copy_from_slice(&[rot.w, rot.x, rot.y, rot.z]);
        }

        let qvel = self.data.qvel_mut();
        for (ball, &adr) in s.ball_joints.iter().zip(&map.ball_dof) {
            qvel[adr..adr + 3].copy_from_slice(&ball.angular_velocity_rad_s.to_array());
        }
        for (&adr, &v) in map.joint_dof.iter().zip(&s.joint_velocities_rad_s) {
            qvel[adr] = v;
        }
        for ((fb, &adr), w) in s.free_bodies.iter().zip(&map.free_dof).zip(&local_angular) {
            qvel[adr..adr + 3].copy_from_slice(&fb.twist.linear_m_s.to_array());
            qvel[adr + 3..adr + 6].copy_from_slice(&w.to_array());
        }

        let ctrl = self.data.ctrl_mut();
        for (&id, &t) in map.actuator_id.iter().zip(&s.actuator_targets_rad) {
            ctrl[id] = t;
        }
        let warm = self.data.qacc_warmstart_mut();
        if s.engine_cache.is_empty() {
            warm.fill(0.0);
        } else {
            warm.copy_from_slice(&s.engine_cache[..nv]);
        }
        self.data.qfrc_applied_mut().fill(0.0);
        self.data.xfrc_applied_mut().fill([0.0; 6]);
        self.data.set_time(s.time_s);
        // Recompute everything (kinematics, contacts, constraint forces) for the new state.
        // mj_forward reads but does not write qacc_warmstart.
        self.data.forward();
        debug_assert_eq!(self.time_s(), s.time_s);
        Ok(())
    }
}
