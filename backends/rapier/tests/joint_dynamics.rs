//! Joint-space semantics against closed forms: armature on the joint's own inertia, viscous
//! damping, and the coupling tendon.

use inhand_core::glam::{DQuat, DVec3};
use inhand_core::math::Pose;
use inhand_core::scene::{
    Actuator, Body, Inertial, Joint, JointCoupling, RevoluteJoint, Scene, Shape,
};
use inhand_core::{scene::Geom, Simulator};
use inhand_rapier::RapierSimulator;

const LINK_INERTIA: f64 = 1e-6;

fn link(name: &str, parent: Option<usize>, armature: f64, damping: f64) -> Body {
    Body {
        name: name.into(),
        parent,
        pose_in_parent: Pose::from_position(DVec3::new(0.0, 0.0, 0.05)),
        joint: Joint::Revolute(RevoluteJoint {
            name: format!("{name}_joint"),
            axis: DVec3::new(0.0, 1.0, 1.0).normalize(),
            range_rad: None,
            damping_nm_s_per_rad: damping,
            armature_kg_m2: armature,
            friction_loss_nm: 0.0,
        }),
        geoms: vec![Geom::new(
            format!("{name}_geom"),
            Shape::Sphere { radius_m: 0.005 },
            Pose::IDENTITY,
            1.0,
        )],
        inertial: Inertial {
            mass_kg: 0.01,
            com_m: DVec3::ZERO,
            principal_inertia_kg_m2: DVec3::splat(LINK_INERTIA),
            principal_axes: DQuat::IDENTITY,
        },
        sites: Vec::new(),
    }
}

fn servo(joint: &str, kp: f64) -> Actuator {
    Actuator {
        name: format!("{joint}_servo"),
        joint: joint.into(),
        kp_nm_per_rad: kp,
        kd_nm_s_per_rad: 0.0,
        force_limit_nm: 100.0,
        target_range_rad: [-1.0, 1.0],
        tendon: Vec::new(),
    }
}

fn scene_with(bodies: Vec<Body>) -> Scene {
    let mut scene = Scene::new("joints");
    scene.options.gravity_m_s2 = DVec3::ZERO;
    scene.options.timestep_s = 1.0 / 240.0;
    scene.options.substeps = 1;
    for b in bodies {
        scene.add_body(b);
    }
    scene
}

#[test]
fn armature_sets_the_servo_oscillation_period() {
    let armature = 0.001;
    let kp = 1.0;
    let mut scene = scene_with(vec![link("l", None, armature, 0.0)]);
    scene.actuators.push(servo("l_joint", kp));
    let mut sim = RapierSimulator::new(&scene).expect("builds");
    let mut state = sim.state();
    state.engine_cache.clear();
    state.joint_positions_rad[0] = 0.1;
    sim.set_state(&state).expect("restore");
    // Time between the first and the third downward zero crossings = 2 periods.
    let mut q = [0.0];
    let mut last = 0.1;
    let mut crossings = Vec::new();
    while crossings.len() < 3 && sim.time_s() < 2.0 {
        sim.step().expect("stable");
        sim.joint_positions(&mut q);
        if last > 0.0 && q[0] <= 0.0 {
            // Linear interpolation inside the step.
            let dt = scene.options.timestep_s;
            crossings.push(sim.time_s() - dt * q[0] / (q[0] - last));
        }
        last = q[0];
    }
    assert_eq!(crossings.len(), 3, "no oscillation");
    let period = (crossings[2] - crossings[0]) / 2.0;
    let expected = std::f64::consts::TAU * ((armature + LINK_INERTIA) / kp).sqrt();
    println!("servo period {period:.5} s, closed form {expected:.5} s");
    assert!((period - expected).abs() < 0.01 * expected);
}

#[test]
fn joint_damping_is_viscous_and_implicit() {
    let (armature, damping) = (0.001, 0.01);
    let scene = scene_with(vec![link("l", None, armature, damping)]);
    let mut sim = RapierSimulator::new(&scene).expect("builds");
    let mut state = sim.state();
    state.engine_cache.clear();
    state.joint_velocities_rad_s[0] = 2.0;
    sim.set_state(&state).expect("restore");
    let steps = 48;
    for _ in 0..steps {
        sim.step().expect("stable");
    }
    let mut qd = [0.0];
    sim.joint_velocities(&mut qd);
    // Backward Euler on I·q̈ = −d·q̇: q̇ₙ = q̇₀ / (1 + h·d/I)ⁿ.
    let inertia = armature + LINK_INERTIA;
    let h = scene.options.timestep_s;
    let implicit = 2.0 / (1.0 + h * damping / inertia).powi(steps);
    let exact = 2.0 * (-damping / inertia * h * steps as f64).exp();
    println!(
        "q̇ after 0.2 s: {:.5}, backward Euler {implicit:.5}, exact {exact:.5}",
        qd[0]
    );
    assert!((qd[0] - implicit).abs() < 0.01 * implicit);
}

#[test]
fn coupling_makes_the_follower_track_ratio_times_the_leader() {
    let mut leader = link("leader", None, 0.001, 0.05);
    leader.pose_in_parent = Pose::IDENTITY;
    let follower = link("follower", Some(0), 0.001, 0.05);
    let mut scene = scene_with(vec![leader, follower]);
    scene.actuators.push(servo("leader_joint", 1.0));
    let ratio = 0.00805 / 0.00705;
    scene.couplings.push(JointCoupling {
        name: "tendon".into(),
        follower: "follower_joint".into(),
        leader: "leader_joint".into(),
        ratio,
        stiffness_nm_per_rad: 10.0,
        damping_nm_s_per_rad: 0.05,
    });
    let mut sim = RapierSimulator::new(&scene).expect("builds");
    sim.set_actuator_targets(&[0.5]).expect("target");
    for _ in 0..480 {
        sim.step().expect("stable");
    }
    let mut q = [0.0; 2];
    sim.joint_positions(&mut q);
    println!(
        "leader {:.5}, follower {:.5} (ratio·leader {:.5})",
        q[0],
        q[1],
        ratio * q[0]
    );
    assert!((q[0] - 0.5).abs() < 0.01, "leader {}", q[0]);
    assert!((q[1] - ratio * q[0]).abs() < 0.01, "follower {}", q[1]);
}
