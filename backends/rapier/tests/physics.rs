//! Physics checks against closed-form answers: free fall, a box resting on a plane, twists of
//! an off-centre body, and divergence reported as `Unstable`.

use inhand_assets::scenes::{hand_scene, HandSceneConfig};
use inhand_assets::shadow_hand::HandOptions;
use inhand_core::glam::{DQuat, DVec3};
use inhand_core::math::{Pose, Twist};
use inhand_core::scene::{Body, FreeJoint, Geom, Inertial, Joint, Scene, Shape};
use inhand_core::{FreeBodyState, SimError, Simulator};
use inhand_rapier::{IterationMapping, RapierSimulator, RapierTuning};

fn free_body(name: &str, shape: Shape, mass_kg: f64, com_m: DVec3, pose: Pose) -> Body {
    Body {
        name: name.into(),
        parent: None,
        pose_in_parent: pose,
        joint: Joint::Free(FreeJoint {
            name: format!("{name}_free"),
            damping: 0.0,
        }),
        geoms: vec![Geom::new(
            format!("{name}_geom"),
            shape,
            Pose::IDENTITY,
            1.0,
        )],
        inertial: Inertial {
            mass_kg,
            com_m,
            principal_inertia_kg_m2: DVec3::splat(mass_kg * 0.001),
            principal_axes: DQuat::IDENTITY,
        },
        sites: Vec::new(),
    }
}

#[test]
fn free_fall_matches_the_closed_form() {
    let mut scene = Scene::new("fall");
    scene.options.timestep_s = 0.002;
    scene.options.substeps = 5;
    let z0 = 10.0;
    scene.add_body(free_body(
        "ball",
        Shape::Sphere { radius_m: 0.05 },
        0.3,
        DVec3::ZERO,
        Pose::from_position(DVec3::new(0.0, 0.0, z0)),
    ));
    let mut sim = RapierSimulator::new(&scene).expect("builds");
    for _ in 0..100 {
        sim.step().expect("stable");
    }
    let t = sim.time_s();
    assert!((t - 1.0).abs() < 1e-9);
    let g = 9.81;
    let z = sim.body_pose(0).position_m.z;
    let v = sim.body_twist(0).linear_m_s.z;
    // Semi-implicit Euler with step h is off from ½gt² by g·h·t/2, where h is dt, or
    // dt/iterations when iterations are Rapier substeps; f32 adds ~1e-5.
    let analytic = z0 - 0.5 * g * t * t;
    let substep_s = match RapierTuning::default().iterations {
        IterationMapping::Substeps => {
            scene.options.timestep_s / scene.options.solver_iterations as f64
        }
        IterationMapping::PgsIterations => scene.options.timestep_s,
    };
    let discretization = 0.5 * g * substep_s * t;
    println!("free fall: z = {z:.6}, analytic {analytic:.6}, v = {v:.6}");
    assert!((z - (analytic - discretization)).abs() < 1e-3, "z = {z}");
    assert!((v + g * t).abs() < 1e-3, "v = {v}");
}

#[test]
fn box_rests_on_a_plane_with_weight_as_normal_force() {
    let mut scene = Scene::new("rest");
    let mass = 0.5;
    let half = 0.03;
    scene.add_body(free_body(
        "box",
        Shape::Box {
            half_extents_m: DVec3::splat(half),
        },
        mass,
        DVec3::ZERO,
        Pose::from_position(DVec3::new(0.0, 0.0, half + 0.005)),
    ));
    scene
        .static_geoms
        .push(Geom::new("floor", Shape::Plane, Pose::IDENTITY, 1.0));
    let mut sim = RapierSimulator::new(&scene).expect("builds");
    for _ in 0..60 {
        sim.step().expect("stable");
    }
    let z = sim.body_pose(0).position_m.z;
    let mut contacts = Vec::new();
    sim.contacts(&mut contacts);
    let total: f64 = contacts.iter().map(|c| c.normal_force_n).sum();
    let weight = mass * 9.81;
    println!(
        "box at rest: z = {z:.5} (half {half}), {} contacts, Σ normal force {total:.4} N vs m·g {weight:.4} N",
        contacts.len()
    );
    assert!((z - half).abs() < 2e-3, "rest height {z}");
    assert!(
        (total - weight).abs() < 0.05 * weight,
        "normal force {total}"
    );
    let floor = sim.layout().geom("floor").expect("floor");
    for c in &contacts {
        assert!(c.geom_a == floor || c.geom_b == floor);
        // The normal points from a to b: up if the floor is a.
        let up = if c.geom_a == floor { 1.0 } else { -1.0 };
        assert!((c.normal.z - up).abs() < 1e-3, "normal {:?}", c.normal);
    }
}

