//! The full, restorable state of a simulation.

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::layout::ModelLayout;
use crate::math::{Pose, Twist};

/// Pose and twist of one free body (world frame; the twist's linear part is the velocity of the
/// body origin).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FreeBodyState {
    /// World pose of the body frame.
    pub pose: Pose,
    /// Velocity of the body origin and angular velocity, world frame.
    pub twist: Twist,
}

/// Rotation and angular velocity of one ball joint (see [`crate::scene::BallJoint`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BallJointState {
    /// Rotation of the body relative to its rest frame (unit quaternion).
    pub rotation: DQuat,
    /// Angular velocity of the body relative to its parent, in the body frame, rad/s.
    pub angular_velocity_rad_s: DVec3,
}

impl Default for BallJointState {
    fn default() -> Self {
        Self {
            rotation: DQuat::IDENTITY,
            angular_velocity_rad_s: DVec3::ZERO,
        }
    }
}

/// Everything needed to put a simulator back exactly where it was.
///
/// `set_state(&s)` followed by the same inputs reproduces, bit for bit on the same backend and
/// build, the steps that followed `state()`. Engine-private solver caches (warm starts) travel
/// in `engine_cache`, which other backends ignore.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SimState {
    /// Simulated time, s.
    pub time_s: f64,
    /// In `ModelLayout::joint_names` order; rad, or m for prismatic joints (see
    /// `ModelLayout::joint_kinds`).
    pub joint_positions_rad: Vec<f64>,
    /// Same order; rad/s, or m/s for prismatic joints.
    pub joint_velocities_rad_s: Vec<f64>,
    /// In `ModelLayout::free_bodies` order.
    pub free_bodies: Vec<FreeBodyState>,
    /// In `ModelLayout::ball_joint_names` order (absent in states saved before ball joints
    /// existed, which had none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ball_joints: Vec<BallJointState>,
    /// In `ModelLayout::actuator_names` order; rad, or m on prismatic joints.
    pub actuator_targets_rad: Vec<f64>,
    /// Opaque, backend-specific warm-start data; empty means "cold start".
    pub engine_cache: Vec<f64>,
}

/// Largest accepted deviation of a free body's orientation quaternion from unit norm in a
/// restored state: `|‖q‖ − 1| ≤ 1e-5`.
///
/// Wide enough for any quaternion normalized in f32 or f64 (f32 round-off leaves
/// `|‖q‖ − 1|` below about 5·10⁻⁷) or written out with 7 significant digits; narrow enough that a
/// quaternion built by hand without normalizing it (or a corrupted one) is an error, not a
/// silently different orientation.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-5;

