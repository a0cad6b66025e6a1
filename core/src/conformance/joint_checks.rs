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

/// Signed swing angle about the rest frame's y axis of a ball-joint rotation, rad.
fn swing_about_y(rotation: DQuat) -> f64 {
    let q = if rotation.w < 0.0 {
        -rotation
    } else {
        rotation
    };
    q.to_scaled_axis().y
}

/// The ball pendulum's swing for `seconds` from `swing_rad` about the rest frame's y axis, at
/// rest: the times (s) at which the swing angle crosses zero, the largest off-plane rotation
/// (x and z components of the rotation vector, rad) and the largest swing angle over the last
/// `window_s` seconds.
fn ball_swing(
    factory: Factory,
    damping: f64,
    swing_rad: f64,
    seconds: f64,
    window_s: f64,
) -> (Vec<f64>, f64, f64) {
    let scene = ball_pendulum_scene(damping, None);
    let mut sim = build(factory, &scene);
    let mut state = sim.state();
    state.engine_cache.clear();
    state.ball_joints[0].rotation = DQuat::from_rotation_y(swing_rad);
    set_state_ok(sim.as_mut(), &state, "a swung ball pendulum");
    let period = scene.options.control_period_s();
    let (mut crossings, mut off_plane, mut amplitude) = (Vec::new(), 0.0f64, 0.0f64);
    let mut last = swing_rad;
    let steps = steps_for(sim.as_ref(), seconds);
    let window_from = steps.saturating_sub((window_s / period).ceil() as usize);
    for k in 0..steps {
        step_ok(sim.as_mut(), "the ball pendulum");
        let rotation = sim.state().ball_joints[0].rotation;
        let angle = swing_about_y(rotation);
        let v = rotation.to_scaled_axis();
        off_plane = off_plane.max(v.x.abs()).max(v.z.abs());
        if angle.signum() != last.signum() {
            // Linear interpolation between the two control steps.
            let t0 = k as f64 * period;
            crossings.push(t0 + period * last.abs() / (last.abs() + angle.abs()));
        }
        if k >= window_from {
            amplitude = amplitude.max(angle.abs());
        }
        last = angle;
    }
    (crossings, off_plane, amplitude)
}

