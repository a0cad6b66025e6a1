//! Checks of the state contract: basics, bit-exact round trips, cold restores, validation of
//! restored states and inputs.

use super::*;

// ---------------------------------------------------------------------------------------------
// Checks
// ---------------------------------------------------------------------------------------------

/// Layout, initial state, time keeping, step report, gravity and dynamics read back as the
/// scene describes them.
pub fn basics_match_the_scene(factory: Factory) {
    let scene = mechanism_scene();
    let mut sim = build(factory, &scene);
    let name = sim.backend_name();
    assert!(!name.is_empty(), "backend_name is empty");
    let want = ModelLayout::new(&scene);
    let got = sim.layout();
    assert_eq!(got.joint_names, want.joint_names, "{name}: joint order");
    assert_eq!(got.actuator_names, want.actuator_names, "{name}: actuators");
    assert_eq!(got.body_names, want.body_names, "{name}: bodies");
    assert_eq!(got.geom_names, want.geom_names, "{name}: geoms");
    assert_eq!(got.site_names, want.site_names, "{name}: sites");
    assert_eq!(got.free_bodies, want.free_bodies, "{name}: free bodies");
    assert_eq!(sim.scene().name, scene.name, "{name}: scene()");
    assert_eq!(
        sim.gravity(),
        scene.options.gravity_m_s2,
        "{name}: gravity()"
    );
    assert_eq!(
        sim.dynamics(),
        DynamicsParams::nominal(&scene),
        "{name}: dynamics() before any set_dynamics"
    );

    // The documented initial state: zero joints and velocities, free bodies at their scene
    // poses, targets at zero clamped into range, time zero.
    assert_eq!(sim.time_s(), 0.0, "{name}: time at construction");
    let s0 = sim.state();
    assert_eq!(s0.time_s, 0.0, "{name}: state().time_s");
    assert!(
        s0.joint_positions_rad
            .iter()
            .chain(&s0.joint_velocities_rad_s)
            .all(|&v| v.abs() < 1e-9),
        "{name}: initial joints {:?} / {:?}",
        s0.joint_positions_rad,
        s0.joint_velocities_rad_s
    );
    let rest = scene.rest_poses();
    for (fb, &b) in s0.free_bodies.iter().zip(&want.free_bodies) {
        let dp = (fb.pose.position_m - rest[b].position_m).length();
        let dq = rotation_distance_rad(fb.pose.rotation, rest[b].rotation);
        assert!(
            dp < 1e-6 && dq < 1e-5,
            "{name}: initial free body off by {dp} m, {dq} rad"
        );
        let speed = fb.twist.linear_m_s.length() + fb.twist.angular_rad_s.length();
        assert!(
            speed < 1e-9,
            "{name}: initial free-body twist {:?}",
            fb.twist
        );
    }
    let want_targets: Vec<f64> = want
        .actuator_target_ranges_rad
        .iter()
        .map(|&[lo, hi]| 0.0f64.clamp(lo, hi))
        .collect();
    assert_eq!(
        s0.actuator_targets_rad, want_targets,
        "{name}: initial targets"
    );
    for (b, rest_pose) in rest.iter().enumerate() {
        let p = sim.body_pose(b);
        let dp = (p.position_m - rest_pose.position_m).length();
        assert!(
            dp < 1e-6,
            "{name}: body {b} starts {dp} m from its rest pose"
        );
    }

    // Time: one control period per step; set_state sets it exactly.
    let period = scene.options.control_period_s();
    for k in 1..=5 {
        let report = match sim.step() {
            Ok(r) => r,
            Err(e) => panic!("{name}: step {k}: {e}"),
        };
        assert_eq!(
            report.physics_steps, scene.options.substeps,
            "{name}: StepReport::physics_steps"
        );
        assert_eq!(report.warnings, 0, "{name}: warnings on an ordinary step");
        let t = sim.time_s();
        assert!(
            (t - k as f64 * period).abs() < 1e-12,
            "{name}: time {t} after {k} steps of {period}"
        );
        assert_eq!(sim.state().time_s, t, "{name}: state().time_s vs time_s()");
    }
    let mut s = sim.state();
    s.time_s = 12.25;
    set_state_ok(sim.as_mut(), &s, "a state with another time");
    assert_eq!(sim.time_s(), 12.25, "{name}: time after set_state");
    step_ok(sim.as_mut(), "stepping after a time change");
    assert!(
        (sim.time_s() - (12.25 + period)).abs() < 1e-9,
        "{name}: time {} after one step from 12.25",
        sim.time_s()
    );
}

