//! Long-horizon stability: every built-in scene (those `inhand compare --scene` offers) held at
//! rest for a minute of simulated time on every compiled engine, plus the `compare` sweep that
//! once failed on Rapier at t = 45.7 s.
//!
//! A resting scene must stay stable for as long as a user simulates it. Each control step
//! checks that every body's pose and twist are finite, that the hand stays where it is mounted
//! and that the object either settles near its start (palm up, on the table) or, with nothing
//! under it, falls as ½gt² says — however far it has fallen.
//!
//! Wall time (release, 2 cores, measured): about 1–3 s per scene on Rapier, well under 1 s on
//! MuJoCo; the whole file runs in ~10 s, so the full horizon runs in CI.

mod common;

use std::time::Instant;

use common::*;
use inhand::assets::mjcf::scene_to_mjcf;
use inhand::assets::scenes::OBJECT_BODY;
use inhand::core::glam::DVec3;
use inhand::core::trajectory::{hold_targets, open_close_targets};
use inhand::core::{Scene, Simulator};
use inhand::scenes::BuiltinScene;

/// Simulated time of the rest runs, s: past the 45.7 s at which Rapier used to fail.
const HORIZON_S: f64 = 60.0;
/// The hand is mounted at the origin: no link of it is ever this far away.
const HAND_REACH_M: f64 = 1.0;

/// The built-in scenes by their CLI names (`builtin_scenes_are_the_clis` checks that the
/// library's names are the ones the CLI accepts, and that the CLI exports the same scenes).
fn builtin_scenes() -> Vec<(&'static str, Scene)> {
    BuiltinScene::ALL
        .iter()
        .map(|(name, scene)| (*name, scene.scene()))
        .collect()
}

fn scene(name: &str) -> Scene {
    builtin_scenes()
        .into_iter()
        .find(|(n, _)| *n == name)
        .unwrap_or_else(|| panic!("no built-in scene `{name}`"))
        .1
}

/// What the object does when the hand holds still.
#[derive(Clone, Copy)]
enum Object {
    /// It comes to rest on the palm or the table, within `radius_m` of where it started.
    Settles { radius_m: f64 },
    /// Nothing is under it: it falls freely for the whole run.
    FreeFalls,
    /// There is none.
    Absent,
}

fn assert_finite(sim: &dyn Simulator, what: &str) {
    let layout = sim.layout();
    for (b, name) in layout.body_names.iter().enumerate() {
        let pose = sim.body_pose(b);
        let twist = sim.body_twist(b);
        let finite = pose.position_m.is_finite()
            && pose.rotation.is_finite()
            && twist.linear_m_s.is_finite()
            && twist.angular_rad_s.is_finite();
        assert!(
            finite,
            "{what}: body `{name}` is not finite: {pose:?} {twist:?}"
        );
        if name != OBJECT_BODY {
            assert!(
                pose.position_m.length() < HAND_REACH_M,
                "{what}: hand body `{name}` left its mount: {:?}",
                pose.position_m
            );
        }
    }
    let mut q = vec![0.0; layout.num_joints()];
    sim.joint_positions(&mut q);
    assert!(q.iter().all(|x| x.is_finite()), "{what}: joints {q:?}");
}

/// Holds the hand at its initial joint positions for `seconds` and checks every control step.
fn hold_still(backend: &str, name: &str, seconds: f64, object: Object) {
    let start = Instant::now();
    let scene = scene(name);
    let mut sim = build(backend, &scene);
    let layout = sim.layout().clone();
    let what = format!("`{name}` on {backend}");
    let mut q = vec![0.0; layout.num_joints()];
    sim.joint_positions(&mut q);
    let targets = hold_targets(&layout, &q);
    let object_body = layout.body(OBJECT_BODY).ok();
    let p0 = object_body.map(|b| sim.body_pose(b).position_m);
    let g = sim.gravity().z;
    let period_s = scene.options.control_period_s();
    let steps = (seconds / period_s).round() as usize;
    let mut max_drift_m = 0.0f64;
    for _ in 0..steps {
        sim.set_actuator_targets(&targets).expect("targets");
        if let Err(e) = sim.step() {
            panic!("{what}: step at t = {:.3} s failed: {e}", sim.time_s());
        }
        assert_finite(sim.as_ref(), &what);
        let (Some(b), Some(p0)) = (object_body, p0) else {
            continue;
        };
        let p = sim.body_pose(b).position_m;
        let t = sim.time_s();
        match object {
            Object::Settles { radius_m } => {
                max_drift_m = max_drift_m.max((p - p0).length());
                assert!(
                    (p - p0).length() < radius_m,
                    "{what}: the object left its rest place at t = {t:.2} s: {p:?} (start {p0:?})"
                );
            }
            Object::FreeFalls => {
                // Semi-implicit Euler is ½·g·dt·t off ½gt²; f32 adds ~1e-4 relative at 10 km.
                let drop = 0.5 * g * t * t;
                let tolerance = 0.5 * g.abs() * scene.options.timestep_s * t + 1e-3 * drop.abs();
                let expected = p0 + DVec3::new(0.0, 0.0, drop);
                assert!(
                    (p - expected).length() < tolerance + 0.01,
                    "{what}: free fall off at t = {t:.2} s: {p:?}, expected {expected:?}"
                );
            }
            Object::Absent => unreachable!("no object body"),
        }
    }
    if let Some(b) = object_body {
        let v = sim.body_twist(b).linear_m_s;
        let t = sim.time_s();
        match object {
            Object::Settles { .. } => assert!(
                v.length() < 0.05,
                "{what}: the object is still moving after {t:.0} s: {v:?}"
            ),
            Object::FreeFalls => {
                // Rapier used to clamp every body to 400 m/s (reached after ~41 s of fall).
                let expected = g * t;
                assert!(
                    (v.z - expected).abs() < 1e-3 * expected.abs() + 1e-2,
                    "{what}: falling at {v:?} after {t:.0} s, expected {expected:.2} m/s"
                );
            }
            Object::Absent => {}
        }
        println!(
            "{what}: {seconds:.0} s simulated in {:.2} s, object at {:?} (max drift {:.1} mm), speed {:.3e} m/s",
            start.elapsed().as_secs_f64(),
            sim.body_pose(b).position_m,
            max_drift_m * 1e3,
            v.length()
        );
    } else {
        println!(
            "{what}: {seconds:.0} s simulated in {:.2} s",
            start.elapsed().as_secs_f64()
        );
    }
}

