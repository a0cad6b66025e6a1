//! Checks of joint kinds beyond the hinge: prismatic (slide) joints.

use super::*;
use crate::scene::JointKind;

/// A prismatic joint (see [`slider_scene`]) is a joint-space coordinate in metres: the body
/// origin sits at `q·axis` from its rest pose and moves at `q̇·axis`; its servo force is
/// internal to the mechanism (the angular momentum about the free hinge it rides on stays
/// zero while the slide, off the hinge axis, accelerates and the carousel turns in reaction);
/// it tracks its target; its state round-trips bit for bit.
pub fn prismatic_joints_follow_the_scene(factory: Factory) {
    let scene = slider_scene();
    let mut sim = build(factory, &scene);
    let name = sim.backend_name();
    let layout = sim.layout().clone();
    assert_eq!(
        layout.joint_kinds,
        [JointKind::Revolute, JointKind::Prismatic],
        "{name}: joint kinds"
    );
    assert_eq!(
        layout.joint_ranges_rad[1],
        [-0.05, 0.1],
        "{name}: slide range"
    );
    let (hinge, slide) = (0, 1);
    let slider = scene.body_id("slider").expect("slider body");

    // Kinematics: q = 0.03 m at 0.2 m/s on a carousel turned by 0.4 rad (at rest).
    let mut state = sim.state();
    state.engine_cache.clear();
    state.joint_positions_rad = vec![0.4, 0.03];
    state.joint_velocities_rad_s = vec![0.0, 0.2];
    set_state_ok(sim.as_mut(), &state, "a displaced slide");
    let body = &scene.bodies[slider];
    let carousel = sim.body_pose(1);
    let axis_world = carousel.rotation * body.pose_in_parent.rotation * DVec3::X;
    let want = carousel.compose(&body.pose_in_parent).position_m + axis_world * 0.03;
    let got = sim.body_pose(slider);
    assert!(
        (carousel.rotation.to_scaled_axis() - DVec3::Z * 0.4).length() < 1e-5,
        "{name}: carousel at {:?}",
        carousel.rotation
    );
    assert!(
        (got.position_m - want).length() < 1e-5,
        "{name}: slider origin at {:?}, want {want:?}",
        got.position_m
    );
    assert!(
        rotation_distance_rad(
            got.rotation,
            carousel.compose(&body.pose_in_parent).rotation
        ) < 1e-5,
        "{name}: a slide must not rotate its body"
    );
    let twist = sim.body_twist(slider);
    assert!(
        (twist.linear_m_s - axis_world * 0.2).length() < 1e-4
            && twist.angular_rad_s.length() < 1e-5,
        "{name}: slider twist {twist:?}, want {:?} m/s and no rotation",
        axis_world * 0.2
    );

    // The servo moves the slide and nothing else; it tracks its target.
    let mut rest = sim.state();
    rest.engine_cache.clear();
    rest.joint_positions_rad = vec![0.0, 0.0];
    rest.joint_velocities_rad_s = vec![0.0, 0.0];
    set_state_ok(sim.as_mut(), &rest, "the rest state");
    // A smooth 1 s move to 0.06 m, then held: the servo force stays small enough for both
    // engines' integrators to keep angular momentum to well under a percent.
    let period = scene.options.control_period_s();
    let hinge_axis_point = scene.bodies[0].pose_in_parent.position_m;
    let carousel_izz = scene.bodies[1].inertial.principal_inertia_kg_m2.z;
    let slider_inertial = &scene.bodies[slider].inertial;
    let mut q = vec![0.0; 2];
    let (mut worst_l, mut peak_orbital, mut turned) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..steps_for(sim.as_ref(), 2.0) {
        let u = ((k + 1) as f64 * period).min(1.0);
        let target = 0.06 * u * u * (3.0 - 2.0 * u);
        sim.set_actuator_targets(&[target])
            .unwrap_or_else(|e| panic!("{name}: target {target} m rejected: {e}"));
        step_ok(sim.as_mut(), "the slide servo");
        sim.joint_positions(&mut q);
        turned = turned.max(q[hinge].abs());
        // L_z of carousel + slider (the slider's centre of mass is its origin; its inertia is
        // isotropic), about the hinge axis.
        let (pose, twist) = (sim.body_pose(slider), sim.body_twist(slider));
        let orbital = slider_inertial.mass_kg
            * (pose.position_m - hinge_axis_point)
                .cross(twist.linear_m_s)
                .z;
        let l = carousel_izz * sim.body_twist(1).angular_rad_s.z
            + slider_inertial.principal_inertia_kg_m2.z * twist.angular_rad_s.z
            + orbital;
        worst_l = worst_l.max(l.abs());
        peak_orbital = peak_orbital.max(orbital.abs());
    }
    let mut force = [0.0];
    sim.actuator_torques(&mut force);
    println!(
        "{name}: slide at {:.5} m (target 0.06), carousel turned up to {turned:.3} rad, \
         |L_z| up to {worst_l:.2e} kg m^2/s (slider's own up to {peak_orbital:.2e}), servo \
         force {:.3e} N",
        q[slide], force[0]
    );
    assert!(
        (q[slide] - 0.06).abs() < 1e-3,
        "{name}: slide at {} m, target 0.06 m",
        q[slide]
    );
    assert!(
        peak_orbital > 1e-4 && worst_l < 0.02 * peak_orbital,
        "{name}: the slide's servo is not internal: angular momentum about the free hinge \
         reached {worst_l:.3e} kg m^2/s (the slider's own {peak_orbital:.3e})"
    );
    assert!(
        force[0].abs() < 0.2,
        "{name}: servo force {} N at rest on target",
        force[0]
    );

    // Restores replay bit for bit.
    let s = sim.state();
    let a = wiggle_run(sim.as_mut(), 0, 20);
    set_state_ok(sim.as_mut(), &s, "a slider state");
    let b = wiggle_run(sim.as_mut(), 0, 20);
    assert!(
        first_difference(&a, &b).is_none(),
        "{name}: the slider scene does not replay bit for bit after set_state: {:?}",
        first_difference(&a, &b)
    );
}
