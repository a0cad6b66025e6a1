//! Full state save/restore, mapping MuJoCo's `qpos`/`qvel` to the canonical layout.
//!
//! MuJoCo's free joint stores the body origin's position and the orientation `[w x y z]` in
//! `qpos`, and in `qvel` the origin's linear velocity in the world frame followed by the
//! angular velocity in the BODY frame; [`SimState`] holds the angular velocity in the world
//! frame. `engine_cache` carries what a bit-identical restore needs beyond that:
//! `qacc_warmstart` (the solver's warm start, `nv` values), then per free body the raw
//! body-frame angular velocity (3 values), used whenever the state's world-frame value is
//! exactly what it rotates to, so the frame conversion loses no bits on a round trip.

use glam::{DQuat, DVec3};
use inhand_core::math::{is_finite_vec, Pose, Twist};
use inhand_core::{FreeBodyState, SimError, SimState, Simulator};

use crate::MujocoSimulator;

impl MujocoSimulator {
    fn free_rotation(qpos: &[f64], adr: usize) -> DQuat {
        DQuat::from_xyzw(qpos[adr + 4], qpos[adr + 5], qpos[adr + 6], qpos[adr + 3])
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
        let ctrl = self.data.ctrl();
        SimState {
            time_s: self.data.time(),
            joint_positions_rad: self.map.joint_qpos.iter().map(|&a| qpos[a]).collect(),
            joint_velocities_rad_s: self.map.joint_dof.iter().map(|&a| qvel[a]).collect(),
            free_bodies,
            actuator_targets_rad: self.map.actuator_id.iter().map(|&a| ctrl[a]).collect(),
            engine_cache,
        }
    }

    fn check_state(&self, s: &SimState) -> Result<(), SimError> {
        let len = |what, expected, got| {
            if expected == got {
                Ok(())
            } else {
                Err(SimError::WrongLength {
                    what,
                    expected,
                    got,
                })
            }
        };
        let nj = self.layout.num_joints();
        len("joint positions", nj, s.joint_positions_rad.len())?;
        len("joint velocities", nj, s.joint_velocities_rad_s.len())?;
        let nfree = self.layout.free_bodies.len();
        len("free bodies", nfree, s.free_bodies.len())?;
        if !s.engine_cache.is_empty() {
            let nv = self.data.model().ffi().nv as usize;
            len("engine cache", nv + 3 * nfree, s.engine_cache.len())?;
        }
        if !s.time_s.is_finite() {
            return Err(not_finite("time", 0, "time_s", s.time_s));
        }
        let joints = s.joint_positions_rad.iter().zip(&s.joint_velocities_rad_s);
        for (j, (&q, &v)) in joints.enumerate() {
            let name = &self.layout.joint_names[j];
            if !q.is_finite() {
                return Err(not_finite("joint positions", j, name, q));
            }
            if !v.is_finite() {
                return Err(not_finite("joint velocities", j, name, v));
            }
        }
        for (k, fb) in s.free_bodies.iter().enumerate() {
            let name = &self.layout.body_names[self.layout.free_bodies[k]];
            let q = fb.pose.rotation;
            let finite = is_finite_vec(fb.pose.position_m)
                && [q.x, q.y, q.z, q.w].iter().all(|v| v.is_finite())
                && is_finite_vec(fb.twist.linear_m_s)
                && is_finite_vec(fb.twist.angular_rad_s);
            if !finite {
                return Err(not_finite("free bodies", k, name, f64::NAN));
            }
            if q.length() < 1e-9 {
                return Err(SimError::OutOfRange {
                    what: "free-body quaternion norm",
                    index: k,
                    name: name.clone(),
                    value: q.length(),
                    min: 1e-9,
                    max: f64::INFINITY,
                });
            }
        }
        if let Some((i, &v)) = s
            .engine_cache
            .iter()
            .enumerate()
            .find(|(_, v)| !v.is_finite())
        {
            return Err(not_finite("engine cache", i, "engine_cache", v));
        }
        self.layout.check_actuator_targets(&s.actuator_targets_rad)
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
            let mut rot = fb.pose.rotation;
            // Unit quaternions (as MuJoCo keeps them) are stored untouched, bit for bit.
            if (rot.length() - 1.0).abs() > 1e-12 {
                rot = rot.normalize();
            }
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

        let qvel = self.data.qvel_mut();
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

fn not_finite(what: &'static str, index: usize, name: &str, value: f64) -> SimError {
    SimError::NotFinite {
        what,
        index,
        name: name.to_string(),
        value,
    }
}
