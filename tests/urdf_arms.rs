//! Ordinary robots on both engines (issue 12): a 7-DoF arm (4 to 0.5 kg links, 87/12 N·m
//! effort limits), a 12-joint quadruped with a fixed or a floating base, and a finger with a
//! 0.01 kg distal link, all in `assets/tests/fixtures/`, imported as `inhand compare --urdf`
//! imports them (servo gains derived from each joint's inertia, see
//! `inhand::assets::urdf::gains`), or with the gains file `arm7_gains.json`.
//!
//! What diverged, and why: the Rapier backend applied a servo's `−kd·q̇` as an explicit force.
//! Explicit damping is unstable once `kd·dt/I > 2`; an arm's gains (kd = 40 N·m·s/rad on a
//! shoulder that turns the upright arm, I = 0.027 kg·m², dt = 1/120 s: 12.6) blow up in the
//! first control step, and a finger's (kd = 0.01 on 2.2e-6 kg·m²: 38) within a second, while
//! MuJoCo, whose `implicitfast` integrator takes `kv` implicitly, runs them. The backend now
//! does the same ([`RapierTuning::implicit_servo_damping`], on by default; off reproduces the
//! old divergence below).
//!
//! Tolerances, stated once, for motion without contact (every fixture is checked contact-free
//! over the sweep):
//! - [`ARM_JOINT_TOLERANCE_RAD`] and [`ARM_TIP_TOLERANCE_M`]: arm joints and flange point
//!   between engines over the sweep's second period (2–4 s). Its first period starts with a
//!   jump of every target that saturates every servo: which step a servo leaves saturation
//!   (and its damping comes back) decides the path, and the engines part by up to 0.3 rad
//!   there before the servos bring them back together;
//! - [`QUADRUPED_JOINT_TOLERANCE_RAD`]: quadruped joints over the whole sweep, fixed or
//!   floating base; [`FLOATING_BASE_TOLERANCE`]: the floating trunk's orientation (rad) and
//!   position (m) after 4 s of falling (78 m) while the legs sweep;
//! - [`FINGER_TOLERANCE_RAD`]: the light finger's joints over the whole sweep.
//!
//! Measured (release, this machine): arm after the start-up jump ≤ 5.5 mrad, flange ≤ 3.2 mm
//! (whole run 0.32 rad, 0.38 m); quadruped fixed ≤ 3.6 mrad, floating ≤ 2.3 mrad, trunk
//! 0.048 rad and 58 mm apart after its 78.7 m fall (with the legs held still the engines fall
//! alike to 0.2 mm: sweeping legs move the centre of mass by O(dt) per step in either
//! integrator); finger ≤ 7e-6 rad, derived gains or the given ones that diverge on the
//! explicit damper.

mod cli_support;
mod common;

use std::path::{Path, PathBuf};

use common::{backends, build, joint_gap, max_of, record_sweep, SweepSample as Sample};
use inhand::assets::urdf::{
    load_mesh_hulls, read_gains_file, scene_from_urdf_file, ServoGains, UrdfImportOptions,
};
use inhand::core::conformance::state_difference;
use inhand::core::glam::DVec3;
use inhand::core::math::rotation_distance_rad;
use inhand::core::trajectory::open_close_targets;
use inhand::core::{Scene, SimError, Simulator};

const ARM_JOINT_TOLERANCE_RAD: f64 = 0.02;
const ARM_TIP_TOLERANCE_M: f64 = 0.01;
const QUADRUPED_JOINT_TOLERANCE_RAD: f64 = 0.01;
/// Orientation (rad) and position (m) of the floating trunk.
const FLOATING_BASE_TOLERANCE: (f64, f64) = (0.15, 0.2);
const FINGER_TOLERANCE_RAD: f64 = 1e-3;
/// How far outside its range a hinge may be seen during the sweep (it starts with a jump).
const RANGE_MARGIN_RAD: f64 = 0.1;
/// The point on the arm's flange face, in the last link's frame, m.
const FLANGE_POINT_M: DVec3 = DVec3::new(0.0, 0.0, 0.08);

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/tests/fixtures")
}

fn import_with(file: &str, options: UrdfImportOptions) -> Scene {
    scene_from_urdf_file(&fixtures().join(file), &options, Some(&load_mesh_hulls))
        .unwrap_or_else(|e| panic!("{file}: {e}"))
}

/// A fixture imported the way `inhand compare --urdf` imports it.
fn import(file: &str) -> Scene {
    import_with(file, UrdfImportOptions::default())
}

