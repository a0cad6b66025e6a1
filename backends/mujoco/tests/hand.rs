//! The Shadow Hand + cube scene on MuJoCo: building, tracking, determinism, errors.

use inhand_assets::scenes::{hand_scene, HandSceneConfig, OBJECT_BODY};
use inhand_core::{SimError, SimState, Simulator};
use inhand_mujoco::MujocoSimulator;

fn hand_with_cube() -> MujocoSimulator {
    MujocoSimulator::new(&hand_scene(&HandSceneConfig::palm_up_with_cube())).expect("builds")
}

/// Targets that wiggle every actuator inside its range, as a function of the step.
fn wiggle(sim: &MujocoSimulator, step: usize) -> Vec<f64> {
    sim.layout()
        .actuator_target_ranges_rad
        .iter()
        .enumerate()
        .map(|(a, &[lo, hi])| {
            let phase = (step as f64 * 0.05 + a as f64).sin() * 0.5 + 0.5;
            lo + (hi - lo) * 0.3 * phase
        })
        .collect()
}

#[test]
fn simulator_is_send() {
    fn assert_send<T: Send>() {}
    assert_send::<MujocoSimulator>();
}

#[test]
fn hand_and_cube_build_step_and_touch() {
    let mut sim = hand_with_cube();
    let layout = sim.layout().clone();
    assert_eq!(layout.num_joints(), 24);
    assert_eq!(layout.num_actuators(), 20);
    assert_eq!(sim.mj_model().ffi().nu, 20);
    assert_eq!(sim.mj_model().ffi().ntendon, 4);
    let object = layout.body(OBJECT_BODY).unwrap();
    let z0 = sim.body_pose(object).position_m.z;
    let mut contacts = Vec::new();
    let mut object_contacts = 0;
    for _ in 0..60 {
        let report = sim.step().expect("stable");
        assert_eq!(report.physics_steps, 4);
        sim.contacts(&mut contacts);
        for c in &contacts {
            assert!(c.geom_a < layout.geom_names.len() && c.geom_b < layout.geom_names.len());
            assert_eq!(c.body_a, layout.geom_bodies[c.geom_a]);
            assert!((c.normal.length() - 1.0).abs() < 1e-9);
            if c.body_a == Some(object) || c.body_b == Some(object) {
                object_contacts += 1;
                assert!(c.normal_force_n >= 0.0);
            }
        }
    }
    // The cube dropped onto the palm and rests on it.
    let pose = sim.body_pose(object);
    assert!(object_contacts > 0, "the cube never touched the hand");
    assert!(pose.position_m.z < z0, "the cube fell");
    assert!(
        pose.position_m.z > -0.05,
        "the cube stays on the hand: {pose:?}"
    );
    let mut torques = vec![0.0; 20];
    sim.actuator_torques(&mut torques);
    assert!(torques.iter().all(|t| t.is_finite()));
    assert!(
        torques.iter().any(|t| t.abs() > 1e-6),
        "servos hold against gravity"
    );
}

