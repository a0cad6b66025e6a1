//! Forward kinematics of a [`Scene`] from a [`SimState`], in the scene's own conventions.
//!
//! Every backend reports body poses through [`Simulator::body_pose`], computed by its engine
//! (MuJoCo in f64, Rapier in f32). Anything that must depend on the state alone — the cameras'
//! images, so that one state renders the same on every engine — uses [`body_poses`] instead:
//! the same arithmetic on every backend, bit for bit.

use glam::DQuat;

use crate::error::SimError;
use crate::layout::ModelLayout;
use crate::math::Pose;
use crate::scene::{Joint, Scene};
use crate::simulator::Simulator;
use crate::state::SimState;

/// World pose of every body (in [`Scene::bodies`] order) for the joint positions and free-body
/// poses of `state`.
///
/// Conventions of [`crate::scene`]: a body sits at `parent ∘ pose_in_parent ∘ J(q)` where
/// `J(q)` rotates by `q` rad about the revolute joint's axis, translates by `q·axis` m along a
/// prismatic joint's axis, is the ball joint's `state.ball_joints` rotation (normalized) and
/// the identity for a fixed joint; a free body is at its
/// `state.free_bodies` pose (orientation normalized). Only the lengths of
/// `joint_positions_rad` and `free_bodies` are checked, and their values for finiteness.
pub fn body_poses(scene: &Scene, state: &SimState) -> Result<Vec<Pose>, SimError> {
    let layout = ModelLayout::new(scene);
    SimError::check_length(
        "joint positions",
        layout.num_joints(),
        state.joint_positions_rad.len(),
    )?;
    SimError::check_length(
        "free bodies",
        layout.free_bodies.len(),
        state.free_bodies.len(),
    )?;
    let mut joint_index = vec![usize::MAX; scene.bodies.len()];
    for (j, &body) in layout.joint_bodies.iter().enumerate() {
        joint_index[body] = j;
    }
    SimError::check_length(
        "ball joints",
        layout.ball_joint_bodies.len(),
        state.ball_joints.len(),
    )?;
    let mut ball_index = vec![usize::MAX; scene.bodies.len()];
    for (k, &body) in layout.ball_joint_bodies.iter().enumerate() {
        ball_index[body] = k;
    }
    let mut free_index = vec![usize::MAX; scene.bodies.len()];
    for (f, &body) in layout.free_bodies.iter().enumerate() {
        free_index[body] = f;
    }
    let mut poses: Vec<Pose> = Vec::with_capacity(scene.bodies.len());
    for (i, body) in scene.bodies.iter().enumerate() {
        let parent = body.parent.map_or(Pose::IDENTITY, |p| poses[p]);
        let rest = parent.compose(&body.pose_in_parent);
        let q = |what: &'static str| {
            let j = joint_index[i];
            let v = state.joint_positions_rad[j];
            if v.is_finite() {
                Ok(v)
            } else {
                Err(SimError::NotFinite {
                    what,
                    index: j,
                    name: layout.joint_names[j].clone(),
                    value: v,
                })
            }
        };
        let pose = match &body.joint {
            Joint::Fixed => rest,
            Joint::Revolute(j) => rest.compose(&Pose::new(
                Default::default(),
                DQuat::from_axis_angle(j.axis, q("joint position")?),
            )),
            Joint::Prismatic(j) => {
                rest.compose(&Pose::from_position(j.axis * q("joint position")?))
            }
            Joint::Ball(j) => {
                let k = ball_index[i];
                let r = state.ball_joints[k].rotation;
                let len = r.length();
                if !(len.is_finite() && len > 1e-12) {
                    return Err(SimError::NotFinite {
                        what: "ball-joint rotation",
                        index: k,
                        name: j.name.clone(),
                        value: len,
                    });
                }
                rest.compose(&Pose::new(Default::default(), r / len))
            }
            Joint::Free(_) => {
                let f = free_index[i];
                let p = state.free_bodies[f].pose;
                let r = p.rotation;
                let finite = crate::math::is_finite_vec(p.position_m)
                    && [r.x, r.y, r.z, r.w].iter().all(|v| v.is_finite());
                if !finite {
                    return Err(SimError::NotFinite {
                        what: "free-body pose",
                        index: f,
                        name: body.name.clone(),
                        value: f64::NAN,
                    });
                }
                let len = r.length();
                if len <= 1e-12 {
                    return Err(SimError::OutOfRange {
                        what: "free-body quaternion norm",
                        index: f,
                        name: body.name.clone(),
                        value: len,
                        min: 1e-12,
                        max: f64::INFINITY,
                    });
                }
                Pose::new(p.position_m, r / len)
            }
        };
        poses.push(pose);
    }
    Ok(poses)
}