/// `state()` after `set_state(s)` is `s` bit for bit, and the steps after a restore are
/// bit-identical to the ones that followed `state()`, on the same and on a fresh simulator.
pub fn state_round_trip_is_bit_exact(factory: Factory) {
    let scene = mechanism_scene();
    let mut sim = build(factory, &scene);
    let name = sim.backend_name();
    wiggle_run(sim.as_mut(), 0, 40);
    let saved = sim.state();
    let mut contacts: Vec<Contact> = Vec::new();
    sim.contacts(&mut contacts);
    assert!(
        !contacts.is_empty(),
        "{name}: the block should rest on the plane when the state is saved"
    );
    let continued = wiggle_run(sim.as_mut(), 40, 30);

    set_state_ok(sim.as_mut(), &saved, "its own state()");
    if let Some(diff) = state_difference(&sim.state(), &saved) {
        panic!("{name}: state() right after set_state(s) differs from s in {diff}");
    }
    // Restoring twice in a row changes nothing either.
    set_state_ok(sim.as_mut(), &saved, "its own state() (again)");
    let replayed = wiggle_run(sim.as_mut(), 40, 30);
    if let Some((step, at)) = first_difference(&continued, &replayed) {
        panic!("{name}: replay after set_state differs at step {step}, readout number {at}");
    }

    let mut other = build(factory, &scene);
    set_state_ok(other.as_mut(), &saved, "a state from another instance");
    if let Some(diff) = state_difference(&other.state(), &saved) {
        panic!("{name}: a fresh simulator's state() after set_state(s) differs from s in {diff}");
    }
    let elsewhere = wiggle_run(other.as_mut(), 40, 30);
    if let Some((step, at)) = first_difference(&continued, &elsewhere) {
        panic!("{name}: replay on a fresh simulator differs at step {step}, readout number {at}");
    }

    // The state survives serialization (f64 values, no NaN payloads in engine_cache).
    let json = serde_json::to_string(&saved).expect("SimState serializes");
    let back: SimState = serde_json::from_str(&json).expect("SimState deserializes");
    if let Some(diff) = state_difference(&back, &saved) {
        panic!("SimState changed through JSON in {diff}");
    }
    set_state_ok(sim.as_mut(), &back, "a state read back from JSON");
    let from_json = wiggle_run(sim.as_mut(), 40, 30);
    assert!(
        first_difference(&continued, &from_json).is_none(),
        "{name}: replay from a JSON round trip differs"
    );
}

