//! Checks of the physics contract: gravity and dynamics changes, contacts, blow-ups, `Send`.

use super::*;

/// `set_gravity` changes a free fall from the next step, survives `set_state`, and zero
/// gravity leaves a body at rest where it is.
pub fn gravity_changes_take_effect(factory: Factory) {
    let scene = falling_ball_scene();
    let mut sim = build(factory, &scene);
    let name = sim.backend_name();
    let s0 = sim.state();
    let p0 = s0.free_bodies[0].pose.position_m;
    let duration = 0.25;
    let dt = scene.options.timestep_s;
    let fall = |sim: &mut dyn Simulator, g: DVec3, label: &str| {
        set_state_ok(sim, &s0, "the initial state");
        run_for(sim, duration, label);
        let t = sim.time_s();
        let moved = sim.body_pose(0).position_m - p0;
        let want = 0.5 * g * t * t;
        // Semi-implicit Euler is off by ½·g·dt·t; f32 engines add round-off.
        let bound = 0.5 * g.length() * dt * t * 1.1 + 1e-5;
        let err = (moved - want).length();
        println!(
            "{name}: fall under {g:?}: moved {moved:?}, error {err:.2e} m (bound {bound:.2e})"
        );
        assert!(
            err <= bound,
            "{name}: {label}: moved {moved:?}, want {want:?} (error {err} > {bound})"
        );
        let v = sim.body_twist(0).linear_m_s;
        assert!(
            (v - g * t).length() < 1e-4 * (1.0 + g.length() * t),
            "{name}: {label}: velocity {v:?}, want {:?}",
            g * t
        );
    };
    fall(sim.as_mut(), scene.options.gravity_m_s2, "the nominal fall");

    let g2 = DVec3::new(1.5, -2.0, -4.0);
    sim.set_gravity(g2)
        .unwrap_or_else(|e| panic!("{name}: set_gravity rejected {g2:?}: {e}"));
    assert_eq!(sim.gravity(), g2, "{name}: gravity() after set_gravity");
    // set_state restores the state, not the gravity: the fall follows g2.
    fall(sim.as_mut(), g2, "a fall after set_gravity and set_state");
    assert_eq!(sim.gravity(), g2, "{name}: set_state changed gravity()");

    // Effective from the very next step: one control step's Δv is g·period.
    set_state_ok(sim.as_mut(), &s0, "the initial state");
    step_ok(sim.as_mut(), "one step under g2");
    let v1 = sim.body_twist(0).linear_m_s;
    let g3 = DVec3::new(0.0, 3.0, 2.0);
    sim.set_gravity(g3).expect("finite gravity");
    step_ok(sim.as_mut(), "one step after changing gravity mid-flight");
    let dv = sim.body_twist(0).linear_m_s - v1;
    let period = scene.options.control_period_s();
    assert!(
        (dv - g3 * period).length() < 1e-5,
        "{name}: Δv over the step after set_gravity({g3:?}) is {dv:?}, want {:?}",
        g3 * period
    );

    sim.set_gravity(DVec3::ZERO).expect("zero gravity");
    set_state_ok(sim.as_mut(), &s0, "the initial state");
    run_for(sim.as_mut(), duration, "zero gravity");
    let moved = (sim.body_pose(0).position_m - p0).length();
    assert!(
        moved < 1e-9,
        "{name}: at rest in zero gravity, moved {moved} m"
    );
}

