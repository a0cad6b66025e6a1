//! Cross-engine consistency: the same scene and inputs on every compiled backend, checked
//! against analytic answers and against each other. Each test prints its measured deviations
//! so tolerances can be tightened as the backends improve.
//!
//! Tolerances and why:
//! - Both engines integrate with semi-implicit Euler, whose free-fall position error after
//!   time T is ½·g·dt·T; we allow that plus 10 %.
//! - Contact rest heights differ by each engine's contact softness / allowed penetration
//!   (millimetres), so rest checks allow a few millimetres.
//! - Rapier computes in f32, so velocity-level checks allow ~1e-4 of accumulated round-off.
//! - A PD step response integrated at ω·dt ≈ 0.04 deviates from the continuous solution by
//!   O(ω·dt) of the step size; we allow 3 % of the step.

mod common;

use common::*;
use inhand::assets::scenes::{hand_scene, HandSceneConfig, OBJECT_BODY};
use inhand::core::glam::{DQuat, DVec3};
use inhand::core::math::{rotation_distance_rad, Pose, Twist};
use inhand::core::scene::{Actuator, Body, Joint, RevoluteJoint, Scene, Shape};
use inhand::core::state::FreeBodyState;
use inhand::core::trajectory::{hold_targets, open_close_targets};
use inhand::core::Simulator;

fn steps_for(sim: &dyn Simulator, seconds: f64) -> usize {
    (seconds / sim.scene().options.control_period_s()).round() as usize
}

#[test]
fn free_fall_and_spin_match_analytic() {
    let mut scene = Scene::new("free_fall");
    scene.options = physics(1.0 / 240.0, 4);
    let p0 = DVec3::new(0.0, 0.0, 2.0);
    scene.add_body(free_body(
        "ball",
        Shape::Sphere { radius_m: 0.03 },
        0.1,
        Pose::from_position(p0),
    ));
    let v0 = DVec3::new(0.3, -0.2, 2.0);
    let w0 = DVec3::new(1.0, 2.0, -3.0);
    let duration_s = 1.0;
    for backend in backends() {
        let mut sim = build(backend, &scene);
        let mut state = sim.state();
        state.free_bodies[0] = FreeBodyState {
            pose: Pose::from_position(p0),
            twist: Twist {
                linear_m_s: v0,
                angular_rad_s: w0,
            },
        };
        sim.set_state(&state).unwrap();
        for _ in 0..steps_for(sim.as_ref(), duration_s) {
            sim.step().unwrap();
        }
        let t = sim.time_s();
        assert!((t - duration_s).abs() < 1e-9, "{backend}: time {t}");
        let g = scene.options.gravity_m_s2;
        let want_p = p0 + v0 * t + 0.5 * g * t * t;
        let want_q = DQuat::from_scaled_axis(w0 * t);
        let pose = sim.body_pose(0);
        let twist = sim.body_twist(0);
        let pos_err = (pose.position_m - want_p).length();
        let rot_err = rotation_distance_rad(pose.rotation, want_q);
        let vel_err = (twist.linear_m_s - (v0 + g * t)).length();
        let spin_err = (twist.angular_rad_s - w0).length();
        println!("{backend}: free fall |Δp| = {pos_err:.2e} m, Δθ = {rot_err:.2e} rad, |Δv| = {vel_err:.2e} m/s, |Δω| = {spin_err:.2e} rad/s");
        let euler_bound = 0.5 * g.length() * scene.options.timestep_s * t * 1.1;
        assert!(
            pos_err <= euler_bound,
            "{backend}: position error {pos_err} > {euler_bound}"
        );
        // Rapier works in f32: 240 steps of ~1e-7 relative round-off on ~10 m/s.
        assert!(vel_err < 1e-4, "{backend}: velocity error {vel_err}");
        assert!(rot_err < 1e-3, "{backend}: orientation error {rot_err}");
        assert!(spin_err < 1e-3, "{backend}: spin error {spin_err}");
    }
}