impl SimState {
    /// The one rule every backend's `Simulator::set_state` applies before touching the engine.
    ///
    /// In this order, stopping at the first failure:
    /// 1. lengths: `joint_positions_rad` and `joint_velocities_rad_s` have one value per
    ///    layout joint, `free_bodies` one entry per layout free body, `actuator_targets_rad` one
    ///    value per actuator, `ball_joints` one entry per layout ball joint
    ///    ([`SimError::WrongLength`]);
    /// 2. every number is finite — time, joint positions and velocities, actuator targets,
    ///    free-body positions, quaternions and twists, ball-joint quaternions and angular
    ///    velocities, and the opaque `engine_cache` ([`SimError::NotFinite`]);
    /// 3. every free-body and ball-joint quaternion satisfies `|‖q‖ − 1| ≤` [`QUATERNION_NORM_TOLERANCE`]
    ///    ([`SimError::OutOfRange`] with `what = "free-body quaternion norm"`);
    /// 4. actuator targets pass [`ModelLayout::check_actuator_targets`] (inside each target
    ///    range, 1e-6 rad slack).
    ///
    /// An accepted quaternion is then normalized by the backend with [`unit_rotation`], so a
    /// restore never runs a non-unit orientation, while states that came out of `state()` are
    /// restored bit for bit. The `engine_cache` length is backend-specific and checked (or
    /// ignored) by the backend.
    pub fn validate(&self, layout: &ModelLayout) -> Result<(), SimError> {
        let len = SimError::check_length;
        let nj = layout.num_joints();
        len("joint positions", nj, self.joint_positions_rad.len())?;
        len("joint velocities", nj, self.joint_velocities_rad_s.len())?;
        len(
            "free bodies",
            layout.free_bodies.len(),
            self.free_bodies.len(),
        )?;
        len(
            "actuator targets",
            layout.num_actuators(),
            self.actuator_targets_rad.len(),
        )?;
        len(
            "ball joints",
            layout.ball_joint_names.len(),
            self.ball_joints.len(),
        )?;

        let not_finite = |what: &'static str, index: usize, name: &str, value: f64| {
            Err(SimError::NotFinite {
                what,
                index,
                name: name.to_string(),
                value,
            })
        };
        if !self.time_s.is_finite() {
            return not_finite("time", 0, "time_s", self.time_s);
        }
        for (what, values, names) in [
            (
                "joint positions",
                &self.joint_positions_rad,
                &layout.joint_names,
            ),
            (
                "joint velocities",
                &self.joint_velocities_rad_s,
                &layout.joint_names,
            ),
            (
                "actuator targets",
                &self.actuator_targets_rad,
                &layout.actuator_names,
            ),
        ] {
            if let Some((i, &v)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return not_finite(what, i, &names[i], v);
            }
        }
        for (k, fb) in self.free_bodies.iter().enumerate() {
            let name = &layout.body_names[layout.free_bodies[k]];
            let q = fb.pose.rotation;
            let fields: [(&'static str, &[f64]); 4] = [
                ("free-body position", &fb.pose.position_m.to_array()),
                ("free-body quaternion", &[q.x, q.y, q.z, q.w]),
                ("free-body linear velocity", &fb.twist.linear_m_s.to_array()),
                (
                    "free-body angular velocity",
                    &fb.twist.angular_rad_s.to_array(),
                ),
            ];
            for (what, values) in fields {
                if let Some(&v) = values.iter().find(|v| !v.is_finite()) {
                    return not_finite(what, k, name, v);
                }
            }
        }
        for (k, ball) in self.ball_joints.iter().enumerate() {
            let q = ball.rotation;
            let fields: [(&'static str, &[f64]); 2] = [
                ("ball-joint quaternion", &[q.x, q.y, q.z, q.w]),
                (
                    "ball-joint angular velocity",
                    &ball.angular_velocity_rad_s.to_array(),
                ),
            ];
            for (what, values) in fields {
                if let Some(&v) = values.iter().find(|v| !v.is_finite()) {
                    return not_finite(what, k, &layout.ball_joint_names[k], v);
                }
            }
        }
        if let Some((i, &v)) = self
            .engine_cache
            .iter()
            .enumerate()
            .find(|(_, v)| !v.is_finite())
        {
            return not_finite("engine cache", i, "engine_cache", v);
        }

        for (k, fb) in self.free_bodies.iter().enumerate() {
            let norm = fb.pose.rotation.length();
            if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
                return Err(SimError::OutOfRange {
                    what: "free-body quaternion norm",
                    index: k,
                    name: layout.body_names[layout.free_bodies[k]].clone(),
                    value: norm,
                    min: 1.0 - QUATERNION_NORM_TOLERANCE,
                    max: 1.0 + QUATERNION_NORM_TOLERANCE,
                });
            }
        }
        for (k, ball) in self.ball_joints.iter().enumerate() {
            let norm = ball.rotation.length();
            if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
                return Err(SimError::OutOfRange {
                    what: "ball-joint quaternion norm",
                    index: k,
                    name: layout.ball_joint_names[k].clone(),
                    value: norm,
                    min: 1.0 - QUATERNION_NORM_TOLERANCE,
                    max: 1.0 + QUATERNION_NORM_TOLERANCE,
                });
            }
        }
        layout.check_actuator_targets(&self.actuator_targets_rad)
    }
}