/// Joint damping, body mass (inertia scales with it) and geom friction set through
/// `set_dynamics` change the motion as documented, and survive `set_state`.
pub fn dynamics_changes_take_effect(factory: Factory) {
    // Damping: a free spinner slows as ω(t) = ω₀·exp(−d·t/I) (implicit damping: within 1 %).
    let scene = spinner_scene(None);
    let mut sim = build(factory, &scene);
    let name = sim.backend_name();
    let inertia = 1e-3;
    let omega0 = 2.0;
    let mut s0 = sim.state();
    s0.joint_velocities_rad_s[0] = omega0;
    let spin_after = |sim: &mut dyn Simulator, seconds: f64| {
        set_state_ok(sim, &s0, "a spinning state");
        run_for(sim, seconds, "spinning");
        let mut qd = [0.0];
        sim.joint_velocities(&mut qd);
        qd[0]
    };
    let free = spin_after(sim.as_mut(), 0.5);
    assert!(
        (free - omega0).abs() < 1e-3 * omega0,
        "{name}: an undamped spinner slowed to {free} rad/s"
    );
    let mut p = sim.dynamics();
    let damping = 2e-3;
    p.joint_damping[0] = damping;
    sim.set_dynamics(&p).expect("valid damping");
    let damped = spin_after(sim.as_mut(), 0.5);
    let want = omega0 * (-damping * 0.5 / inertia).exp();
    println!("{name}: damping {damping}: ω(0.5 s) = {damped:.5} rad/s, exp model {want:.5}");
    assert!(
        (damped - want).abs() < 0.02 * want,
        "{name}: damped spin {damped} rad/s, want ≈ {want}"
    );

    // Mass: a saturated servo (constant torque τ) accelerates the link at τ/I; doubling the
    // mass doubles the inertia and halves the spin-up.
    let tau = 1e-3;
    let scene = spinner_scene(Some(tau));
    let mut sim = build(factory, &scene);
    sim.set_actuator_targets(&[10.0]).expect("target in range");
    let s0 = sim.state();
    let spin_up = |sim: &mut dyn Simulator| {
        set_state_ok(sim, &s0, "the servo start state");
        run_for(sim, 0.5, "spin-up");
        let mut torque = [0.0];
        sim.actuator_torques(&mut torque);
        assert!(
            (torque[0] - tau).abs() < 1e-9,
            "{}: saturated servo torque {} N·m, want {tau}",
            sim.backend_name(),
            torque[0]
        );
        let mut qd = [0.0];
        sim.joint_velocities(&mut qd);
        qd[0]
    };
    let nominal = spin_up(sim.as_mut());
    let want = tau / inertia * 0.5;
    assert!(
        (nominal - want).abs() < 0.02 * want,
        "{name}: spin-up {nominal} rad/s under {tau} N·m, want {want}"
    );
    let mut p = sim.dynamics();
    p.body_mass_kg[1] *= 2.0;
    sim.set_dynamics(&p).expect("valid mass");
    let heavy = spin_up(sim.as_mut());
    println!("{name}: mass ×2: spin-up {heavy:.5} vs {nominal:.5} rad/s");
    assert!(
        (heavy / nominal - 0.5).abs() < 0.01,
        "{name}: doubling the mass changed the spin-up by ×{} (want ×0.5)",
        heavy / nominal
    );

    // Friction: a box sliding at 1 m/s keeps going on a frictionless floor and stops after
    // about v²/(2·μ·g) with μ = 0.5.
    let scene = box_on_plane_scene();
    let mut sim = build(factory, &scene);
    run_for(sim.as_mut(), 0.5, "settling the box");
    let mut s0 = sim.state();
    s0.engine_cache.clear();
    s0.free_bodies[0].twist = Twist {
        linear_m_s: DVec3::new(1.0, 0.0, 0.0),
        angular_rad_s: DVec3::ZERO,
    };
    let x0 = s0.free_bodies[0].pose.position_m.x;
    let slide = |sim: &mut dyn Simulator, mu: f64| {
        let mut p = sim.dynamics();
        p.geom_friction.iter_mut().for_each(|f| *f = mu);
        sim.set_dynamics(&p).expect("valid friction");
        set_state_ok(sim, &s0, "a sliding state");
        run_for(sim, 0.4, "sliding");
        let x = sim.body_pose(0).position_m.x - x0;
        let v = sim.body_twist(0).linear_m_s.x;
        (x, v)
    };
    let (x_free, v_free) = slide(sim.as_mut(), 0.0);
    let (x_rough, v_rough) = slide(sim.as_mut(), 0.5);
    let stop = 1.0 / (2.0 * 0.5 * 9.81);
    println!(
        "{name}: μ = 0: slid {x_free:.3} m, v {v_free:.3}; μ = 0.5: slid {x_rough:.3} m \
         (v²/2μg = {stop:.3}), v {v_rough:.3}"
    );
    assert!(
        v_free > 0.95 && x_free > 0.38,
        "{name}: on a frictionless floor the box slowed to {v_free} m/s after {x_free} m"
    );
    assert!(
        v_rough.abs() < 0.02 && (x_rough - stop).abs() < 0.3 * stop,
        "{name}: with μ = 0.5 the box slid {x_rough} m (want ≈ {stop}) and moves at {v_rough}"
    );
}