/// World pose of every body as a simulator's engine reports it ([`Simulator::body_pose`]).
///
/// Engines round differently (Rapier works in f32), so two backends in the same state agree
/// to about 1e-6 m here; [`body_poses`] of their states is the engine-independent answer.
pub fn simulator_body_poses(sim: &dyn Simulator) -> Vec<Pose> {
    (0..sim.scene().bodies.len())
        .map(|b| sim.body_pose(b))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Body, FreeJoint, Geom, Inertial, PrismaticJoint, RevoluteJoint, Shape};
    use glam::DVec3;

    /// A body with a 0.1 m sphere and 1 kg, at `at` in its parent.
    fn body(name: &str, parent: Option<usize>, at: DVec3, joint: Joint) -> Body {
        Body {
            name: name.into(),
            parent,
            pose_in_parent: Pose::from_position(at),
            joint,
            geoms: vec![Geom::new(
                format!("{name}_g"),
                Shape::Sphere { radius_m: 0.1 },
                Pose::IDENTITY,
                1.0,
            )],
            inertial: Inertial {
                mass_kg: 1.0,
                com_m: DVec3::ZERO,
                principal_inertia_kg_m2: DVec3::splat(0.01),
                principal_axes: DQuat::IDENTITY,
            },
            sites: Vec::new(),
        }
    }

    /// A hinge about z at (0, 0, 1), a slider along the hinged link's x, and a loose ball.
    fn two_link_scene() -> Scene {
        let mut scene = Scene::new("two_link");
        scene.add_body(body(
            "hinge",
            None,
            DVec3::new(0.0, 0.0, 1.0),
            Joint::Revolute(RevoluteJoint {
                name: "j0".into(),
                axis: DVec3::Z,
                range_rad: None,
                damping_nm_s_per_rad: 0.0,
                armature_kg_m2: 0.0,
                friction_loss_nm: 0.0,
            }),
        ));
        scene.add_body(body("child", Some(0), DVec3::X, Joint::Fixed));
        scene.add_body(body(
            "slider",
            Some(0),
            DVec3::X,
            Joint::Prismatic(PrismaticJoint {
                name: "j1".into(),
                axis: DVec3::X,
                range_m: None,
                damping_n_s_per_m: 0.0,
                armature_kg: 0.0,
                friction_loss_n: 0.0,
            }),
        ));
        scene.add_body(body(
            "ball",
            None,
            DVec3::ZERO,
            Joint::Free(FreeJoint {
                name: "free".into(),
                damping: 0.0,
            }),
        ));
        scene.validate().unwrap();
        scene
    }

    #[test]
    fn revolute_prismatic_and_free_bodies_follow_the_conventions() {
        let scene = two_link_scene();
        let mut state = SimState {
            joint_positions_rad: vec![std::f64::consts::FRAC_PI_2, 0.25],
            free_bodies: vec![Default::default()],
            ..Default::default()
        };
        state.free_bodies[0].pose =
            Pose::new(DVec3::new(1.0, 2.0, 3.0), DQuat::from_rotation_x(0.3) * 2.0);
        let poses = body_poses(&scene, &state).unwrap();
        // Link 1 turns a quarter about z at (0, 0, 1): its child offset (1, 0, 0) points to +y.
        assert!((poses[0].position_m - DVec3::new(0.0, 0.0, 1.0)).length() < 1e-12);
        assert!((poses[1].position_m - DVec3::new(0.0, 1.0, 1.0)).length() < 1e-12);
        // The slider moves 0.25 m along its local x, which the hinge turned to world +y.
        assert!((poses[2].position_m - DVec3::new(0.0, 1.25, 1.0)).length() < 1e-12);
        assert!((poses[3].rotation.length() - 1.0).abs() < 1e-12);
        assert_eq!(poses[3].position_m, DVec3::new(1.0, 2.0, 3.0));
        state.joint_positions_rad.pop();
        assert!(matches!(
            body_poses(&scene, &state),
            Err(SimError::WrongLength { .. })
        ));
    }

    #[test]
    fn a_ball_joint_turns_its_body_about_its_origin() {
        let mut scene = Scene::new("ball");
        scene.add_body(body("base", None, DVec3::new(0.0, 0.0, 1.0), Joint::Fixed));
        let mut arm = body(
            "arm",
            Some(0),
            DVec3::new(0.1, 0.0, 0.0),
            Joint::Ball(crate::scene::BallJoint {
                name: "shoulder".into(),
                max_angle_rad: None,
                damping_nm_s_per_rad: 0.0,
                armature_kg_m2: 0.0,
                friction_loss_nm: 0.0,
            }),
        );
        arm.pose_in_parent.rotation = DQuat::from_rotation_z(0.5);
        scene.add_body(arm);
        scene.add_body(body(
            "hand",
            Some(1),
            DVec3::new(0.0, 0.0, -0.3),
            Joint::Fixed,
        ));
        scene.validate().unwrap();
        let turn = DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2);
        let mut state = SimState {
            ball_joints: vec![crate::state::BallJointState {
                rotation: turn * 3.0,
                angular_velocity_rad_s: DVec3::ZERO,
            }],
            ..Default::default()
        };
        let poses = body_poses(&scene, &state).unwrap();
        // The shoulder stays put; the hand, 0.3 m down the arm, swings to the arm's −y (which
        // the rest rotation turned by 0.5 rad about z); the rotation is normalized.
        assert!((poses[1].position_m - DVec3::new(0.1, 0.0, 1.0)).length() < 1e-12);
        let arm_y = DQuat::from_rotation_z(0.5) * DVec3::Y;
        let want = DVec3::new(0.1, 0.0, 1.0) + arm_y * 0.3;
        assert!(
            (poses[2].position_m - want).length() < 1e-12,
            "{:?}",
            poses[2]
        );
        assert!((poses[1].rotation.length() - 1.0).abs() < 1e-12);
        state.ball_joints.clear();
        assert!(matches!(
            body_poses(&scene, &state),
            Err(SimError::WrongLength {
                what: "ball joints",
                ..
            })
        ));
    }
}