#[test]
fn hand_holds_its_zero_pose_under_gravity() {
    let mut sim = hand_with_cube();
    let layout = sim.layout().clone();
    let targets: Vec<f64> = layout
        .actuator_target_ranges_rad
        .iter()
        .map(|&[lo, hi]| 0.0f64.clamp(lo, hi))
        .collect();
    sim.set_actuator_targets(&targets).unwrap();
    for _ in 0..120 {
        sim.step().unwrap();
    }
    let mut q = vec![0.0; layout.num_joints()];
    sim.joint_positions(&mut q);
    let mut qd = vec![0.0; layout.num_joints()];
    sim.joint_velocities(&mut qd);
    // (error, joint) of the worst wrist joint and of the worst finger joint.
    let mut wrist = (0.0f64, String::new());
    let mut fingers = (0.0f64, String::new());
    let mut note = |err: f64, joint: &str| {
        let slot = if joint.starts_with("WR") {
            &mut wrist
        } else {
            &mut fingers
        };
        if err >= slot.0 {
            *slot = (err, joint.to_string());
        }
    };
    for (a, &j) in layout.actuator_joints.iter().enumerate() {
        note((q[j] - targets[a]).abs(), &layout.joint_names[j]);
    }
    for c in &sim.scene().couplings {
        let f = layout.joint(&c.follower).unwrap();
        let l = layout.joint(&c.leader).unwrap();
        note((q[f] - c.ratio * q[l]).abs(), &c.follower);
    }
    let max_speed = qd.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    eprintln!(
        "zero-pose tracking after 2 s under gravity, cube in the palm: wrist max |q - target| = \
         {:.4} rad ({}), fingers max = {:.4} rad ({}), max |qdot| = {max_speed:.2e} rad/s",
        wrist.0, wrist.1, fingers.0, fingers.1
    );
    assert!(max_speed < 1e-2, "the hand has come to rest");
    // The wrist servo (kp 5 N·m/rad) carries the whole hand and the cube, about 0.5 N·m:
    // a static sag of about 0.1 rad is the model, not an error of the backend.
    assert!(wrist.0 < 0.15, "wrist {wrist:?}");
    assert!(fingers.0 < 0.03, "fingers {fingers:?}");
}

#[test]
fn bad_targets_are_typed_errors() {
    let mut sim = hand_with_cube();
    let mut targets = vec![0.0; 20];
    targets[3] = f64::NAN;
    assert!(matches!(
        sim.set_actuator_targets(&targets),
        Err(SimError::NotFinite { index: 3, .. })
    ));
    assert!(matches!(
        sim.set_actuator_targets(&[0.0; 19]),
        Err(SimError::WrongLength { .. })
    ));
    let mut targets = vec![0.0; 20];
    targets[0] = 10.0;
    assert!(matches!(
        sim.set_actuator_targets(&targets),
        Err(SimError::OutOfRange { index: 0, .. })
    ));
}

fn run(sim: &mut MujocoSimulator, from_step: usize, steps: usize) -> Vec<SimState> {
    (from_step..from_step + steps)
        .map(|k| {
            let targets = wiggle(sim, k);
            sim.set_actuator_targets(&targets).unwrap();
            sim.step().unwrap();
            sim.state()
        })
        .collect()
}

#[test]
fn save_restore_is_bit_identical() {
    let mut sim = hand_with_cube();
    run(&mut sim, 0, 30);
    let saved = sim.state();
    let continued = run(&mut sim, 30, 20);
    sim.set_state(&saved).unwrap();
    assert_eq!(sim.state(), saved, "state() right after set_state");
    let replayed = run(&mut sim, 30, 20);
    assert_eq!(continued, replayed);
    // A second simulator restored from the saved state replays the same steps too.
    let mut other = hand_with_cube();
    other.set_state(&saved).unwrap();
    assert_eq!(run(&mut other, 30, 20), continued);
}

#[test]
fn same_inputs_give_identical_runs() {
    let a = run(&mut hand_with_cube(), 0, 40);
    let b = run(&mut hand_with_cube(), 0, 40);
    assert_eq!(a, b);
}

#[test]
fn bad_states_are_rejected_and_blow_ups_are_unstable() {
    let mut sim = hand_with_cube();
    let good = sim.state();
    let mut bad = good.clone();
    bad.joint_positions_rad[2] = f64::NAN;
    assert!(matches!(
        sim.set_state(&bad),
        Err(SimError::NotFinite { .. })
    ));
    let mut bad = good.clone();
    bad.engine_cache.pop();
    assert!(matches!(
        sim.set_state(&bad),
        Err(SimError::WrongLength { .. })
    ));

    // Finite but absurd: MuJoCo would warn and silently reset; we must report it.
    let mut absurd = good.clone();
    absurd.free_bodies[0].twist.linear_m_s.z = 1e30;
    absurd.joint_velocities_rad_s[5] = 1e30;
    sim.set_state(&absurd).unwrap();
    let err = sim.step().expect_err("must be unstable");
    assert!(matches!(err, SimError::Unstable { .. }), "{err}");
    eprintln!("forced blow-up reported as: {err}");
    assert!(
        !std::path::Path::new("MUJOCO_LOG.TXT").exists(),
        "MuJoCo wrote a log file into the working directory"
    );
    // The simulator is usable again after set_state.
    sim.set_state(&good).unwrap();
    sim.step().unwrap();
}