/// A box resting on a plane reports box–plane contacts with unit vertical normals, small
/// depths and a total normal force of m·g (also after a mass change), and none once lifted.
pub fn resting_box_reports_contacts(factory: Factory) {
    let scene = box_on_plane_scene();
    let mut sim = build(factory, &scene);
    let name = sim.backend_name();
    let layout = sim.layout().clone();
    let box_geom = layout.geom("box_geom").expect("box geom");
    let ground_geom = layout.geom("ground").expect("ground geom");
    let s0 = sim.state();
    let settle = |sim: &mut dyn Simulator, mass: f64| {
        let mut p = sim.dynamics();
        p.body_mass_kg[0] = mass;
        sim.set_dynamics(&p).expect("valid mass");
        set_state_ok(sim, &s0, "the initial state");
        run_for(sim, 1.5, "settling on the plane");
        let z = sim.body_pose(0).position_m.z;
        let speed = sim.body_twist(0).linear_m_s.length();
        let mut contacts = Vec::new();
        sim.contacts(&mut contacts);
        let total: f64 = contacts.iter().map(|c| c.normal_force_n).sum();
        println!(
            "{name}: box of {mass} kg at rest: {} contacts, Σ normal force {total:.4} N \
             (m·g {:.4}), height error {:.2} mm, speed {speed:.1e} m/s",
            contacts.len(),
            mass * 9.81,
            (z - BOX_HALF_M) * 1e3
        );
        assert!(
            !contacts.is_empty(),
            "{name}: a resting box reports no contacts"
        );
        assert!(
            (z - BOX_HALF_M).abs() < 3e-3,
            "{name}: rest height {z}, want ≈ {BOX_HALF_M}"
        );
        assert!(speed < 1e-2, "{name}: still moving at {speed} m/s");
        for c in &contacts {
            let pair = [c.geom_a, c.geom_b];
            assert!(
                pair == [box_geom, ground_geom] || pair == [ground_geom, box_geom],
                "{name}: contact between geoms {pair:?}"
            );
            assert_eq!(c.body_a, layout.geom_bodies[c.geom_a], "{name}: body_a");
            assert_eq!(c.body_b, layout.geom_bodies[c.geom_b], "{name}: body_b");
            assert!(
                (c.normal.length() - 1.0).abs() < 1e-5,
                "{name}: normal {:?} is not unit",
                c.normal
            );
            // From a to b: up when the ground is a.
            let up = if c.geom_a == ground_geom { 1.0 } else { -1.0 };
            assert!(
                (c.normal.z - up).abs() < 1e-3,
                "{name}: normal {:?} (a = {})",
                c.normal,
                c.geom_a
            );
            assert!(
                c.depth_m > -1e-3 && c.depth_m < 5e-3,
                "{name}: contact depth {} m",
                c.depth_m
            );
            assert!(
                c.position_m.z.abs() < 5e-3,
                "{name}: contact at {:?}",
                c.position_m
            );
            assert!(
                c.normal_force_n >= 0.0 && c.normal_force_n.is_finite(),
                "{name}: normal force {}",
                c.normal_force_n
            );
        }
        let weight = mass * 9.81;
        assert!(
            (total - weight).abs() < 0.05 * weight,
            "{name}: Σ normal force {total} N, want m·g = {weight} N"
        );
    };
    settle(sim.as_mut(), BOX_MASS_KG);
    settle(sim.as_mut(), 2.0 * BOX_MASS_KG);

    let mut lifted = s0.clone();
    lifted.engine_cache.clear();
    lifted.free_bodies[0].pose.position_m.z = 1.0;
    set_state_ok(sim.as_mut(), &lifted, "a lifted box");
    let mut contacts = Vec::new();
    sim.contacts(&mut contacts);
    assert!(
        contacts.is_empty(),
        "{name}: right after set_state, a box 1 m up reports {} contacts",
        contacts.len()
    );
    step_ok(sim.as_mut(), "a step in the air");
    sim.contacts(&mut contacts);
    assert!(
        contacts.is_empty(),
        "{name}: a box 1 m up reports {} contacts",
        contacts.len()
    );
}

/// Drives `sim` until a step fails, asserting that every `Ok` step left finite numbers, and
/// returns the error (panics if none within `max_steps`).
pub(super) fn run_until_error(sim: &mut dyn Simulator, max_steps: usize, what: &str) -> SimError {
    let name = sim.backend_name();
    for k in 0..max_steps {
        match sim.step() {
            Ok(_) => {
                let s = sim.state();
                assert!(
                    all_finite(&s),
                    "{name}: {what}: step {k} returned Ok with non-finite numbers in the state"
                );
                let p = sim.body_pose(s.free_bodies.len().min(1));
                assert!(
                    crate::math::is_finite_vec(p.position_m),
                    "{name}: {what}: step {k} returned Ok with a non-finite body pose"
                );
            }
            Err(e) => return e,
        }
    }
    panic!("{name}: {what}: no error within {max_steps} steps");
}

