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
    assert!(max_err < 0.15, "hand drifted {max_err} rad at joint {worst}");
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