#[test]
fn box_rests_on_plane_with_weight_as_normal_force() {
    let mut scene = Scene::new("box_on_plane");
    scene.options = physics(1.0 / 240.0, 4);
    scene.static_geoms.push(ground_plane());
    let (half, mass) = (0.05, 0.5);
    scene.add_body(free_body(
        "box",
        Shape::Box {
            half_extents_m: DVec3::splat(half),
        },
        mass,
        Pose::from_position(DVec3::new(0.0, 0.0, half + 0.01)),
    ));
    for backend in backends() {
        let mut sim = build(backend, &scene);
        for _ in 0..steps_for(sim.as_ref(), 1.5) {
            sim.step().unwrap();
        }
        let z = sim.body_pose(0).position_m.z;
        let mut contacts = Vec::new();
        sim.contacts(&mut contacts);
        let normal_force: f64 = contacts.iter().map(|c| c.normal_force_n).sum();
        let weight = mass * 9.81;
        let speed = sim.body_twist(0).linear_m_s.length();
        println!(
            "{backend}: rest height error {:.2} mm, normal force {normal_force:.4} N vs m·g {weight:.4} N ({} contacts), speed {speed:.1e} m/s",
            (z - half) * 1e3,
            contacts.len()
        );
        assert!((z - half).abs() < 3e-3, "{backend}: rest height {z}");
        assert!(speed < 1e-2, "{backend}: still moving at {speed} m/s");
        assert!(
            (normal_force - weight).abs() < 0.05 * weight,
            "{backend}: normal force {normal_force} vs {weight}"
        );
    }
}

/// One link on a vertical hinge (gravity has no moment), driven by a position servo.
fn servo_scene(link_inertia: f64, armature: f64, damping: f64, kp: f64) -> Scene {
    let mut scene = Scene::new("servo");
    scene.options = physics(1.0 / 240.0, 4);
    scene.add_body(Body {
        name: "base".into(),
        parent: None,
        pose_in_parent: Pose::IDENTITY,
        joint: Joint::Fixed,
        geoms: Vec::new(),
        inertial: point_like_inertial(1.0, 1e-3),
        sites: Vec::new(),
    });
    scene.add_body(Body {
        name: "link".into(),
        parent: Some(0),
        pose_in_parent: Pose::from_position(DVec3::new(0.0, 0.0, 0.1)),
        joint: Joint::Revolute(RevoluteJoint {
            name: "hinge".into(),
            axis: DVec3::Z,
            range_rad: Some([-2.0, 2.0]),
            damping_nm_s_per_rad: damping,
            armature_kg_m2: armature,
            friction_loss_nm: 0.0,
        }),
        geoms: Vec::new(),
        inertial: point_like_inertial(0.1, link_inertia),
        sites: Vec::new(),
    });
    scene.actuators.push(Actuator {
        name: "servo".into(),
        joint: "hinge".into(),
        kp_nm_per_rad: kp,
        kd_nm_s_per_rad: 0.0,
        force_limit_nm: 100.0,
        target_range_rad: [-1.0, 1.0],
        tendon: Vec::new(),
    });
    scene
}

#[test]
fn pd_joint_step_response_matches_second_order_solution() {
    // I_total = link 0.001 + armature 0.009: the armature must count, or ωn is off by √10.
    let (link_inertia, armature, damping, kp, target) = (0.001, 0.009, 0.05, 1.0, 0.5);
    let scene = servo_scene(link_inertia, armature, damping, kp);
    let inertia = link_inertia + armature;
    let wn = (kp / inertia).sqrt();
    let zeta = damping / (2.0 * (kp * inertia).sqrt());
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    let analytic = |t: f64| {
        target
            * (1.0
                - (-zeta * wn * t).exp()
                    * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin()))
    };
    let mut trajectories = Vec::new();
    for backend in backends() {
        let mut sim = build(backend, &scene);
        sim.set_actuator_targets(&[target]).unwrap();
        let (mut q, mut worst, mut traj) = ([0.0], 0.0f64, Vec::new());
        for _ in 0..steps_for(sim.as_ref(), 1.5) {
            sim.step().unwrap();
            sim.joint_positions(&mut q);
            worst = worst.max((q[0] - analytic(sim.time_s())).abs());
            traj.push(q[0]);
        }
        println!("{backend}: PD step response max |q − q_analytic| = {worst:.4} rad ({:.1} % of the step)", 100.0 * worst / target);
        assert!(
            worst < 0.03 * target,
            "{backend}: step response deviates by {worst} rad"
        );
        trajectories.push(traj);
    }
    if let [a, b] = trajectories.as_slice() {
        println!("engines differ by at most {:.4} rad", max_abs_diff(a, b));
    }
}

fn hand_only() -> Scene {
    let mut config = HandSceneConfig::palm_up_with_cube();
    config.object = None;
    hand_scene(&config)
}