#[test]
fn up_holds_the_cube_for_a_minute() {
    for backend in backends() {
        hold_still(backend, "up", HORIZON_S, Object::Settles { radius_m: 0.15 });
    }
}

#[test]
fn down_table_keeps_the_cube_on_the_table_for_a_minute() {
    for backend in backends() {
        hold_still(
            backend,
            "down-table",
            HORIZON_S,
            Object::Settles { radius_m: 0.1 },
        );
    }
}

#[test]
fn down_air_cube_free_falls_for_a_minute() {
    for backend in backends() {
        hold_still(backend, "down-air", HORIZON_S, Object::FreeFalls);
    }
}

#[test]
fn hand_alone_holds_still_for_a_minute() {
    for backend in backends() {
        hold_still(backend, "hand", HORIZON_S, Object::Absent);
    }
}

/// The run of the issue: `inhand compare --seconds 50` (scene `up`, sweep period 2 s, closure
/// 0.6). The sweep flings the cube off the palm within half a second and it falls ~12 km;
/// Rapier reported it "not finite" at t = 45.7 s. Both engines must finish, and agree on the
/// fall.
#[test]
fn compare_sweep_on_up_runs_50_s() {
    let start = Instant::now();
    let scene = scene("up");
    let mut sims: Vec<_> = backends().into_iter().map(|b| build(b, &scene)).collect();
    let layout = sims[0].layout().clone();
    let object = layout.body(OBJECT_BODY).expect("object");
    let period_s = scene.options.control_period_s();
    let steps = (50.0 / period_s).round() as usize;
    for step in 0..steps {
        let targets = open_close_targets(&layout, step as f64 * period_s, 2.0, 0.6);
        for sim in sims.iter_mut() {
            sim.set_actuator_targets(&targets).expect("targets");
            if let Err(e) = sim.step() {
                panic!(
                    "{} failed at t = {:.3} s: {e}",
                    sim.backend_name(),
                    sim.time_s()
                );
            }
            assert_finite(sim.as_ref(), sim.backend_name());
        }
    }
    let g = scene.options.gravity_m_s2.z;
    for sim in &sims {
        let v = sim.body_twist(object).linear_m_s;
        let p = sim.body_pose(object).position_m;
        println!(
            "{}: object at {p:?}, velocity {v:?} after 50 s",
            sim.backend_name()
        );
        // It left the hand before t = 1 s and has fallen freely since.
        let since_release = v.z / g;
        assert!(
            (49.0..50.0).contains(&since_release),
            "{}: vertical speed {:.2} m/s is not free fall since t < 1 s",
            sim.backend_name(),
            v.z
        );
    }
    println!(
        "compare sweep, {} engines × 50 s: {:.2} s",
        sims.len(),
        start.elapsed().as_secs_f64()
    );
}

/// The scenes above are the CLI's: same names (parsed from the CLI's own error message) and
/// the same MJCF export.
#[test]
fn builtin_scenes_are_the_clis() {
    let bin = env!("CARGO_BIN_EXE_inhand");
    let out = std::process::Command::new(bin)
        .args(["export", "--scene", "no-such-scene"])
        .output()
        .expect("the inhand binary runs");
    let err = String::from_utf8_lossy(&out.stderr);
    let list = err
        .split("[possible values: ")
        .nth(1)
        .and_then(|rest| rest.split(']').next())
        .unwrap_or_else(|| panic!("no list of scenes in: {err}"));
    let mut cli: Vec<&str> = list.split(", ").collect();
    let mut ours: Vec<&str> = builtin_scenes().iter().map(|(n, _)| *n).collect();
    cli.sort_unstable();
    ours.sort_unstable();
    assert_eq!(cli, ours, "a built-in scene is missing from this test");
    for (name, scene) in builtin_scenes() {
        let out = std::process::Command::new(bin)
            .args(["export", "--scene", name])
            .output()
            .expect("the inhand binary runs");
        assert!(out.status.success(), "export --scene {name} failed");
        let exported = String::from_utf8(out.stdout).expect("utf-8");
        assert_eq!(
            exported,
            scene_to_mjcf(&scene).expect("exports"),
            "`{name}` here differs from the CLI's"
        );
    }
}