/// A blown-up state ends in `SimError::Unstable` — never in a panic, and never in an `Ok`
/// step with non-finite numbers — and `set_state` afterwards recovers bit-exactly.
pub fn blow_ups_are_unstable(factory: Factory) {
    let scene = mechanism_scene();
    let mut sim = build(factory, &scene);
    let name = sim.backend_name();
    wiggle_run(sim.as_mut(), 0, 10);
    let good = sim.state();
    let reference = wiggle_run(sim.as_mut(), 10, 10);

    let absurd: &[(&str, Mutate<SimState>)] = &[
        ("a joint spinning at 1e12 rad/s", |s| {
            s.joint_velocities_rad_s[0] = 1e12
        }),
        ("a free body flying at 1e12 m/s", |s| {
            s.free_bodies[0].twist.linear_m_s = DVec3::new(1e12, 0.0, 0.0)
        }),
        ("a free body spinning at 1e12 rad/s", |s| {
            s.free_bodies[0].twist.angular_rad_s = DVec3::new(0.0, 1e12, 0.0)
        }),
    ];
    for (what, mutate) in absurd {
        let mut bad = good.clone();
        bad.engine_cache.clear();
        mutate(&mut bad);
        set_state_ok(sim.as_mut(), &bad, what);
        let err = run_until_error(sim.as_mut(), 20, what);
        assert!(
            matches!(err, SimError::Unstable { .. }),
            "{name}: {what} gave {err:?}, want Unstable"
        );
        // Recovery: after set_state the run is the one that followed `state()`, bit for bit.
        set_state_ok(sim.as_mut(), &good, "a good state after a blow-up");
        let again = wiggle_run(sim.as_mut(), 10, 10);
        if let Some((step, at)) = first_difference(&reference, &again) {
            panic!("{name}: after {what}, the restored run differs at step {step}, number {at}");
        }
    }

    // A servo far too stiff for its time step diverges (explicit spring, ω·dt ≫ 2).
    let scene = spinner_scene(Some(1e12));
    let mut sim = build(factory, &scene);
    let s0 = sim.state();
    let mut p = sim.dynamics();
    p.actuator_kp[0] = 1e12;
    sim.set_dynamics(&p).expect("a stiff servo is valid");
    sim.set_actuator_targets(&[1.0]).expect("target in range");
    let err = run_until_error(sim.as_mut(), 200, "a diverging servo");
    println!("{name}: diverging servo: {err}");
    assert!(
        matches!(err, SimError::Unstable { .. }),
        "{name}: a diverging servo gave {err:?}, want Unstable"
    );
    let nominal = DynamicsParams::nominal(&scene);
    sim.set_dynamics(&nominal).expect("nominal dynamics");
    set_state_ok(sim.as_mut(), &s0, "the start state after a blow-up");
    for _ in 0..5 {
        step_ok(sim.as_mut(), "stepping after recovery");
    }
    assert!(
        all_finite(&sim.state()),
        "{name}: non-finite after recovery"
    );
}

/// A simulator moves to another thread, steps there and comes back (the trait's `Send`).
pub fn simulators_are_send(factory: Factory) {
    let scene = mechanism_scene();
    let mut here = build(factory, &scene);
    let name = here.backend_name();
    let mut there = build(factory, &scene);
    let reference = wiggle_run(here.as_mut(), 0, 10);
    let (there_run, mut there) = std::thread::spawn(move || {
        let run = wiggle_run(there.as_mut(), 0, 10);
        (run, there)
    })
    .join()
    .expect("the stepping thread panicked");
    assert!(
        first_difference(&reference, &there_run).is_none(),
        "{name}: the same run on another thread differs"
    );
    step_ok(there.as_mut(), "stepping after coming back");
    // Many simulators on scoped threads at once.
    let mut sims: Vec<Box<dyn Simulator>> = (0..4).map(|_| build(factory, &scene)).collect();
    std::thread::scope(|scope| {
        for sim in &mut sims {
            scope.spawn(move || wiggle_run(sim.as_mut(), 0, 5));
        }
    });
}