/// A ball joint (see [`ball_pendulum_scene`]): its state is the rotation of the body from its
/// rest frame and the body-frame angular velocity, read back as set (by `state()` and,
/// identically, by `Simulator::ball_joints`) and reflected in the body poses and twists; a swing in a vertical plane stays in it at the small-angle period
/// `2π·√(I_pivot / (m·g·l))` of the pendulum; its damping takes energy out; its rotation-angle
/// limit catches a throw (overshooting by no more than a soft limit); its state replays bit for
/// bit and restores cold deterministically.
pub fn ball_joints_follow_the_scene(factory: Factory) {
    let scene = ball_pendulum_scene(0.0, None);
    let mut sim = build(factory, &scene);
    let name = sim.backend_name().to_string();
    assert_eq!(
        sim.layout().ball_joint_names,
        ["pivot"],
        "{name}: ball joints in the layout"
    );
    assert_eq!(
        sim.layout().joint_names,
        ["paddle_hinge"],
        "{name}: joint space"
    );
    let rest = sim.state();
    assert_eq!(
        rest.ball_joints.len(),
        1,
        "{name}: ball joints in the state"
    );
    assert!(
        rotation_distance_rad(rest.ball_joints[0].rotation, DQuat::IDENTITY) < 1e-6,
        "{name}: a ball joint starts at its rest frame"
    );

    // Kinematics of a turned, spinning joint (cold restore).
    let rotation = DQuat::from_axis_angle(DVec3::new(1.0, 1.0, 0.5).normalize(), 0.6);
    let omega_body = DVec3::new(0.3, -0.2, 0.5);
    let mut state = rest.clone();
    state.engine_cache.clear();
    state.ball_joints[0].rotation = rotation;
    state.ball_joints[0].angular_velocity_rad_s = omega_body;
    state.joint_positions_rad = vec![0.2];
    set_state_ok(sim.as_mut(), &state, "a turned ball joint");
    let read = sim.state().ball_joints[0];
    let mut quick = Vec::new();
    sim.ball_joints(&mut quick);
    assert_eq!(
        quick,
        sim.state().ball_joints,
        "{name}: Simulator::ball_joints differs from state().ball_joints"
    );
    assert!(
        rotation_distance_rad(read.rotation, rotation) < 1e-6
            && (read.angular_velocity_rad_s - omega_body).length() < 1e-5,
        "{name}: ball joint read back as {read:?}, set {rotation:?} at {omega_body:?} rad/s"
    );
    let bob = scene.body_id("bob").expect("bob");
    let paddle = scene.body_id("paddle").expect("paddle");
    let bob_rest = scene.bodies[0]
        .pose_in_parent
        .compose(&scene.bodies[bob].pose_in_parent);
    let bob_pose = sim.body_pose(bob);
    let want_rotation = bob_rest.rotation * rotation;
    assert!(
        rotation_distance_rad(bob_pose.rotation, want_rotation) < 1e-5
            && (bob_pose.position_m - bob_rest.position_m).length() < 1e-5,
        "{name}: bob at {bob_pose:?}, want rotation {want_rotation:?} about the fixed pivot"
    );
    let paddle_want = bob_pose
        .compose(&scene.bodies[paddle].pose_in_parent)
        .compose(&Pose::new(DVec3::ZERO, DQuat::from_rotation_x(0.2)));
    let paddle_pose = sim.body_pose(paddle);
    assert!(
        (paddle_pose.position_m - paddle_want.position_m).length() < 1e-5
            && rotation_distance_rad(paddle_pose.rotation, paddle_want.rotation) < 1e-5,
        "{name}: paddle at {paddle_pose:?}, want {paddle_want:?}"
    );
    let twist = sim.body_twist(bob);
    let omega_world = want_rotation * omega_body;
    assert!(
        (twist.angular_rad_s - omega_world).length() < 1e-4 && twist.linear_m_s.length() < 1e-4,
        "{name}: bob twist {twist:?}, want {omega_world:?} rad/s about a still pivot"
    );

    // Dynamics: the small-angle period of the compound pendulum (paddle held rigid by its
    // servo; its hinge is perpendicular to the swing plane), swinging about the rest y axis.
    let g = scene.options.gravity_m_s2.length();
    let (mut i_pivot, mut moment) = (0.0, 0.0);
    for (body, depth) in [(bob, 0.0), (paddle, BALL_PENDULUM_ARM_M)] {
        let inertial = &scene.bodies[body].inertial;
        let d = depth - inertial.com_m.z;
        i_pivot += inertial.principal_inertia_kg_m2.y + inertial.mass_kg * d * d;
        moment += inertial.mass_kg * d;
    }
    let expected_period = std::f64::consts::TAU * (i_pivot / (moment * g)).sqrt();
    let (crossings, off_plane, amplitude) = ball_swing(factory, 0.0, 0.1, 2.5, expected_period);
    assert!(
        crossings.len() >= 4,
        "{name}: the pendulum crossed its rest only {} times in 2.5 s",
        crossings.len()
    );
    let measured_period = crossings[3] - crossings[1];
    let (_, _, damped_amplitude) = ball_swing(factory, 0.05, 0.1, 2.5, expected_period);
    println!(
        "{name}: ball pendulum period {measured_period:.4} s (small-angle {expected_period:.4} \
         s), off-plane up to {off_plane:.2e} rad, amplitude over the last period {amplitude:.4} \
         rad undamped, {damped_amplitude:.4} rad with 0.05 N m s/rad"
    );
    assert!(
        (measured_period / expected_period - 1.0).abs() < 0.02,
        "{name}: ball pendulum period {measured_period} s, small-angle theory {expected_period} s"
    );
    assert!(
        off_plane < 1e-3,
        "{name}: a planar swing left its plane by {off_plane} rad"
    );
    assert!(
        amplitude > 0.09,
        "{name}: the undamped swing decayed from 0.1 to {amplitude} rad"
    );
    assert!(
        damped_amplitude < 0.5 * amplitude,
        "{name}: ball damping 0.05 N m s/rad left {damped_amplitude} rad (undamped {amplitude})"
    );

    // The rotation-angle limit: thrown outwards at 3 rad/s (enough to swing to 0.43 rad), the
    // pendulum is caught at 0.2 rad, past it by no more than a soft limit lets it (MuJoCo's
    // default soft limit: to 0.240 rad).
    let limited = ball_pendulum_scene(0.0, Some(0.2));
    let mut caught = build(factory, &limited);
    let mut thrown = caught.state();
    thrown.engine_cache.clear();
    thrown.ball_joints[0].angular_velocity_rad_s = DVec3::new(0.0, 3.0, 0.0);
    set_state_ok(caught.as_mut(), &thrown, "a thrown ball pendulum");
    let mut peak = 0.0f64;
    for _ in 0..steps_for(caught.as_ref(), 0.5) {
        step_ok(caught.as_mut(), "the limited ball pendulum");
        let r = caught.state().ball_joints[0].rotation;
        peak = peak.max(rotation_distance_rad(r, DQuat::IDENTITY));
    }
    println!("{name}: limited ball joint (0.2 rad) peaked at {peak:.4} rad");
    assert!(
        (0.2..0.26).contains(&peak),
        "{name}: a ball joint limited to 0.2 rad, thrown to swing to 0.43 rad, peaked at {peak}"
    );

    // Replays: warm (from `state()`) bit for bit, and cold restores alike on any instance.
    for _ in 0..10 {
        step_ok(sim.as_mut(), "the ball pendulum");
    }
    let s = sim.state();
    let a = wiggle_run(sim.as_mut(), 0, 20);
    set_state_ok(sim.as_mut(), &s, "a ball pendulum state");
    let b = wiggle_run(sim.as_mut(), 0, 20);
    assert!(
        first_difference(&a, &b).is_none(),
        "{name}: the ball pendulum does not replay bit for bit after set_state: {:?}",
        first_difference(&a, &b)
    );
    let mut cold = s.clone();
    cold.engine_cache.clear();
    let mut other = build(factory, &scene);
    set_state_ok(sim.as_mut(), &cold, "a cold ball pendulum state");
    set_state_ok(other.as_mut(), &cold, "a cold ball pendulum state");
    let a = wiggle_run(sim.as_mut(), 0, 20);
    let b = wiggle_run(other.as_mut(), 0, 20);
    assert!(
        first_difference(&a, &b).is_none(),
        "{name}: cold restores of a ball pendulum differ: {:?}",
        first_difference(&a, &b)
    );
}