/// A state with an empty `engine_cache` (a cold solver start) is a deterministic restore: the
/// same run every time, on any instance, whatever that instance did before. `state()` right
/// after it has the state's positions, joint velocities, targets and time bit for bit, and its
/// free-body twists to within 1e-12 relative (a backend may store them in another frame).
pub fn cold_restore_is_deterministic(factory: Factory) {
    let scene = mechanism_scene();
    let mut a = build(factory, &scene);
    let name = a.backend_name();
    wiggle_run(a.as_mut(), 0, 25);
    let mut cold = a.state();
    cold.engine_cache.clear();
    wiggle_run(a.as_mut(), 25, 20);
    set_state_ok(a.as_mut(), &cold, "a cold state");
    let restored = a.state();
    assert_eq!(
        (
            &restored.joint_positions_rad,
            &restored.joint_velocities_rad_s,
            &restored.actuator_targets_rad,
            restored.time_s
        ),
        (
            &cold.joint_positions_rad,
            &cold.joint_velocities_rad_s,
            &cold.actuator_targets_rad,
            cold.time_s
        ),
        "{name}: state() after a cold set_state"
    );
    // Poses are exact; twists may be re-expressed in the engine's own frames on a cold restore
    // (MuJoCo keeps the angular velocity in the body frame), which costs round-off.
    for (r, c) in restored.free_bodies.iter().zip(&cold.free_bodies) {
        assert_eq!(
            r.pose, c.pose,
            "{name}: free-body pose after a cold set_state"
        );
        for (got, want) in [
            (r.twist.linear_m_s, c.twist.linear_m_s),
            (r.twist.angular_rad_s, c.twist.angular_rad_s),
        ] {
            let err = (got - want).length();
            assert!(
                err <= 1e-12 * (1.0 + want.length()),
                "{name}: free-body twist {got:?} after a cold set_state of {want:?}"
            );
        }
    }
    let first = wiggle_run(a.as_mut(), 25, 20);
    let mut b = build(factory, &scene);
    wiggle_run(b.as_mut(), 0, 7); // a different history
    set_state_ok(b.as_mut(), &cold, "a cold state on another instance");
    let second = wiggle_run(b.as_mut(), 25, 20);
    if let Some((step, at)) = first_difference(&first, &second) {
        panic!("{name}: two cold restores of one state differ at step {step}, number {at}");
    }
    set_state_ok(a.as_mut(), &cold, "a cold state (again)");
    let third = wiggle_run(a.as_mut(), 25, 20);
    assert!(
        first_difference(&first, &third).is_none(),
        "{name}: a repeated cold restore differs"
    );
}

