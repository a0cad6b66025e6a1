//! Constraints as MJCF writes them (issue 40), on both engines: fixed-tendon `range` limits
//! (the coupling of a Shadow-hand-style finger's distal joints, and a one-sided bound) and
//! `<equality>` joint couplings, `connect` loop closures and `weld`s. MuJoCo runs its own
//! soft rows; Rapier runs tendon limits and joint equalities as spring-dampers sized by the
//! row's effective mass, and `connect`/`weld` as impulse joints. The fixture
//! `assets/tests/fixtures/mjcf_tendon_finger.xml` is this project's own.

mod common;

use std::path::Path;

use common::{backends, build, joint_gap, max_of, record_sweep, SweepSample as Sample};
use inhand::assets::mjcf::import::{scene_from_mjcf, scene_from_mjcf_file, MjcfImportOptions};
use inhand::assets::mjcf::scene_to_mjcf;
use inhand::core::scene::{Equality, TendonTerm};
use inhand::core::{Scene, Simulator};

fn import(text: &str) -> Scene {
    scene_from_mjcf(text, &MjcfImportOptions::default(), None).unwrap_or_else(|e| panic!("{e}"))
}

fn finger() -> Scene {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/tests/fixtures/mjcf_tendon_finger.xml");
    scene_from_mjcf_file(&path, &MjcfImportOptions::default(), None).expect("finger")
}

/// The finger's band `0.00705·J0 − 0.00805·J1` over a sweep (joint order J2, J1, J0).
fn band(samples: &[Sample]) -> Vec<f64> {
    samples
        .iter()
        .map(|s| 0.00705 * s.q[2] - 0.00805 * s.q[1])
        .collect()
}

/// Runs the sweep, which must stay stable, on one backend.
fn sweep(backend: &str, scene: &Scene, seconds: f64) -> Vec<Sample> {
    record_sweep(build(backend, scene).as_mut(), seconds)
        .unwrap_or_else(|e| panic!("`{}` on {backend}: {e}", scene.name))
}

/// The passive distal joint follows the swept middle joint inside the tendon's band on both
/// engines; without the tendon it hangs wherever gravity and its limit put it.
#[test]
fn a_tendon_range_couples_the_distal_joint_on_both_engines() {
    let scene = finger();
    assert!(scene.couplings.is_empty(), "a range alone is no spring");
    let limit = &scene.tendon_limits[..];
    assert_eq!(limit.len(), 1);
    assert_eq!(limit[0].range, [-0.001, 0.001]);
    assert_eq!(
        limit[0].terms,
        [
            TendonTerm {
                joint: "J0".into(),
                coef: 0.00705
            },
            TendonTerm {
                joint: "J1".into(),
                coef: -0.00805
            }
        ]
    );
    let back = import(&scene_to_mjcf(&scene).expect("export"));
    assert_eq!(back.tendon_limits, scene.tendon_limits);

    let mut free = scene.clone();
    free.tendon_limits.clear();
    let mut runs = Vec::new();
    for backend in backends() {
        let samples = sweep(backend, &scene, 6.0);
        let past = max_of(
            &band(&samples)
                .iter()
                .map(|b| b.abs() - 0.001)
                .collect::<Vec<_>>(),
        );
        let swing = samples.iter().map(|s| s.q[2]).fold(0.0, f64::max);
        let loose = max_of(
            &band(&sweep(backend, &free, 6.0))
                .iter()
                .map(|b| b.abs() - 0.001)
                .collect::<Vec<_>>(),
        );
        println!(
            "{backend}: J0 swings to {swing:.3} rad; past the band by {past:.2e} \
             (without the tendon {loose:.2e})"
        );
        assert!(swing > 0.5, "{backend}: J0 does not follow ({swing})");
        assert!(past < 2e-4, "{backend}: {past}");
        assert!(
            loose > 20.0 * past.max(1e-5),
            "{backend}: {loose} vs {past}"
        );
        runs.push(samples);
    }
    if let [a, b] = &runs[..] {
        let gap = joint_gap(a, b, 1.0);
        println!("engines apart (after 1 s): {gap:?} rad");
        assert!(max_of(&gap) < 0.05, "{gap:?}");
    }
}

const PENDULUM: &str = r#"<mujoco model="bounded">
  <option timestep="0.002"/>
  <worldbody>
    <body name="arm" pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.02"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="0.5" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <tendon>
    <fixed name="stop" LIMIT><joint joint="hinge" coef="2"/></fixed>
  </tendon>
</mujoco>"#;