#[test]
fn randomized_gains_and_damping_take_effect() {
    let sag = |kp_scale: f64| {
        let mut sim = hand_with_cube();
        let mut params = sim.dynamics();
        for kp in &mut params.actuator_kp {
            *kp *= kp_scale;
        }
        sim.set_dynamics(&params).unwrap();
        assert_eq!(sim.dynamics(), params);
        for _ in 0..90 {
            sim.step().unwrap();
        }
        let wrist = sim.layout().joint("WRJ0").unwrap();
        let mut q = vec![0.0; sim.layout().num_joints()];
        sim.joint_positions(&mut q);
        q[wrist].abs()
    };
    let (nominal, stiff) = (sag(1.0), sag(2.0));
    eprintln!("wrist sag: kp x1 -> {nominal:.4} rad, kp x2 -> {stiff:.4} rad");
    // A static sag τ/kp: doubling kp roughly halves it.
    assert!(stiff > 0.35 * nominal && stiff < 0.65 * nominal);

    // Damping and friction land in the model.
    let mut sim = hand_with_cube();
    let mut params = sim.dynamics();
    params.joint_damping[0] = 0.77;
    params.geom_friction[3] = 0.42;
    params.joint_range_rad[1] = [-0.5, 0.25];
    sim.set_dynamics(&params).unwrap();
    let model = sim.mj_model();
    let name = &sim.layout().geom_names[3];
    let g = model
        .name_to_id(mujoco_rs::prelude::MjtObjBase::mjOBJ_GEOM, name)
        .unwrap();
    assert_eq!(model.geom_friction()[g][0], 0.42);
    assert!(model.dof_damping().contains(&0.77));
    assert!(model.jnt_range().contains(&[-0.5, 0.25]));
}

#[test]
fn site_readouts_agree_with_mujoco() {
    let mut sim = hand_with_cube();
    run(&mut sim, 0, 15);
    let layout = sim.layout().clone();
    for (s, name) in layout.site_names.iter().enumerate() {
        let id = sim
            .mj_model()
            .name_to_id(mujoco_rs::prelude::MjtObjBase::mjOBJ_SITE, name)
            .unwrap();
        let pose = sim.site_pose(s);
        let mj_pos = sim.mj_data().site_xpos()[id];
        assert!((pose.position_m - glam::DVec3::from_array(mj_pos)).length() < 1e-12);
        // The site frame is the body frame composed with the site's local pose.
        let body = layout.site_bodies[s];
        let local = sim.scene().bodies[body]
            .sites
            .iter()
            .find(|x| &x.name == name)
            .unwrap()
            .pose;
        let expected = sim.body_pose(body).compose(&local);
        assert!((expected.position_m - pose.position_m).length() < 1e-9);
        // Twist: MuJoCo's own site velocity, [angular, linear], world orientation.
        let v =
            sim.mj_data()
                .object_velocity(mujoco_rs::prelude::MjtObjBase::mjOBJ_SITE, id, false);
        let twist = sim.site_twist(s);
        assert!((twist.linear_m_s - glam::DVec3::new(v[3], v[4], v[5])).length() < 1e-9);
        assert!((twist.angular_rad_s - glam::DVec3::new(v[0], v[1], v[2])).length() < 1e-9);
    }
}