/// [`SimState::validate`]'s rule, through `set_state`: typed errors for wrong lengths,
/// non-finite numbers, non-unit quaternions and out-of-range targets; a rejected state leaves
/// the simulator untouched; accepted near-unit quaternions are normalized.
pub fn restored_states_are_validated(factory: Factory) {
    let scene = mechanism_scene();
    let mut sim = build(factory, &scene);
    let name = sim.backend_name();
    wiggle_run(sim.as_mut(), 0, 10);
    let good = sim.state();
    let before = state_bits(&good);
    type Mutation = (&'static str, Mutate<SimState>, ErrorKind);
    let wrong_length = |e: &SimError| matches!(e, SimError::WrongLength { .. });
    let not_finite = |e: &SimError| matches!(e, SimError::NotFinite { .. });
    let norm_out_of_range = |e: &SimError| {
        matches!(
            e,
            SimError::OutOfRange {
                what: "free-body quaternion norm",
                index: 0,
                ..
            }
        )
    };
    let target_out_of_range = |e: &SimError| {
        matches!(
            e,
            SimError::OutOfRange {
                what: "actuator targets",
                index: 1,
                ..
            }
        )
    };
    let cases: &[Mutation] = &[
        (
            "a missing joint position",
            |s| {
                s.joint_positions_rad.pop();
            },
            wrong_length,
        ),
        (
            "an extra joint velocity",
            |s| s.joint_velocities_rad_s.push(0.0),
            wrong_length,
        ),
        (
            "a missing free body",
            |s| {
                s.free_bodies.pop();
            },
            wrong_length,
        ),
        (
            "a missing actuator target",
            |s| {
                s.actuator_targets_rad.pop();
            },
            wrong_length,
        ),
        ("a NaN time", |s| s.time_s = f64::NAN, not_finite),
        (
            "a NaN joint position",
            |s| s.joint_positions_rad[1] = f64::NAN,
            |e| {
                matches!(
                    e,
                    SimError::NotFinite {
                        what: "joint positions",
                        index: 1,
                        ..
                    }
                )
            },
        ),
        (
            "an infinite joint velocity",
            |s| s.joint_velocities_rad_s[0] = f64::INFINITY,
            not_finite,
        ),
        (
            "a NaN actuator target",
            |s| s.actuator_targets_rad[0] = f64::NAN,
            not_finite,
        ),
        (
            "a NaN free-body position",
            |s| s.free_bodies[0].pose.position_m.y = f64::NAN,
            not_finite,
        ),
        (
            "a NaN quaternion",
            |s| s.free_bodies[0].pose.rotation.w = f64::NAN,
            not_finite,
        ),
        (
            "an infinite linear velocity",
            |s| s.free_bodies[0].twist.linear_m_s.x = f64::NEG_INFINITY,
            not_finite,
        ),
        (
            "a NaN angular velocity",
            |s| s.free_bodies[0].twist.angular_rad_s.z = f64::NAN,
            not_finite,
        ),
        (
            "a NaN in the engine cache",
            |s| s.engine_cache = vec![f64::NAN; s.engine_cache.len().max(1)],
            not_finite,
        ),
        (
            "a quaternion of norm 1.01",
            |s| s.free_bodies[0].pose.rotation *= 1.01,
            norm_out_of_range,
        ),
        (
            "a quaternion of norm 1 − 3·tolerance",
            |s| s.free_bodies[0].pose.rotation *= 1.0 - 3.0 * QUATERNION_NORM_TOLERANCE,
            norm_out_of_range,
        ),
        (
            "a zero quaternion",
            |s| s.free_bodies[0].pose.rotation = DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0),
            norm_out_of_range,
        ),
        (
            "a target above its range",
            |s| s.actuator_targets_rad[1] = 0.8 + 0.01,
            target_out_of_range,
        ),
        (
            "a target below its range",
            |s| s.actuator_targets_rad[1] = -0.9,
            target_out_of_range,
        ),
    ];
    for (what, mutate, expected) in cases {
        let mut bad = good.clone();
        mutate(&mut bad);
        match sim.set_state(&bad) {
            Ok(()) => panic!("{name}: set_state accepted {what}"),
            Err(e) => assert!(expected(&e), "{name}: {what} gave the wrong error: {e:?}"),
        }
        // The core's validator gives the same verdict.
        assert!(
            bad.validate(sim.layout()).is_err(),
            "SimState::validate accepted {what}"
        );
        assert!(
            state_bits(&sim.state()) == before,
            "{name}: rejecting {what} changed the simulator"
        );
    }
    step_ok(sim.as_mut(), "stepping after rejected states");

    // Accepted: a cold start, targets at their bounds, and a quaternion off unit by less than
    // the tolerance, which the backend normalizes.
    let mut ok = good.clone();
    ok.engine_cache.clear();
    ok.actuator_targets_rad[0] = 1.0;
    ok.actuator_targets_rad[1] = -0.8;
    let scale = 1.0 + 0.5 * QUATERNION_NORM_TOLERANCE;
    let unit = ok.free_bodies[0].pose.rotation.normalize();
    ok.free_bodies[0].pose.rotation = unit * scale;
    assert!(
        ok.validate(sim.layout()).is_ok(),
        "validate rejected {ok:?}"
    );
    set_state_ok(
        sim.as_mut(),
        &ok,
        "a valid state with a near-unit quaternion",
    );
    let restored = sim.state();
    let q = restored.free_bodies[0].pose.rotation;
    assert!(
        (q.length() - 1.0).abs() < 1e-6,
        "{name}: a near-unit quaternion was not normalized: norm {}",
        q.length()
    );
    assert!(
        rotation_distance_rad(q, unit) < 1e-6,
        "{name}: normalization turned the body by {} rad",
        rotation_distance_rad(q, unit)
    );
    assert_eq!(
        restored.actuator_targets_rad, ok.actuator_targets_rad,
        "{name}: targets at their bounds"
    );
    for _ in 0..10 {
        step_ok(sim.as_mut(), "stepping from a normalized state");
    }
    let q = sim.state().free_bodies[0].pose.rotation;
    assert!(
        (q.length() - 1.0).abs() <= QUATERNION_NORM_TOLERANCE,
        "{name}: the engine's own quaternion has norm {}, which its set_state would reject",
        q.length()
    );
}