#[test]
fn origin_twist_of_an_off_centre_body_matches_its_motion() {
    let mut scene = Scene::new("spin");
    scene.options.gravity_m_s2 = DVec3::ZERO;
    scene.options.timestep_s = 0.001;
    scene.options.substeps = 1;
    scene.add_body(free_body(
        "rotor",
        Shape::Sphere { radius_m: 0.05 },
        1.0,
        DVec3::new(0.1, 0.0, 0.0),
        Pose::IDENTITY,
    ));
    let mut sim = RapierSimulator::new(&scene).expect("builds");
    let mut state = sim.state();
    state.engine_cache.clear();
    // Spin about the COM: the origin (0.1 m away) moves at ω·0.1.
    let omega = DVec3::new(0.0, 0.0, 2.0);
    state.free_bodies[0] = FreeBodyState {
        pose: Pose::IDENTITY,
        twist: Twist {
            linear_m_s: omega.cross(DVec3::new(-0.1, 0.0, 0.0)),
            angular_rad_s: omega,
        },
    };
    sim.set_state(&state).expect("restore");
    let before = sim.body_pose(0).position_m;
    let twist = sim.body_twist(0);
    println!("twist after restore: {twist:?}");
    assert!((twist.linear_m_s - DVec3::new(0.0, -0.2, 0.0)).length() < 1e-6);
    sim.step().expect("stable");
    let moved = (sim.body_pose(0).position_m - before) / 0.001;
    assert!((moved - twist.linear_m_s).length() < 1e-3, "{moved:?}");
    // The COM stays put.
    let com = sim.body_pose(0).transform_point(DVec3::new(0.1, 0.0, 0.0));
    assert!((com - DVec3::new(0.1, 0.0, 0.0)).length() < 1e-5);
}

#[test]
fn divergence_is_reported_as_unstable() {
    // An absurdly stiff coupling tendon on 10 g links cannot be integrated explicitly.
    let scene = hand_scene(&HandSceneConfig {
        hand: HandOptions {
            coupling_stiffness_nm_per_rad: 1e9,
            ..HandOptions::default()
        },
        ..HandSceneConfig::palm_up_with_cube()
    });
    let mut sim = RapierSimulator::new(&scene).expect("builds");
    let mut targets = vec![0.0; sim.layout().num_actuators()];
    let a = sim.layout().actuator("A_FFJ1").expect("actuator");
    targets[a] = 1.0;
    sim.set_actuator_targets(&targets).expect("targets");
    let mut outcome = Ok(());
    for _ in 0..200 {
        if let Err(e) = sim.step() {
            outcome = Err(e);
            break;
        }
    }
    let mut q = vec![0.0; sim.layout().num_joints()];
    assert!(
        matches!(outcome, Err(SimError::Unstable { .. })),
        "expected Unstable, got {outcome:?}"
    );
    // Restoring a good state recovers the simulator.
    let fresh = RapierSimulator::new(&scene).expect("builds");
    let good = fresh.state();
    sim.set_state(&good).expect("restore");
    sim.joint_positions(&mut q);
    assert_eq!(q, good.joint_positions_rad);
}

#[test]
fn long_falls_and_gravity_changes_are_not_blow_ups() {
    // Rapier clamps speeds to 400 m/s by default and the divergence check once flagged any
    // body 10 km away: a minute of free fall (588 m/s, 17.7 km) must be neither.
    let mut scene = Scene::new("long_fall");
    scene.options.timestep_s = 0.004;
    scene.options.substeps = 5;
    scene.add_body(free_body(
        "ball",
        Shape::Sphere { radius_m: 0.05 },
        0.3,
        DVec3::ZERO,
        Pose::IDENTITY,
    ));
    let mut sim = RapierSimulator::new(&scene).expect("builds");
    let speed = |sim: &RapierSimulator| sim.body_twist(0).linear_m_s.z;
    let run = |sim: &mut RapierSimulator, seconds: f64| {
        for _ in 0..(seconds / 0.02).round() as usize {
            sim.step().expect("free fall is stable");
        }
    };
    run(&mut sim, 60.0);
    println!(
        "after 60 s: z = {:.1} m, v = {:.2} m/s",
        sim.body_pose(0).position_m.z,
        speed(&sim)
    );
    assert!((speed(&sim) + 9.81 * 60.0).abs() < 0.1, "{}", speed(&sim));
    // Switching gravity off keeps the (now unbalanced) kinetic energy; reversing it turns the
    // fall around. Neither makes energy out of nothing.
    sim.set_gravity(DVec3::ZERO).expect("gravity");
    run(&mut sim, 10.0);
    assert!((speed(&sim) + 9.81 * 60.0).abs() < 0.1, "{}", speed(&sim));
    sim.set_gravity(DVec3::new(0.0, 0.0, 9.81))
        .expect("gravity");
    run(&mut sim, 30.0);
    assert!((speed(&sim) + 9.81 * 30.0).abs() < 0.1, "{}", speed(&sim));
    // A restored state is the new baseline, however fast.
    let mut state = sim.state();
    state.engine_cache.clear();
    state.free_bodies[0].twist.linear_m_s = DVec3::new(2000.0, 0.0, 0.0);
    sim.set_state(&state).expect("restore");
    run(&mut sim, 1.0);
}