/// The scene at the tasks' built-in 1/240 s physics step and at the coarser 1/120 s one that
/// `task.control.physics_timestep_s` allows (half the substeps: the same control period), so
/// the engines must agree on both.
fn at_both_steps(scene: Scene) -> [(&'static str, Scene); 2] {
    let mut coarse = scene.clone();
    coarse.options.timestep_s *= 2.0;
    coarse.options.substeps = (coarse.options.substeps / 2).max(1);
    [("1/240 s", scene), ("1/120 s", coarse)]
}

#[test]
fn hand_holds_its_pose_under_gravity() {
    for (step, scene) in at_both_steps(hand_only()) {
        println!("physics step {step}");
        hold_pose_on_both(&scene);
    }
}

fn hold_pose_on_both(scene: &Scene) {
    let mut finals = Vec::new();
    for backend in backends() {
        let mut sim = build(backend, scene);
        let n = sim.layout().num_joints();
        let start = vec![0.0; n];
        let targets = hold_targets(sim.layout(), &start);
        let mut q = vec![0.0; n];
        for _ in 0..steps_for(sim.as_ref(), 2.0) {
            sim.set_actuator_targets(&targets).unwrap();
            sim.step().unwrap();
        }
        sim.joint_positions(&mut q);
        let err = max_abs_diff(&q, &start);
        let worst_joint = (0..n)
            .max_by(|&a, &b| (q[a] - start[a]).abs().total_cmp(&(q[b] - start[b]).abs()))
            .map_or("", |j| sim.layout().joint_names[j].as_str());
        println!("{backend}: hold-pose tracking error max {err:.4} rad (at {worst_joint})");
        assert!(err < 0.1, "{backend}: hand sags by {err} rad");
        finals.push(q);
    }
    if let [a, b] = finals.as_slice() {
        let d = max_abs_diff(a, b);
        println!("hold pose: engines differ by at most {d:.4} rad");
        assert!(d < 0.01, "engines disagree on the held pose by {d} rad");
    }
}

#[test]
fn scripted_open_close_trajectories_agree_across_engines() {
    for (step, scene) in at_both_steps(hand_only()) {
        println!("physics step {step}");
        open_close_on_both(&scene);
    }
}

fn open_close_on_both(scene: &Scene) {
    let mut runs: Vec<Vec<Vec<f64>>> = Vec::new();
    for backend in backends() {
        let mut sim = build(backend, scene);
        let layout = sim.layout().clone();
        let mut q = vec![0.0; layout.num_joints()];
        let mut run = Vec::new();
        let mut worst_tracking = 0.0f64;
        for step in 0..steps_for(sim.as_ref(), 4.0) {
            let targets = open_close_targets(&layout, sim.time_s(), 2.0, 0.6);
            sim.set_actuator_targets(&targets).unwrap();
            sim.step().unwrap();
            sim.joint_positions(&mut q);
            if step > 30 {
                for (a, &j) in layout.actuator_joints.iter().enumerate() {
                    worst_tracking = worst_tracking.max((q[j] - targets[a]).abs());
                }
            }
            run.push(q.clone());
        }
        println!("{backend}: open/close tracking error max {worst_tracking:.4} rad");
        assert!(
            worst_tracking < 0.3,
            "{backend}: servos do not follow the sweep ({worst_tracking} rad)"
        );
        runs.push(run);
    }
    if let [a, b] = runs.as_slice() {
        let names = hand_only();
        let layout = inhand::core::ModelLayout::new(&names);
        let mut worst = (0.0f64, String::new());
        for (qa, qb) in a.iter().zip(b) {
            for j in 0..qa.len() {
                let d = (qa[j] - qb[j]).abs();
                if d > worst.0 {
                    worst = (d, layout.joint_names[j].clone());
                }
            }
        }
        println!(
            "open/close: per-joint trajectories differ by at most {:.4} rad (at {})",
            worst.0, worst.1
        );
        assert!(
            worst.0 < 0.01,
            "engines disagree by {} rad at {}",
            worst.0,
            worst.1
        );
    }
}

#[test]
fn object_dropped_into_upturned_palm_comes_to_rest() {
    for (step, scene) in at_both_steps(hand_scene(&HandSceneConfig::palm_up_with_cube())) {
        println!("physics step {step}");
        drop_into_palm_on_both(&scene);
    }
}

fn drop_into_palm_on_both(scene: &Scene) {
    let mut rests = Vec::new();
    for backend in backends() {
        let mut sim = build(backend, scene);
        let object = sim.layout().body(OBJECT_BODY).unwrap();
        let targets = hold_targets(sim.layout(), &vec![0.0; sim.layout().num_joints()]);
        for _ in 0..steps_for(sim.as_ref(), 3.0) {
            sim.set_actuator_targets(&targets).unwrap();
            sim.step().unwrap();
        }
        let pose = sim.body_pose(object);
        let speed = sim.body_twist(object).linear_m_s.length();
        println!(
            "{backend}: cube rests at {:?} m, speed {speed:.2e} m/s",
            pose.position_m
        );
        assert!(speed < 0.02, "{backend}: cube still moving at {speed} m/s");
        assert!(
            pose.position_m.z > 0.0 && pose.position_m.z < 0.08,
            "{backend}: cube not resting on the palm: z = {}",
            pose.position_m.z
        );
        rests.push(pose.position_m);
    }
    if let [a, b] = rests.as_slice() {
        let d = (*a - *b).length();
        println!("drop into palm: rest positions differ by {:.1} mm", d * 1e3);
        assert!(d < 0.015, "engines disagree on the rest position by {d} m");
    }
}

#[test]
fn same_inputs_twice_give_bit_identical_states() {
    let scene = hand_scene(&HandSceneConfig::palm_up_with_cube());
    for backend in backends() {
        let run = || {
            let mut sim = build(backend, &scene);
            let layout = sim.layout().clone();
            for _ in 0..45 {
                let targets = open_close_targets(&layout, sim.time_s(), 1.0, 0.8);
                sim.set_actuator_targets(&targets).unwrap();
                sim.step().unwrap();
            }
            sim.state()
        };
        let (a, b) = (run(), run());
        assert_eq!(a, b, "{backend}: two identical runs differ");
        println!("{backend}: two runs of 45 control steps are bit-identical");
    }
}

/// Worst coupling error `|q_follower − ratio·q_leader|` over a scripted open/close sweep.
fn worst_coupling_error(sim: &mut dyn Simulator, scene: &Scene) -> f64 {
    let layout = sim.layout().clone();
    let pairs: Vec<(usize, usize, f64)> = scene
        .couplings
        .iter()
        .map(|c| {
            let f = layout.joint(&c.follower).unwrap();
            let l = layout.joint(&c.leader).unwrap();
            (f, l, c.ratio)
        })
        .collect();
    let mut q = vec![0.0; layout.num_joints()];
    let mut worst = 0.0f64;
    for _ in 0..steps_for(sim, 2.0) {
        let targets = open_close_targets(&layout, sim.time_s(), 2.0, 0.6);
        sim.set_actuator_targets(&targets).unwrap();
        sim.step().unwrap();
        sim.joint_positions(&mut q);
        for &(f, l, ratio) in &pairs {
            worst = worst.max((q[f] - ratio * q[l]).abs());
        }
    }
    worst
}

#[test]
fn softened_tendons_from_dynamics_params_act_alike_on_both_engines() {
    let scene = hand_only();
    assert!(
        !scene.couplings.is_empty(),
        "the hand has coupled distal joints"
    );
    let mut soft_errors = Vec::new();
    for backend in backends() {
        let mut nominal = build(backend, &scene);
        let stiff = worst_coupling_error(nominal.as_mut(), &scene);
        let mut soft = build(backend, &scene);
        let mut params = soft.dynamics();
        for k in &mut params.coupling_stiffness_nm_per_rad {
            *k *= 0.05;
        }
        soft.set_dynamics(&params).unwrap();
        assert_eq!(soft.dynamics(), params, "{backend}: parameters read back");
        let loose = worst_coupling_error(soft.as_mut(), &scene);
        println!(
            "{backend}: coupling error {stiff:.4} rad nominal, {loose:.4} rad at 5 % stiffness"
        );
        assert!(
            loose > 2.0 * stiff,
            "{backend}: softer tendons must couple more loosely"
        );
        soft_errors.push(loose);
        // Bad values are refused, not applied.
        let mut bad = params.clone();
        bad.coupling_stiffness_nm_per_rad[0] = f64::NAN;
        assert!(soft.set_dynamics(&bad).is_err());
        bad.coupling_stiffness_nm_per_rad.pop();
        assert!(soft.set_dynamics(&bad).is_err());
    }
    if let [a, b] = soft_errors.as_slice() {
        let rel = (a - b).abs() / a.max(*b);
        println!(
            "soft tendons: engines' coupling errors differ by {:.1} %",
            100.0 * rel
        );
        assert!(rel < 0.2, "engines disagree on soft tendons: {a} vs {b}");
    }
}
