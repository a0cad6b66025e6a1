//! The Shadow Hand + cube scene on Rapier: builds, steps, holds its pose, rejects bad input.

use inhand_assets::scenes::{hand_scene, HandSceneConfig};
use inhand_core::{SimError, Simulator};
use inhand_rapier::RapierSimulator;

fn hand() -> RapierSimulator {
    let scene = hand_scene(&HandSceneConfig::palm_up_with_cube());
    RapierSimulator::new(&scene).expect("hand scene builds")
}

#[test]
fn hand_holds_zero_pose_under_gravity() {
    let mut sim = hand();
    let n = sim.layout().num_joints();
    let targets = vec![0.0; sim.layout().num_actuators()];
    sim.set_actuator_targets(&targets).expect("valid targets");
    let mut q = vec![0.0; n];
    let mut max_err = 0.0f64;
    let mut worst = 0;
    // One simulated second at 60 Hz control.
    for _ in 0..60 {
        sim.step().expect("stable");
        sim.joint_positions(&mut q);
        for (j, &v) in q.iter().enumerate() {
            if v.abs() > max_err {
                max_err = v.abs();
                worst = j;
            }
        }
    }
    println!(
        "max |q| over 1 s holding zero: {max_err:.4} rad at {}",
        sim.layout().joint_names[worst]
    );
    // The wrist servo (kp 5) carries the whole hand: a few degrees of sag is physics, not error.
    assert!(
        max_err < 0.15,
        "hand drifted {max_err} rad at joint {worst}"
    );
    // Nothing is flying away.
    let mut qd = vec![0.0; n];
    sim.joint_velocities(&mut qd);
    assert!(qd.iter().all(|v| v.abs() < 0.5), "still moving: {qd:?}");
}

#[test]
fn hand_tracks_a_flexion_target() {
    let mut sim = hand();
    let layout = sim.layout().clone();
    let mut targets = vec![0.0; layout.num_actuators()];
    let a = layout.actuator("A_FFJ2").expect("actuator");
    targets[a] = 0.8;
    sim.set_actuator_targets(&targets).expect("valid");
    for _ in 0..60 {
        sim.step().expect("stable");
    }
    let mut q = vec![0.0; layout.num_joints()];
    sim.joint_positions(&mut q);
    let j = layout.actuator_joints[a];
    println!("FFJ2 after 1 s toward 0.8: {:.4}", q[j]);
    assert!((q[j] - 0.8).abs() < 0.1, "FFJ2 at {}", q[j]);
    let mut tau = vec![0.0; layout.num_actuators()];
    sim.actuator_torques(&mut tau);
    assert!(tau.iter().all(|t| t.is_finite()));
}

#[test]
fn nan_and_out_of_range_targets_are_typed_errors() {
    let mut sim = hand();
    let mut targets = vec![0.0; sim.layout().num_actuators()];
    targets[3] = f64::NAN;
    assert!(matches!(
        sim.set_actuator_targets(&targets),
        Err(SimError::NotFinite { index: 3, .. })
    ));
    targets[3] = 100.0;
    assert!(matches!(
        sim.set_actuator_targets(&targets),
        Err(SimError::OutOfRange { index: 3, .. })
    ));
    assert!(matches!(
        sim.set_actuator_targets(&targets[..2]),
        Err(SimError::WrongLength { .. })
    ));
}

#[test]
fn kinematics_follow_the_scene_conventions() {
    use inhand_core::glam::DQuat;
    use inhand_core::math::{rotation_distance_rad, Pose};
    let mut sim = hand();
    let scene = sim.scene().clone();
    let rest = scene.rest_poses();
    for (i, pose) in rest.iter().enumerate() {
        let got = sim.body_pose(i);
        assert!(
            (got.position_m - pose.position_m).length() < 1e-5
                && rotation_distance_rad(got.rotation, pose.rotation) < 1e-5,
            "body {} not at its rest pose",
            scene.bodies[i].name
        );
    }
    // A positive joint angle turns the child about +axis (right-hand rule), through its origin.
    let layout = sim.layout().clone();
    let j = layout.joint("FFJ2").expect("joint");
    let mut state = sim.state();
    state.engine_cache.clear();
    state.joint_positions_rad[j] = 0.7;
    state.joint_velocities_rad_s[j] = 1.5;
    sim.set_state(&state).expect("restore");
    let body = layout.joint_bodies[j];
    let b = &scene.bodies[body];
    let inhand_core::scene::Joint::Revolute(rj) = &b.joint else {
        panic!("FFJ2 is revolute");
    };
    let parent = sim.body_pose(b.parent.expect("has a parent"));
    let expected = parent.compose(&b.pose_in_parent).compose(&Pose::new(
        Default::default(),
        DQuat::from_axis_angle(rj.axis, 0.7),
    ));
    let got = sim.body_pose(body);
    assert!((got.position_m - expected.position_m).length() < 1e-5);
    assert!(rotation_distance_rad(got.rotation, expected.rotation) < 1e-5);
    // Its angular velocity is q̇ about the world axis (the parent is at rest).
    let twist = sim.body_twist(body);
    let axis_world = got.rotation * rj.axis;
    assert!(
        (twist.angular_rad_s - axis_world * 1.5).length() < 1e-4,
        "{twist:?}"
    );
    // The fingertip turns about the joint (at the body origin), the parent is at rest; the
    // distal joints are at rest too, so the tip moves at ω × (tip − joint).
    let site = layout.site("fftip").expect("site");
    let tip = sim.site_pose(site).position_m;
    let v = sim.site_twist(site).linear_m_s;
    let expected_v = twist.angular_rad_s.cross(tip - got.position_m);
    println!("fftip velocity {v:?}, expected {expected_v:?}");
    assert!((v - expected_v).length() < 1e-4);
}

#[test]
fn set_dynamics_takes_effect_and_is_checked() {
    use inhand_core::DynamicsParams;
    let mut sim = hand();
    let layout = sim.layout().clone();
    let nominal = DynamicsParams::nominal(sim.scene());
    assert_eq!(sim.dynamics(), nominal);
    let mut params = nominal.clone();
    let j = layout.joint("FFJ2").expect("joint");
    params.joint_range_rad[j] = [0.0, 0.3];
    params.joint_damping[j] *= 2.0;
    params.actuator_kp.iter_mut().for_each(|kp| *kp *= 1.5);
    params.body_mass_kg.iter_mut().for_each(|m| *m *= 1.2);
    params.geom_friction.iter_mut().for_each(|f| *f = 0.7);
    sim.set_dynamics(&params).expect("valid params");
    assert_eq!(sim.dynamics(), params);
    let mut targets = vec![0.0; layout.num_actuators()];
    targets[layout.actuator("A_FFJ2").expect("actuator")] = 0.8;
    sim.set_actuator_targets(&targets).expect("targets");
    for _ in 0..60 {
        sim.step().expect("stable");
    }
    let mut q = vec![0.0; layout.num_joints()];
    sim.joint_positions(&mut q);
    println!("FFJ2 with range [0, 0.3] and target 0.8: {:.4}", q[j]);
    assert!(q[j] < 0.32 && q[j] > 0.25, "limit not applied: {}", q[j]);
    // Bad parameters are typed errors and change nothing.
    let mut bad = params.clone();
    bad.body_mass_kg[3] = -1.0;
    assert!(sim.set_dynamics(&bad).is_err());
    bad = params.clone();
    bad.joint_damping.pop();
    assert!(sim.set_dynamics(&bad).is_err());
    assert_eq!(sim.dynamics(), params);
}