fn floating_quadruped() -> Scene {
    import_with(
        "quadruped12.urdf",
        UrdfImportOptions {
            floating_base: true,
            ..UrdfImportOptions::default()
        },
    )
}

/// The light finger without armature, under gains of the kind an arm or hand config brings.
fn light_finger_with_given_gains() -> Scene {
    let gains = ServoGains {
        kp: Some(0.5),
        kd: Some(0.01),
    };
    import_with(
        "light_finger.urdf",
        UrdfImportOptions {
            armature_kg_m2: 0.0,
            joint_gains: [("proximal".into(), gains), ("distal".into(), gains)].into(),
            ..UrdfImportOptions::default()
        },
    )
}

/// 4 s of `compare`'s sweep; the first error ends the run.
fn sweep(sim: &mut dyn Simulator) -> Result<Vec<Sample>, SimError> {
    record_sweep(sim, 4.0)
}

/// The sweep on every engine: stable, contact-free, every joint in range (plus
/// [`RANGE_MARGIN_RAD`]), every fixed-base body near home.
fn sweep_everywhere(scene: &Scene) -> Vec<(&'static str, Vec<Sample>)> {
    let layout = inhand::core::ModelLayout::new(scene);
    backends()
        .into_iter()
        .map(|backend| {
            let mut sim = build(backend, scene);
            let samples = sweep(sim.as_mut())
                .unwrap_or_else(|e| panic!("`{}` on {backend}: {e}", scene.name));
            for s in &samples {
                assert_eq!(
                    s.touching, 0,
                    "`{}` on {backend}: contact at t = {:.3} s",
                    scene.name, s.time_s
                );
                for (j, (&q, &[lo, hi])) in s.q.iter().zip(&layout.joint_ranges_rad).enumerate() {
                    assert!(
                        q.is_finite() && q > lo - RANGE_MARGIN_RAD && q < hi + RANGE_MARGIN_RAD,
                        "`{}` on {backend}: `{}` at {q} outside [{lo}, {hi}] at t = {:.3} s",
                        scene.name,
                        layout.joint_names[j],
                        s.time_s
                    );
                }
                if layout.free_bodies.is_empty() {
                    for p in &s.poses {
                        assert!(
                            p.position_m.length() < 2.0,
                            "`{}` on {backend}: {p:?}",
                            scene.name
                        );
                    }
                }
            }
            (backend, samples)
        })
        .collect()
}

#[test]
fn arm_runs_the_sweep_and_the_engines_agree_after_the_start_up_jump() {
    let scene = import("arm7.urdf");
    assert_eq!(scene.actuators.len(), 7);
    let runs = sweep_everywhere(&scene);
    let [(_, a), (_, b)] = &runs[..] else {
        println!("one engine: stability checked, agreement needs both");
        return;
    };
    let tip = scene.bodies.len() - 1;
    let tip_gap = |from_s: f64| {
        a.iter()
            .zip(b)
            .filter(|(x, _)| x.time_s > from_s)
            .map(|(x, y)| {
                (x.poses[tip].transform_point(FLANGE_POINT_M)
                    - y.poses[tip].transform_point(FLANGE_POINT_M))
                .length()
            })
            .fold(0.0, f64::max)
    };
    let (late, whole) = (joint_gap(a, b, 2.0), joint_gap(a, b, 0.0));
    println!(
        "arm7 rapier vs mujoco, 2-4 s: joints max {:.4} rad {late:.4?}, flange {:.2} mm; \
         whole run: joints max {:.3} rad, flange {:.0} mm",
        max_of(&late),
        tip_gap(2.0) * 1e3,
        max_of(&whole),
        tip_gap(0.0) * 1e3
    );
    assert!(max_of(&late) < ARM_JOINT_TOLERANCE_RAD, "{late:?}");
    assert!(tip_gap(2.0) < ARM_TIP_TOLERANCE_M, "{}", tip_gap(2.0));
}

