//! MJCF robots on both engines (issue 12): the hand-written fixtures
//! `assets/tests/fixtures/mjcf_classes.xml` (default classes, a pan hinge, two slide jaws
//! coupled by a fixed tendon) and `mjcf_arm.xml` (a 4-DoF arm, 0.6–3 kg links), imported as
//! `inhand compare --mjcf FILE` imports them, run through `compare`'s open/close sweep (period
//! 2 s, closure 0.6) for 1.5 s: every joint finite and near its range, every body near home.
//! The CLI is run at the end (`compare --mjcf`, `export --mjcf`).
//!
//! Agreement between the engines is printed, and held to [`AGREEMENT_RAD_OR_M`] for the
//! gripper, whose joints carry no gravity load (the arm's start-up jump saturates its servos,
//! see `tests/urdf_arms.rs` for why the engines then part for a while).

mod cli_support;
mod common;

use std::path::{Path, PathBuf};

use common::{backends, build};
use inhand::assets::urdf::load_mesh_hulls;
use inhand::assets::{scene_from_mjcf_file, MjcfImportOptions};
use inhand::core::scene::JointKind;
use inhand::core::trajectory::open_close_targets;
use inhand::core::Scene;

/// Largest joint difference between the engines on the gripper (rad or m).
const AGREEMENT_RAD_OR_M: f64 = 0.02;
/// Simulated time per run, s.
const SECONDS: f64 = 1.5;

fn fixture(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/tests/fixtures")
        .join(file)
}

fn import(file: &str) -> Scene {
    scene_from_mjcf_file(
        &fixture(file),
        &MjcfImportOptions::default(),
        Some(&load_mesh_hulls),
    )
    .unwrap_or_else(|e| panic!("{file}: {e}"))
}

/// Runs the sweep on every compiled engine; returns the largest joint gap between two.
fn sweep(file: &str) -> Option<Vec<f64>> {
    let scene = import(file);
    let mut sims: Vec<_> = backends().into_iter().map(|b| build(b, &scene)).collect();
    let layout = sims[0].layout().clone();
    let period_s = scene.options.control_period_s();
    let steps = (SECONDS / period_s).round() as usize;
    let mut gap = vec![0.0f64; layout.num_joints()];
    for step in 0..steps {
        let targets = open_close_targets(&layout, step as f64 * period_s, 2.0, 0.6);
        let mut qs = Vec::new();
        for sim in sims.iter_mut() {
            sim.set_actuator_targets(&targets).unwrap();
            if let Err(e) = sim.step() {
                panic!("{file} on {}: {e}", sim.backend_name());
            }
            let mut q = vec![0.0; layout.num_joints()];
            sim.joint_positions(&mut q);
            for (j, (&qj, &[lo, hi])) in q.iter().zip(&layout.joint_ranges_rad).enumerate() {
                let margin = match layout.joint_kinds[j] {
                    JointKind::Prismatic => 5e-3,
                    JointKind::Revolute => 0.1,
                };
                assert!(
                    qj.is_finite() && qj > lo - margin && qj < hi + margin,
                    "{file} on {}: `{}` at {qj} outside [{lo}, {hi}] at step {step}",
                    sim.backend_name(),
                    layout.joint_names[j]
                );
            }
            for b in 0..layout.body_names.len() {
                let p = sim.body_pose(b).position_m;
                assert!(
                    p.is_finite() && p.length() < 2.0,
                    "{file}: body {b} at {p:?}"
                );
            }
            qs.push(q);
        }
        if let [a, b] = &qs[..] {
            for (g, (x, y)) in gap.iter_mut().zip(a.iter().zip(b)) {
                *g = g.max((x - y).abs());
            }
        }
    }
    println!(
        "{file}: {steps} control steps on {:?}; joints {:?}, max gap {gap:.3?}",
        backends(),
        layout.joint_names
    );
    (sims.len() == 2).then_some(gap)
}

#[test]
fn classes_gripper_runs_the_sweep_and_the_engines_agree() {
    if let Some(gap) = sweep("mjcf_classes.xml") {
        let worst = gap.iter().copied().fold(0.0, f64::max);
        assert!(worst < AGREEMENT_RAD_OR_M, "{gap:?}");
    }
}

#[test]
fn arm_runs_the_sweep_on_every_engine() {
    let _ = sweep("mjcf_arm.xml");
}

#[test]
fn compare_and_export_take_mjcf() {
    let dir = cli_support::scratch("mjcf-robots");
    let arm = fixture("mjcf_arm.xml");
    let arm = arm.to_str().unwrap();
    let exported = dir.join("arm_export.xml");
    cli_support::ok(
        &dir,
        &["export", "--mjcf", arm, "--out", exported.to_str().unwrap()],
    );
    // The export reads back as the same robot.
    let again = scene_from_mjcf_file(&exported, &MjcfImportOptions::default(), None).unwrap();
    let first = import("mjcf_arm.xml");
    assert_eq!(again.bodies.len(), first.bodies.len());
    assert_eq!(again.actuators.len(), 4);
    // One robot file at a time (clap refuses the pair).
    let both = cli_support::inhand(&dir, &["compare", "--mjcf", arm, "--urdf", arm]);
    let err = String::from_utf8_lossy(&both.stderr);
    assert!(
        !both.status.success() && err.contains("cannot be used with"),
        "{err}"
    );
    let bad = dir.join("bad.xml");
    std::fs::write(
        &bad,
        "<mujoco>\n<worldbody>\n<body><joint type=\"ball\" range=\"-1 1\"/></body>\n</worldbody>\n</mujoco>",
    )
    .unwrap();
    let err = cli_support::fails(&dir, &["export", "--mjcf", bad.to_str().unwrap()]);
    assert!(err.contains("range") && err.contains("line 3"), "{err}");
    if backends().len() == 2 {
        let out = cli_support::ok(&dir, &["compare", "--mjcf", arm, "--seconds", "0.5"]);
        assert!(
            out.contains("shoulder_yaw") && out.contains("`arm4`"),
            "{out}"
        );
        println!("{out}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