/// Scales an accepted (see [`SimState::validate`]) orientation to unit norm, returning it
/// untouched, bit for bit, when it is already unit to within `keep_within`.
///
/// Backends pass their engine's precision: a quaternion the engine normalized itself is kept
/// exactly, so `set_state(&sim.state())` loses no bits, and anything else becomes unit.
pub fn unit_rotation(q: DQuat, keep_within: f64) -> DQuat {
    if (q.length() - 1.0).abs() <= keep_within {
        q
    } else {
        q.normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Actuator, Body, FreeJoint, Inertial, Joint, RevoluteJoint, Scene};
    use glam::DVec3;

    fn layout() -> ModelLayout {
        let inertial = Inertial {
            mass_kg: 0.1,
            com_m: DVec3::ZERO,
            principal_inertia_kg_m2: DVec3::splat(1e-4),
            principal_axes: DQuat::IDENTITY,
        };
        let mut scene = Scene::new("validate");
        scene.add_body(Body {
            name: "link".into(),
            parent: None,
            pose_in_parent: Pose::IDENTITY,
            joint: Joint::Revolute(RevoluteJoint {
                name: "hinge".into(),
                axis: DVec3::Z,
                range_rad: Some([-1.0, 1.0]),
                damping_nm_s_per_rad: 0.0,
                armature_kg_m2: 0.0,
                friction_loss_nm: 0.0,
            }),
            geoms: Vec::new(),
            inertial: inertial.clone(),
            sites: Vec::new(),
        });
        scene.add_body(Body {
            name: "ball".into(),
            parent: None,
            pose_in_parent: Pose::IDENTITY,
            joint: Joint::Free(FreeJoint {
                name: "ball_free".into(),
                damping: 0.0,
            }),
            geoms: Vec::new(),
            inertial,
            sites: Vec::new(),
        });
        scene.actuators.push(Actuator {
            name: "servo".into(),
            joint: "hinge".into(),
            kp_nm_per_rad: 1.0,
            kd_nm_s_per_rad: 0.0,
            force_limit_nm: 1.0,
            target_range_rad: [-0.5, 0.5],
            tendon: Vec::new(),
        });
        ModelLayout::new(&scene)
    }

    fn good() -> SimState {
        SimState {
            time_s: 0.0,
            joint_positions_rad: vec![0.1],
            joint_velocities_rad_s: vec![0.0],
            free_bodies: vec![FreeBodyState::default()],
            ball_joints: Vec::new(),
            actuator_targets_rad: vec![0.2],
            engine_cache: Vec::new(),
        }
    }

    #[test]
    fn ball_joint_states_are_checked_like_free_bodies() {
        let mut scene = Scene::new("ball");
        scene.add_body(Body {
            name: "arm".into(),
            parent: None,
            pose_in_parent: Pose::IDENTITY,
            joint: Joint::Ball(crate::scene::BallJoint {
                name: "shoulder".into(),
                max_angle_rad: Some(1.0),
                damping_nm_s_per_rad: 0.0,
                armature_kg_m2: 0.0,
                friction_loss_nm: 0.0,
            }),
            geoms: Vec::new(),
            inertial: Inertial {
                mass_kg: 1.0,
                com_m: DVec3::ZERO,
                principal_inertia_kg_m2: DVec3::splat(1e-2),
                principal_axes: DQuat::IDENTITY,
            },
            sites: Vec::new(),
        });
        let layout = ModelLayout::new(&scene);
        assert_eq!(layout.ball_joint("shoulder"), Ok(0));
        let good = SimState {
            ball_joints: vec![BallJointState::default()],
            ..Default::default()
        };
        assert_eq!(good.validate(&layout), Ok(()));
        let mut s = good.clone();
        s.ball_joints.clear();
        assert!(matches!(
            s.validate(&layout),
            Err(SimError::WrongLength {
                what: "ball joints",
                ..
            })
        ));
        let mut s = good.clone();
        s.ball_joints[0].angular_velocity_rad_s.y = f64::NAN;
        assert!(matches!(
            s.validate(&layout),
            Err(SimError::NotFinite {
                what: "ball-joint angular velocity",
                ..
            })
        ));
        let mut s = good.clone();
        s.ball_joints[0].rotation = DQuat::from_xyzw(0.0, 0.0, 0.0, 0.5);
        assert!(matches!(
            s.validate(&layout),
            Err(SimError::OutOfRange {
                what: "ball-joint quaternion norm",
                ..
            })
        ));
        // States saved before ball joints existed have no field: they read as none.
        let json = serde_json::to_string(&SimState::default()).unwrap();
        assert!(!json.contains("ball_joints"));
        let back: SimState = serde_json::from_str(&json).unwrap();
        assert!(back.ball_joints.is_empty());
        // An out-of-range limit is a scene error.
        if let Joint::Ball(ball) = &mut scene.bodies[0].joint {
            ball.max_angle_rad = Some(4.0);
        }
        assert!(scene.validate().is_err());
    }

    #[test]
    fn the_rule_is_lengths_then_finiteness_then_norms_then_ranges() {
        let layout = layout();
        assert_eq!(good().validate(&layout), Ok(()));
        let mut s = good();
        s.actuator_targets_rad.clear();
        s.time_s = f64::NAN;
        assert!(matches!(
            s.validate(&layout),
            Err(SimError::WrongLength {
                what: "actuator targets",
                ..
            })
        ));
        let mut s = good();
        s.free_bodies[0].pose.rotation = DQuat::from_xyzw(0.0, 0.0, 0.0, 2.0);
        s.joint_velocities_rad_s[0] = f64::INFINITY;
        assert!(matches!(
            s.validate(&layout),
            Err(SimError::NotFinite {
                what: "joint velocities",
                ..
            })
        ));
        let mut s = good();
        s.free_bodies[0].pose.rotation = DQuat::from_xyzw(0.0, 0.0, 0.0, 1.0 + 2e-5);
        s.actuator_targets_rad[0] = 3.0;
        assert!(matches!(
            s.validate(&layout),
            Err(SimError::OutOfRange {
                what: "free-body quaternion norm",
                ..
            })
        ));
        let mut s = good();
        s.free_bodies[0].pose.rotation = DQuat::from_xyzw(0.0, 0.0, 0.0, 1.0 - 9e-6);
        assert_eq!(s.validate(&layout), Ok(()));
        s.actuator_targets_rad[0] = 0.6;
        assert!(matches!(
            s.validate(&layout),
            Err(SimError::OutOfRange {
                what: "actuator targets",
                ..
            })
        ));
        let mut s = good();
        s.engine_cache = vec![1.0, f64::NAN];
        assert!(matches!(
            s.validate(&layout),
            Err(SimError::NotFinite {
                what: "engine cache",
                index: 1,
                ..
            })
        ));
    }

    #[test]
    fn unit_rotation_keeps_unit_quaternions_bit_for_bit() {
        let q = DQuat::from_rotation_z(0.7);
        assert_eq!(unit_rotation(q, 1e-12), q);
        let scaled = q * (1.0 + 5e-6);
        let n = unit_rotation(scaled, 1e-12);
        assert!((n.length() - 1.0).abs() < 1e-15);
        assert_eq!(unit_rotation(scaled, 1e-5), scaled);
    }
}
