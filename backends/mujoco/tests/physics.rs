//! Simple scenes with known answers: free fall, resting contact, mass randomization, frames,
//! collision filtering, convex hulls.

mod common;

use std::sync::Arc;

use glam::{DQuat, DVec3};
use inhand_core::math::Pose;
use inhand_core::scene::{ConvexMesh, Geom, Shape};
use inhand_core::{DynamicsParams, Scene, SimError, Simulator};
use inhand_mujoco::MujocoSimulator;

use common::{ball, box_scene};

#[test]
fn free_fall_matches_the_parabola() {
    let z0 = 1.0;
    let scene = box_scene(0.2, z0, false);
    let (dt, g) = (scene.options.timestep_s, 9.81);
    let mut sim = MujocoSimulator::new(&scene).unwrap();
    let control_steps = 50;
    for _ in 0..control_steps {
        sim.step().unwrap();
    }
    let n = (control_steps * scene.options.substeps as usize) as f64;
    let t = n * dt;
    let z = sim.body_pose(0).position_m.z;
    let continuous = z0 - 0.5 * g * t * t;
    // MuJoCo's semi-implicit Euler: v_{k+1} = v_k − g·dt, z_{k+1} = z_k + v_{k+1}·dt.
    let discrete = z0 - 0.5 * g * dt * dt * n * (n + 1.0);
    eprintln!(
        "free fall after {t} s: z = {z:.6} m, z0 - g t^2/2 = {continuous:.6} m, \
         deviation {:.2e} m (Euler's g·dt·t/2 = {:.2e} m)",
        z - continuous,
        0.5 * g * dt * t
    );
    assert!((z - discrete).abs() < 1e-9, "{z} vs {discrete}");
    assert!((z - continuous).abs() <= 0.5 * g * dt * t + 1e-9);
    assert!((sim.time_s() - t).abs() < 1e-12);
    let v = sim.body_twist(0).linear_m_s.z;
    assert!((v + g * t).abs() < 1e-9, "{v}");
}

fn settle_and_total_normal_force(sim: &mut MujocoSimulator) -> f64 {
    for _ in 0..100 {
        sim.step().unwrap();
    }
    let mut contacts = Vec::new();
    sim.contacts(&mut contacts);
    contacts.iter().map(|c| c.normal_force_n).sum()
}

#[test]
fn set_dynamics_changes_mass_not_fall_but_contact_force() {
    let scene = box_scene(0.2, 0.05, true);
    let g = 9.81;
    let mut light = MujocoSimulator::new(&scene).unwrap();
    let mut heavy = MujocoSimulator::new(&scene).unwrap();
    let mut params = DynamicsParams::nominal(&scene);
    params.body_mass_kg[0] = 0.6;
    heavy.set_dynamics(&params).unwrap();
    assert_eq!(heavy.dynamics(), params);
    assert_eq!(heavy.mj_model().body_mass()[1], 0.6);

    // Before touching the floor both fall the same way.
    for _ in 0..5 {
        light.step().unwrap();
        heavy.step().unwrap();
    }
    let (zl, zh) = (
        light.body_pose(0).position_m.z,
        heavy.body_pose(0).position_m.z,
    );
    assert!((zl - zh).abs() < 1e-12, "{zl} vs {zh}");

    let f_light = settle_and_total_normal_force(&mut light);
    let f_heavy = settle_and_total_normal_force(&mut heavy);
    eprintln!("resting normal force: 0.2 kg -> {f_light:.4} N, 0.6 kg -> {f_heavy:.4} N");
    assert!((f_light - 0.2 * g).abs() < 0.05 * 0.2 * g, "{f_light}");
    assert!((f_heavy - 0.6 * g).abs() < 0.05 * 0.6 * g, "{f_heavy}");

    // Back to nominal reproduces the nominal run exactly.
    heavy
        .set_dynamics(&DynamicsParams::nominal(&scene))
        .unwrap();
    let start = light.state();
    heavy.set_state(&start).unwrap();
    light.step().unwrap();
    heavy.step().unwrap();
    assert_eq!(light.state(), heavy.state());
}

#[test]
fn bad_dynamics_and_gravity_are_typed_errors() {
    let scene = box_scene(0.2, 0.05, true);
    let mut sim = MujocoSimulator::new(&scene).unwrap();
    let mut params = DynamicsParams::nominal(&scene);
    params.body_mass_kg[0] = -1.0;
    assert!(matches!(
        sim.set_dynamics(&params),
        Err(SimError::OutOfRange { .. })
    ));
    params.body_mass_kg.clear();
    assert!(matches!(
        sim.set_dynamics(&params),
        Err(SimError::WrongLength { .. })
    ));
    assert!(matches!(
        sim.set_gravity(DVec3::new(0.0, f64::INFINITY, 0.0)),
        Err(SimError::NotFinite { .. })
    ));
    sim.set_gravity(DVec3::new(0.0, 0.0, -3.0)).unwrap();
    assert_eq!(sim.gravity(), DVec3::new(0.0, 0.0, -3.0));
    // Zero gravity: the box floats where it is.
    sim.set_gravity(DVec3::ZERO).unwrap();
    let z0 = sim.body_pose(0).position_m.z;
    for _ in 0..10 {
        sim.step().unwrap();
    }
    assert_eq!(sim.body_pose(0).position_m.z, z0);
}