/// A one-sided bound: a horizontal arm falls under gravity until its tendon (`2·q`, range
/// −1 … 0.6) stops it at q = 0.3 rad, and rests there on both engines; `limited="false"` keeps
/// the range and sets no limit.
#[test]
fn a_tendon_range_is_a_one_sided_stop_on_both_engines() {
    let scene = import(&PENDULUM.replace("LIMIT", r#"range="-1 0.6""#));
    assert_eq!(scene.tendon_limits.len(), 1);
    let unlimited = import(&PENDULUM.replace("LIMIT", r#"range="-1 0.6" limited="false""#));
    assert!(unlimited.tendon_limits.is_empty());
    let reversed = scene_from_mjcf(
        &PENDULUM.replace("LIMIT", r#"range="0.6 -1""#),
        &MjcfImportOptions::default(),
        None,
    )
    .expect_err("lo > hi")
    .to_string();
    assert!(
        reversed.contains("range") && reversed.contains("line"),
        "{reversed}"
    );
    let mut rest = Vec::new();
    for backend in backends() {
        let mut sim = build(backend, &scene);
        let mut q = [0.0];
        let mut peak: f64 = 0.0;
        for _ in 0..(3.0 / scene.options.control_period_s()) as usize {
            sim.step().unwrap_or_else(|e| panic!("{backend}: {e}"));
            sim.joint_positions(&mut q);
            peak = peak.max(q[0]);
        }
        println!("{backend}: peak {peak:.4} rad, rests at {:.5} rad", q[0]);
        assert!((q[0] - 0.3).abs() < 0.01, "{backend}: {}", q[0]);
        assert!(peak < 0.4, "{backend}: {peak}");
        rest.push(q[0]);
    }
    if let [a, b] = rest[..] {
        assert!((a - b).abs() < 0.01, "{a} vs {b}");
    }
}

/// `<equality>`: a joint coupling (`q_b = −q_a`) holds while a servo sweeps `a`, and a
/// `connect` pins a pendulum's tip, on both engines; an inactive `weld` is skipped; they
/// survive an export and re-import; site-based forms are errors naming the line.
#[test]
fn joint_equalities_and_connects_hold_on_both_engines() {
    let text = r#"<mujoco model="mirror">
      <compiler angle="radian"/>
      <option timestep="0.002"/>
      <worldbody>
        <body name="a"><joint name="ja" type="hinge" axis="0 0 1"/>
          <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.02" mass="0.5"/></body>
        <body name="b" pos="0 0.5 0"><joint name="jb" type="hinge" axis="0 0 1"/>
          <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.02" mass="0.5"/></body>
        <body name="c" pos="0 -0.5 0"><joint name="jc" type="hinge" axis="0 1 0"/>
          <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.02" mass="0.3"/>
          <body name="d" pos="0.2 0 0"><joint name="jd" type="hinge" axis="0 1 0"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.02" mass="0.3"/></body></body>
      </worldbody>
      <equality>
        <joint name="mirror" joint1="jb" joint2="ja" polycoef="0 -1 0 0 0"/>
        <connect name="pin" body1="d" anchor="0 0 -0.2"/>
        <weld name="glue" body1="c" body2="a" active="false"/>
      </equality>
      <actuator><position joint="ja" kp="5" kv="0.3" ctrlrange="-1 1" ctrllimited="true"/></actuator>
    </mujoco>"#;
    let scene = import(text);
    assert_eq!(scene.equalities.len(), 2, "the inactive weld is skipped");
    assert!(matches!(&scene.equalities[0],
        Equality::Joint { joint1, joint2: Some(j2), polycoef, .. }
            if joint1 == "jb" && j2 == "ja" && polycoef[1] == -1.0));
    let back = import(&scene_to_mjcf(&scene).expect("export"));
    assert_eq!(back.equalities, scene.equalities);
    let d = scene.body_id("d").expect("d");
    // The connected point: the end of `d`'s capsule.
    let tip = |sim: &dyn Simulator| {
        sim.body_pose(d)
            .transform_point(inhand::core::glam::DVec3::new(0.0, 0.0, -0.2))
    };
    let mut runs = Vec::new();
    let mut results = Vec::new();
    for backend in backends() {
        let mut sim = build(backend, &scene);
        let start = tip(sim.as_ref());
        let samples = record_sweep(sim.as_mut(), 4.0).expect("stable");
        let worst = samples
            .iter()
            .map(|s| (s.q[1] + s.q[0]).abs())
            .fold(0.0, f64::max);
        let swing = samples.iter().map(|s| s.q[0].abs()).fold(0.0, f64::max);
        let drift = (tip(sim.as_ref()) - start).length();
        println!(
            "{backend}: ja swings to {swing:.3} rad, |jb + ja| <= {worst:.2e} rad; \
             the pinned tip {:.2} mm from its anchor after 4 s",
            drift * 1e3
        );
        results.push((backend, swing, worst, drift));
        runs.push(samples);
    }
    for (backend, swing, worst, drift) in results {
        assert!(
            swing > 0.3 && worst < 0.02 * swing,
            "{backend}: {swing} {worst}"
        );
        assert!(drift < 2e-3, "{backend}: tip moved {drift} m");
    }
    if let [a, b] = &runs[..] {
        let gap = joint_gap(a, b, 0.5);
        println!("engines apart (after 0.5 s): {gap:?} rad");
        assert!(max_of(&gap) < 0.02, "{gap:?}");
    }
    let mut unpinned = scene.clone();
    unpinned.equalities.retain(|e| e.kind() != "connect");
    for backend in backends() {
        let mut sim = build(backend, &unpinned);
        let start = tip(sim.as_ref());
        record_sweep(sim.as_mut(), 1.0).expect("stable");
        let end = tip(sim.as_ref());
        assert!(
            (end - start).length() > 0.05,
            "{backend}: unpinned tip stays"
        );
    }
    let site = text.replace(
        r#"<connect name="pin" body1="d" anchor="0 0 -0.2"/>"#,
        r#"<connect site1="s" site2="t"/>"#,
    );
    let err = scene_from_mjcf(&site, &MjcfImportOptions::default(), None)
        .expect_err("site-based")
        .to_string();
    assert!(err.contains("site1") && err.contains("line"), "{err}");
}

/// A `weld` holds a free box to a swept arm (their relative pose at rest), and another to the
/// world against gravity, on both engines. MuJoCo's weld is soft about its `anchor` (in body2's
/// frame), so each anchor sits at the welded body, as models write it.
#[test]
fn welds_hold_bodies_at_their_rest_pose_on_both_engines() {
    let text = r#"<mujoco model="welded">
      <compiler angle="radian"/>
      <option timestep="0.002"/>
      <worldbody>
        <body name="arm" pos="0 0 1"><joint name="swing" type="hinge" axis="0 0 1" range="-1 1"/>
          <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="0.5" contype="0" conaffinity="0"/></body>
        <body name="box" pos="0.35 0 1"><freejoint/>
          <geom type="box" size="0.03 0.03 0.03" mass="0.2" contype="0" conaffinity="0"/></body>
        <body name="hung" pos="0 1 1"><freejoint/>
          <geom type="sphere" size="0.05" mass="1" contype="0" conaffinity="0"/></body>
      </worldbody>
      <equality>
        <weld name="carry" body1="box" body2="arm" anchor="0.35 0 0"/>
        <weld name="hang" body1="hung" anchor="0 1 1"/>
      </equality>
      <actuator><position joint="swing" kp="20" kv="1" ctrlrange="-1 1"/></actuator>
    </mujoco>"#;
    let scene = import(text);
    let (arm, boxed, hung) = (
        scene.body_id("arm").expect("arm"),
        scene.body_id("box").expect("box"),
        scene.body_id("hung").expect("hung"),
    );
    let mut results = Vec::new();
    for backend in backends() {
        let mut sim = build(backend, &scene);
        let relative =
            |sim: &dyn Simulator| sim.body_pose(arm).inverse().compose(&sim.body_pose(boxed));
        let at_rest = relative(sim.as_ref());
        let hung_at = sim.body_pose(hung).position_m;
        let samples = record_sweep(sim.as_mut(), 3.0).expect("stable");
        let swing = samples.iter().map(|s| s.q[0].abs()).fold(0.0, f64::max);
        let moved = relative(sim.as_ref());
        let slip = (moved.position_m - at_rest.position_m).length();
        let sag = (sim.body_pose(hung).position_m - hung_at).length();
        println!(
            "{backend}: arm swings to {swing:.3} rad, the box slips {:.2} mm on it, the hung \
             ball sags {:.2} mm",
            slip * 1e3,
            sag * 1e3
        );
        results.push((backend, swing, slip, sag));
    }
    for (backend, swing, slip, sag) in results {
        assert!(swing > 0.3, "{backend}: {swing}");
        assert!(slip < 3e-3 && sag < 3e-3, "{backend}: {slip} {sag}");
    }
}

const TENDON_SERVO: &str = r#"<mujoco model="tendon_servo">
  <compiler angle="radian"/>
  <option timestep="0.002"/>
  <default>
    <joint type="hinge" axis="0 1 0" damping="0.02" armature="0.0002" range="0 1.571"/>
    <geom type="capsule" contype="0" conaffinity="0" density="1100"/>
  </default>
  <worldbody>
    <body name="proximal" pos="0 0 0.5">
      <joint name="J3"/>
      <geom fromto="0 0 0 0.045 0 0" size="0.01"/>
      <body name="middle" pos="0.045 0 0">
        <joint name="J2"/>
        <geom fromto="0 0 0 0.025 0 0" size="0.009"/>
        <body name="distal" pos="0.025 0 0">
          <joint name="J1"/>
          <geom fromto="0 0 0 0.026 0 0" size="0.008"/>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="J0"><joint joint="J1"/><joint joint="J2"/></fixed>
  </tendon>
  <actuator>
    <position name="A_J3" joint="J3" kp="1" kv="0.02" ctrlrange="0 1.571"/>
    <position name="A_J0" tendon="J0" kp="0.5" kv="0.01" ctrlrange="0 3.1"/>
  </actuator>
</mujoco>"#;

/// A servo on a fixed tendon (`<position tendon>`, how the public Shadow hand models drive each
/// finger's two distal joints as one): on both engines the tendon's length `J1 + J2` follows
/// the sweep's targets, and the engines agree; it survives an export; a motor on a tendon, an
/// unknown tendon and a tendon servo without a target range are errors naming the line.
#[test]
fn a_servo_on_a_fixed_tendon_drives_its_length_on_both_engines() {
    let scene = import(TENDON_SERVO);
    let servo = &scene.actuators[1];
    assert_eq!(servo.joint, "J1");
    assert_eq!(servo.tendon.len(), 2);
    assert_eq!(servo.target_range_rad, [0.0, 3.1]);
    let back = import(&scene_to_mjcf(&scene).expect("export"));
    assert_eq!(back.actuators[1].tendon, servo.tendon);
    let mut runs = Vec::new();
    let mut results = Vec::new();
    for backend in backends() {
        let mut sim = build(backend, &scene);
        let layout = sim.layout().clone();
        let period_s = scene.options.control_period_s();
        let mut q = vec![0.0; 3];
        let mut worst: f64 = 0.0;
        let mut samples = Vec::new();
        for step in 0..(4.0 / period_s).round() as usize {
            let time_s = step as f64 * period_s;
            let targets = inhand::core::trajectory::open_close_targets(&layout, time_s, 2.0, 0.6);
            sim.set_actuator_targets(&targets).expect("targets");
            sim.step().unwrap_or_else(|e| panic!("{backend}: {e}"));
            sim.joint_positions(&mut q);
            // Joint order J3, J2, J1; the tendon is J1 + J2.
            if time_s > 0.5 && (time_s % 1.0) > 0.75 {
                worst = worst.max((q[1] + q[2] - targets[1]).abs());
            }
            samples.push(q.clone());
        }
        let swing = samples.iter().map(|q| q[1] + q[2]).fold(0.0, f64::max);
        println!("{backend}: the tendon swings to {swing:.3} rad, settles within {worst:.3} rad of its target");
        results.push((backend, swing, worst));
        runs.push(samples);
    }
    for (backend, swing, worst) in results {
        assert!(swing > 1.0 && worst < 0.1, "{backend}: {swing} {worst}");
    }
    if let [a, b] = &runs[..] {
        let gap = a
            .iter()
            .zip(b)
            .map(|(x, y)| (x[1] + x[2] - y[1] - y[2]).abs())
            .fold(0.0, f64::max);
        println!("engines apart on the tendon: {gap:.2e} rad");
        assert!(gap < 0.02, "{gap}");
    }
    for (from, to, want) in [
        (
            r#"<position name="A_J0" tendon="J0" kp="0.5""#,
            r#"<motor name="A_J0" tendon="J0""#,
            "motor",
        ),
        (r#"tendon="J0" kp"#, r#"tendon="nowhere" kp"#, "nowhere"),
        (r#" ctrlrange="0 3.1""#, "", "ctrlrange"),
    ] {
        let text = TENDON_SERVO.replace(from, to);
        let err = scene_from_mjcf(&text, &MjcfImportOptions::default(), None)
            .expect_err(want)
            .to_string();
        assert!(err.contains(want) && err.contains("line"), "{want}: {err}");
    }
}