#[test]
fn quadruped_runs_the_sweep_with_a_fixed_or_a_floating_base() {
    for (what, scene) in [
        ("fixed", import("quadruped12.urdf")),
        ("floating", floating_quadruped()),
    ] {
        assert_eq!(scene.actuators.len(), 12);
        let runs = sweep_everywhere(&scene);
        let [(_, a), (_, b)] = &runs[..] else {
            continue;
        };
        let gap = joint_gap(a, b, 0.0);
        let (pa, pb) = (&a.last().unwrap().poses[0], &b.last().unwrap().poses[0]);
        let (turn, shift) = (
            rotation_distance_rad(pa.rotation, pb.rotation),
            (pa.position_m - pb.position_m).length(),
        );
        println!(
            "quadruped12 ({what} base): joints max {:.4} rad; trunk after 4 s at z = {:.2} / \
             {:.2} m, apart {shift:.3} m and {turn:.3} rad",
            max_of(&gap),
            pa.position_m.z,
            pb.position_m.z
        );
        let com = |poses: &[inhand::core::math::Pose]| {
            let m: f64 = scene.bodies.iter().map(|b| b.inertial.mass_kg).sum();
            scene
                .bodies
                .iter()
                .zip(poses)
                .map(|(b, p)| p.transform_point(b.inertial.com_m) * b.inertial.mass_kg)
                .sum::<DVec3>()
                / m
        };
        println!(
            "  centre of mass z {:.4} / {:.4} m",
            com(&a.last().unwrap().poses).z,
            com(&b.last().unwrap().poses).z
        );
        assert!(
            max_of(&gap) < QUADRUPED_JOINT_TOLERANCE_RAD,
            "{what}: {gap:?}"
        );
        if what == "floating" {
            // It falls freely (no ground): ½·g·t² = 78.5 m, less the Euler offset.
            assert!((pa.position_m.z + 78.5).abs() < 0.5, "{pa:?}");
            assert!(turn < FLOATING_BASE_TOLERANCE.0 && shift < FLOATING_BASE_TOLERANCE.1);
        }
    }
}

/// A floating base is part of the state: restored cold from a mid-sweep state, the run goes on
/// as it did (bit for bit on Rapier from a warm snapshot; to f32 round-off cold).
#[test]
fn a_floating_base_round_trips_through_the_state() {
    let scene = floating_quadruped();
    for backend in backends() {
        let mut sim = build(backend, &scene);
        let layout = sim.layout().clone();
        assert_eq!(layout.free_bodies, [0]);
        let period_s = scene.options.control_period_s();
        let targets = |step: usize| open_close_targets(&layout, step as f64 * period_s, 2.0, 0.6);
        for step in 0..30 {
            sim.set_actuator_targets(&targets(step)).unwrap();
            sim.step().unwrap();
        }
        let state = sim.state();
        assert!(state.free_bodies[0].twist.linear_m_s.z < -4.0, "{state:?}");
        let mut warm = build(backend, &scene);
        warm.set_state(&state).unwrap();
        assert_eq!(
            state_difference(&warm.state(), &state),
            None,
            "{backend}: warm"
        );
        let mut cold_state = state.clone();
        cold_state.engine_cache.clear();
        let mut cold = build(backend, &scene);
        cold.set_state(&cold_state).unwrap();
        let mut read_back = cold.state();
        read_back.engine_cache.clear();
        // As the conformance suite's cold restores: twists to 1e-12 relative, the rest exact.
        for (r, c) in read_back
            .free_bodies
            .iter_mut()
            .zip(&cold_state.free_bodies)
        {
            let close = |a: DVec3, b: DVec3| (a - b).length() <= 1e-12 * b.length().max(1e-300);
            assert!(
                close(r.twist.linear_m_s, c.twist.linear_m_s),
                "{backend}: {r:?}"
            );
            assert!(
                close(r.twist.angular_rad_s, c.twist.angular_rad_s),
                "{backend}: {r:?}"
            );
            r.twist = c.twist;
        }
        assert_eq!(
            state_difference(&read_back, &cold_state),
            None,
            "{backend}: cold"
        );
        for step in 30..60 {
            for s in [&mut sim, &mut warm, &mut cold] {
                s.set_actuator_targets(&targets(step)).unwrap();
                s.step().unwrap();
            }
        }
        let (a, w, c) = (sim.state(), warm.state(), cold.state());
        assert_eq!(state_difference(&w, &a), None, "{backend}: warm replay");
        let apart = a.free_bodies[0].pose.position_m - c.free_bodies[0].pose.position_m;
        let joints = a
            .joint_positions_rad
            .iter()
            .zip(&c.joint_positions_rad)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        println!(
            "{backend}: cold replay of 0.5 s: trunk {:.2e} m, joints {joints:.2e} rad",
            apart.length()
        );
        assert!(
            apart.length() < 1e-3 && joints < 1e-2,
            "{backend}: cold replay"
        );
    }
}