/// Actuator targets, gravity and dynamics parameters are checked: typed errors and nothing
/// changed when they are rejected.
pub fn inputs_are_validated(factory: Factory) {
    let scene = mechanism_scene();
    let mut sim = build(factory, &scene);
    let name = sim.backend_name();
    let good = vec![0.3, -0.2];
    sim.set_actuator_targets(&good)
        .unwrap_or_else(|e| panic!("{name}: valid targets rejected: {e}"));
    let before = state_bits(&sim.state());
    let bad_targets: &[(&str, Vec<f64>, ErrorKind)] = &[
        ("one target too few", vec![0.0], |e| {
            matches!(e, SimError::WrongLength { .. })
        }),
        ("one target too many", vec![0.0; 3], |e| {
            matches!(e, SimError::WrongLength { .. })
        }),
        ("a NaN target", vec![0.0, f64::NAN], |e| {
            matches!(e, SimError::NotFinite { index: 1, .. })
        }),
        ("an infinite target", vec![f64::INFINITY, 0.0], |e| {
            matches!(e, SimError::NotFinite { index: 0, .. })
        }),
        ("a target above its range", vec![1.1, 0.0], |e| {
            matches!(e, SimError::OutOfRange { index: 0, .. })
        }),
        ("a target below its range", vec![0.0, -0.81], |e| {
            matches!(e, SimError::OutOfRange { index: 1, .. })
        }),
    ];
    for (what, targets, expected) in bad_targets {
        match sim.set_actuator_targets(targets) {
            Ok(()) => panic!("{name}: set_actuator_targets accepted {what}"),
            Err(e) => assert!(expected(&e), "{name}: {what} gave {e:?}"),
        }
        assert!(
            state_bits(&sim.state()) == before,
            "{name}: rejected targets ({what}) changed the state"
        );
    }
    // Inside the 1e-6 rad slack is accepted.
    sim.set_actuator_targets(&[1.0 + 5e-7, -0.8 - 5e-7])
        .unwrap_or_else(|e| panic!("{name}: targets within the slack rejected: {e}"));
    sim.set_actuator_targets(&good).expect("valid targets");

    let g = sim.gravity();
    for bad in [
        DVec3::new(f64::NAN, 0.0, -9.81),
        DVec3::new(0.0, f64::INFINITY, 0.0),
    ] {
        assert!(
            matches!(sim.set_gravity(bad), Err(SimError::NotFinite { .. })),
            "{name}: set_gravity({bad:?}) not rejected as NotFinite"
        );
        assert_eq!(
            sim.gravity(),
            g,
            "{name}: rejected gravity changed gravity()"
        );
    }

    let nominal = sim.dynamics();
    let bad_dynamics: &[(&str, Mutate<DynamicsParams>)] = &[
        ("a missing body mass", |p| {
            p.body_mass_kg.pop();
        }),
        ("an extra joint damping", |p| p.joint_damping.push(0.0)),
        ("a missing geom friction", |p| {
            p.geom_friction.pop();
        }),
        ("a zero mass", |p| p.body_mass_kg[1] = 0.0),
        ("a NaN damping", |p| p.joint_damping[0] = f64::NAN),
        ("a negative friction", |p| p.geom_friction[0] = -0.1),
        ("a negative kp", |p| p.actuator_kp[0] = -1.0),
        ("an inverted joint range", |p| {
            p.joint_range_rad[0] = [1.0, -1.0]
        }),
        ("a zero coupling stiffness", |p| {
            p.coupling_stiffness_nm_per_rad[0] = 0.0
        }),
    ];
    for (what, mutate) in bad_dynamics {
        let mut p = nominal.clone();
        mutate(&mut p);
        assert!(
            sim.set_dynamics(&p).is_err(),
            "{name}: set_dynamics accepted {what}"
        );
        assert_eq!(
            sim.dynamics(),
            nominal,
            "{name}: rejected {what} changed dynamics()"
        );
    }
    let mut p = nominal.clone();
    p.joint_damping[1] *= 2.0;
    p.body_mass_kg[1] *= 1.5;
    sim.set_dynamics(&p)
        .unwrap_or_else(|e| panic!("{name}: valid dynamics rejected: {e}"));
    assert_eq!(sim.dynamics(), p, "{name}: dynamics() after set_dynamics");
    step_ok(sim.as_mut(), "stepping after input checks");
}