#[test]
fn free_body_twist_is_world_frame() {
    let mut scene = box_scene(0.2, 1.0, false);
    scene.options.gravity_m_s2 = DVec3::ZERO;
    // Off-centre mass: the twist is of the body origin, not of the centre of mass.
    scene.bodies[0].inertial.com_m = DVec3::new(0.01, -0.005, 0.0);
    let mut sim = MujocoSimulator::new(&scene).unwrap();
    let mut state = sim.state();
    let rotation = DQuat::from_axis_angle(DVec3::new(1.0, 1.0, 0.0).normalize(), 1.1);
    let omega_world = DVec3::new(0.3, -2.0, 0.7);
    state.free_bodies[0].pose.rotation = rotation;
    state.free_bodies[0].twist.angular_rad_s = omega_world;
    state.free_bodies[0].twist.linear_m_s = DVec3::new(0.1, 0.0, 0.0);
    state.engine_cache.clear();
    sim.set_state(&state).unwrap();
    // MuJoCo's own body velocity (mj_objectVelocity) agrees with our conversion.
    let twist = sim.body_twist(0);
    assert!(
        (twist.angular_rad_s - omega_world).length() < 1e-12,
        "{twist:?}"
    );
    assert!((twist.linear_m_s - DVec3::new(0.1, 0.0, 0.0)).length() < 1e-12);
    let back = sim.state().free_bodies[0].twist.angular_rad_s;
    assert!((back - omega_world).length() < 1e-12);
    // After a step the readouts are refreshed: the centre of mass moved by its velocity·dt.
    let com = |sim: &MujocoSimulator| {
        sim.body_pose(0)
            .transform_point(DVec3::new(0.01, -0.005, 0.0))
    };
    let com_before = com(&sim);
    let com_velocity = twist.linear_m_s
        + twist
            .angular_rad_s
            .cross(com_before - sim.body_pose(0).position_m);
    sim.step().unwrap();
    let dt = scene.options.control_period_s();
    let moved = com(&sim) - com_before;
    // Momentum conservation up to the integrator's O(|ω|²·|r|·dt²) error; stale readouts would
    // show no motion at all (1.2 mm off).
    assert!(
        (moved - com_velocity * dt).length() < 5e-6,
        "moved {moved:?}, expected {:?}, origin now {:?}, twist now {:?}",
        com_velocity * dt,
        sim.body_pose(0).position_m,
        sim.body_twist(0)
    );
}

#[test]
fn collision_masks_follow_the_and_rule() {
    let mut scene = Scene::new("filters");
    // One-way: ball group 1 / mask 1 against a floor group 2 / mask 3. MuJoCo's OR rule would
    // collide them; the scene's AND rule does not, so this ball falls through the floor.
    scene.add_body(ball("ghost", 0.0, 1, 1));
    // Both ways: group 1 / mask 2 against group 2 / mask 1: collides, rests on the floor.
    scene.add_body(ball("solid", 0.5, 1, 2));
    let mut floor = Geom::new("floor", Shape::Plane, Pose::IDENTITY, 0.5);
    floor.collision_group = 2;
    floor.collision_mask = 3;
    scene.static_geoms.push(floor);
    let mut sim = MujocoSimulator::new(&scene).unwrap();
    for _ in 0..60 {
        sim.step().unwrap();
    }
    let ghost_z = sim.body_pose(0).position_m.z;
    let solid_z = sim.body_pose(1).position_m.z;
    assert!(ghost_z < -0.5, "ghost fell through: {ghost_z}");
    assert!(
        (solid_z - 0.05).abs() < 0.005,
        "solid rests on the floor: {solid_z}"
    );
}

#[test]
fn convex_hulls_collide_as_hulls() {
    let mut scene = box_scene(0.1, 0.1, true);
    // A tetrahedron with its lowest vertex 3 cm below the body origin.
    let hull = ConvexMesh {
        vertices_m: vec![
            DVec3::new(0.0, 0.0, -0.03),
            DVec3::new(0.04, 0.0, 0.01),
            DVec3::new(-0.02, 0.035, 0.01),
            DVec3::new(-0.02, -0.035, 0.01),
            // An interior point: ignored by the hull.
            DVec3::new(0.0, 0.0, 0.0),
        ],
        triangles: vec![[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]],
    };
    scene.bodies[0].geoms[0].shape = Shape::ConvexHull(Arc::new(hull));
    let mut sim = MujocoSimulator::new(&scene).unwrap();
    for _ in 0..100 {
        sim.step().unwrap();
    }
    // It tips over onto a face; whatever it rests on, the body is above the floor and below
    // its start, and the lowest hull point touches the plane.
    let pose = sim.body_pose(0);
    let lowest = [
        DVec3::new(0.0, 0.0, -0.03),
        DVec3::new(0.04, 0.0, 0.01),
        DVec3::new(-0.02, 0.035, 0.01),
        DVec3::new(-0.02, -0.035, 0.01),
    ]
    .iter()
    .map(|&v| pose.transform_point(v).z)
    .fold(f64::INFINITY, f64::min);
    assert!(lowest.abs() < 0.003, "lowest hull vertex at z = {lowest}");
}