#[test]
fn light_finger_runs_the_sweep_and_the_engines_agree() {
    for scene in [import("light_finger.urdf"), light_finger_with_given_gains()] {
        let runs = sweep_everywhere(&scene);
        if let [(_, a), (_, b)] = &runs[..] {
            let gap = joint_gap(a, b, 0.0);
            let gains: Vec<(f64, f64)> = scene
                .actuators
                .iter()
                .map(|a| (a.kp_nm_per_rad, a.kd_nm_s_per_rad))
                .collect();
            println!(
                "light_finger, gains (kp, kd) {gains:.4?}: joints max {:.2e} rad",
                max_of(&gap)
            );
            assert!(max_of(&gap) < FINGER_TOLERANCE_RAD, "{gap:?}");
        }
    }
}

/// The cause of issue 12, kept reproducible: the same scenes with the servo damping applied
/// explicitly (the Rapier backend's old way) diverge, with it implicit they run.
#[cfg(feature = "rapier")]
#[test]
fn explicit_servo_damping_diverges_where_implicit_runs() {
    use inhand::rapier::{RapierSimulator, RapierTuning};
    let explicit = RapierTuning {
        implicit_servo_damping: false,
        ..RapierTuning::default()
    };
    // The arm under the gains file and the light finger, their effort limits lifted (as a URDF
    // without `effort` read by an importer that leaves it unlimited): with limits the explicit
    // servos only chatter, bang-bang between the limits, and whether that chaos crosses the
    // divergence checks within the sweep depends on round-off.
    let unlimited = |mut scene: Scene| {
        for a in &mut scene.actuators {
            a.force_limit_nm = 1e6;
        }
        scene
    };
    let arm = unlimited(import_with(
        "arm7.urdf",
        UrdfImportOptions {
            joint_gains: read_gains_file(&fixtures().join("arm7_gains.json")).unwrap(),
            ..UrdfImportOptions::default()
        },
    ));
    let finger = unlimited(light_finger_with_given_gains());
    for (scene, within_s) in [(arm, 0.1), (finger, 0.1)] {
        let mut old = RapierSimulator::with_tuning(&scene, &explicit).unwrap();
        match sweep(&mut old) {
            Err(SimError::Unstable { time_s, reason }) => {
                println!(
                    "`{}`, explicit servo damping: unstable at {time_s:.4} s: {reason}",
                    scene.name
                );
                assert!(time_s <= within_s, "{time_s}");
            }
            other => panic!(
                "`{}`: the explicit damper should diverge, got {:?}",
                scene.name,
                other.map(|_| ())
            ),
        }
        for backend in backends() {
            let mut sim = build(backend, &scene);
            if let Err(e) = sweep(sim.as_mut()) {
                panic!("`{}` on {backend}: {e}", scene.name);
            }
        }
    }
}

/// The gains file through the CLI: `compare --urdf … --gains FILE` uses it (and prints the
/// gains), a file naming a joint the robot does not have is refused by name.
#[test]
fn compare_cli_takes_a_gains_file() {
    if backends().len() < 2 {
        println!("compare needs both engines; skipped in this build");
        return;
    }
    let dir = cli_support::scratch("urdf-arms");
    let arm = fixtures().join("arm7.urdf");
    let gains = fixtures().join("arm7_gains.json");
    let (arm, gains) = (arm.to_str().unwrap(), gains.to_str().unwrap());
    let out = cli_support::ok(
        &dir,
        &["compare", "--urdf", arm, "--gains", gains, "--seconds", "1"],
    );
    let pan = out
        .lines()
        .find(|l| l.starts_with("shoulder_pan"))
        .unwrap_or_default();
    assert!(pan.contains("800.0000") && pan.contains("40.0000"), "{out}");
    let bad = dir.join("bad_gains.json");
    std::fs::write(&bad, r#"{"elbow": {"kp": 10}, "gripper": {"kp": 1}}"#).unwrap();
    let err = cli_support::fails(
        &dir,
        &[
            "compare",
            "--urdf",
            arm,
            "--gains",
            bad.to_str().unwrap(),
            "--seconds",
            "1",
        ],
    );
    assert!(
        err.contains("`gripper`") && err.contains("shoulder_pan"),
        "{err}"
    );
    std::fs::write(&bad, r#"{"elbow": {"kp": -1}}"#).unwrap();
    let err = cli_support::fails(
        &dir,
        &["compare", "--urdf", arm, "--gains", bad.to_str().unwrap()],
    );
    assert!(err.contains("elbow") && err.contains("kp = -1"), "{err}");
    let err = cli_support::fails(&dir, &["compare", "--gains", gains]);
    assert!(err.contains("--gains only applies to --urdf"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
