//! Users' own robots on both engines (issue 12): a two-finger parallel gripper on prismatic
//! joints (one finger a `<mimic>` of the other) and a robot rooted at a `world` link whose base
//! mesh is a `package://` URI. Both fixtures are in `assets/tests/fixtures/`.
//!
//! Scenes are imported exactly as `inhand compare --urdf FILE --package-path DIR` imports them
//! (default [`UrdfImportOptions`] plus the package paths, meshes through
//! [`load_mesh_hulls`]); the CLI itself is run at the end. Measured on this machine (release,
//! both engines, 2 cores) the whole file takes a few seconds.
//!
//! Tolerances, stated once (the servo is kp = 200 N/m, kd = 2 N·s/m on a 0.05 kg finger with
//! 0.05 N friction loss, the importer's defaults):
//! - [`HOLD_TOLERANCE_M`]: a held target, 1 s after it was set;
//! - [`SWEEP_TOLERANCE_M`]: following `compare`'s open/close sweep (period 2 s);
//! - [`MIMIC_TOLERANCE_M`]: the mimic finger against its leader (ratio 1), held or sweeping;
//! - [`LIMIT_TOLERANCE_M`]: how far a finger driven into its limit may pass it beyond one
//!   physics step of travel at its approach speed (both engines act on a limit only once it is
//!   passed), and how close to it it must settle.
//!
//! Measured (H = held, S = sweep max / rms, M = mimic, in mm): Rapier H 0.39, S 0.75 / 0.53,
//! M 0.41; MuJoCo H 0.09, S 0.77 / 0.53, M 0.41.

mod cli_support;
mod common;

use std::path::{Path, PathBuf};

use common::{backends, build};
use inhand::assets::urdf::{load_mesh_hulls, scene_from_urdf_file, UrdfImportOptions};
use inhand::core::scene::JointKind;
use inhand::core::trajectory::open_close_targets;
use inhand::core::{DynamicsParams, Scene, Simulator};

const HOLD_TOLERANCE_M: f64 = 1e-3;
const SWEEP_TOLERANCE_M: f64 = 1.5e-3;
const MIMIC_TOLERANCE_M: f64 = 1e-3;
const LIMIT_TOLERANCE_M: f64 = 2e-3;
/// How far outside its range a joint may be seen while `compare`'s sweep (which starts with a
/// jump of its targets) runs before it counts as unstable: 5 mm for slides, 0.05 rad for
/// hinges (about one physics step of travel at the speeds the sweep reaches).
fn sweep_range_margin(kind: JointKind) -> f64 {
    match kind {
        JointKind::Prismatic => 5e-3,
        JointKind::Revolute => 0.05,
    }
}

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/tests/fixtures")
}

/// A fixture imported the way `inhand compare --urdf` imports it.
fn import(file: &str) -> Scene {
    let options = UrdfImportOptions {
        package_paths: vec![fixtures().join("packages")],
        ..UrdfImportOptions::default()
    };
    scene_from_urdf_file(&fixtures().join(file), &options, Some(&load_mesh_hulls))
        .unwrap_or_else(|e| panic!("{file}: {e}"))
}

fn step_checked(sim: &mut dyn Simulator, what: &str) {
    if let Err(e) = sim.step() {
        panic!(
            "{} ({what}) failed at t = {:.3} s: {e}",
            sim.backend_name(),
            sim.time_s()
        );
    }
}

fn positions(sim: &dyn Simulator) -> Vec<f64> {
    let mut q = vec![0.0; sim.layout().num_joints()];
    sim.joint_positions(&mut q);
    q
}

/// `compare`'s run: 4 s of the open/close sweep (period 2 s, closure 0.6) on every engine,
/// every body finite and near home, every joint inside its range (plus
/// [`sweep_range_margin`]).
#[test]
fn both_fixtures_run_the_compare_sweep_for_4_s() {
    for file in ["parallel_gripper.urdf", "world_slider.urdf"] {
        let scene = import(file);
        let mut sims: Vec<_> = backends().into_iter().map(|b| build(b, &scene)).collect();
        let layout = sims[0].layout().clone();
        let period_s = scene.options.control_period_s();
        let steps = (4.0 / period_s).round() as usize;
        let mut max_dev = vec![0.0f64; layout.num_joints()];
        for step in 0..steps {
            let targets = open_close_targets(&layout, step as f64 * period_s, 2.0, 0.6);
            for sim in sims.iter_mut() {
                sim.set_actuator_targets(&targets).expect("targets");
                step_checked(sim.as_mut(), file);
                let q = positions(sim.as_ref());
                for (j, (&qj, &[lo, hi])) in q.iter().zip(&layout.joint_ranges_rad).enumerate() {
                    let margin = sweep_range_margin(layout.joint_kinds[j]);
                    assert!(
                        qj.is_finite() && qj > lo - margin && qj < hi + margin,
                        "{file} on {}: joint `{}` at {qj} outside [{lo}, {hi}]",
                        sim.backend_name(),
                        layout.joint_names[j]
                    );
                }
                for b in 0..layout.body_names.len() {
                    let p = sim.body_pose(b).position_m;
                    assert!(
                        p.is_finite() && p.length() < 1.0,
                        "{file}: body {b} at {p:?}"
                    );
                }
            }
            if sims.len() == 2 {
                let (qa, qb) = (positions(sims[0].as_ref()), positions(sims[1].as_ref()));
                for (d, (a, b)) in max_dev.iter_mut().zip(qa.iter().zip(&qb)) {
                    *d = d.max((a - b).abs());
                }
            }
        }
        for (j, d) in max_dev.iter().enumerate() {
            println!(
                "{file}: `{}` max |Δq| between engines {d:.2e} {}",
                layout.joint_names[j],
                layout.joint_kinds[j].position_unit()
            );
        }
    }
}

#[test]
fn prismatic_servo_tracks_its_target_on_both_engines() {
    let scene = import("parallel_gripper.urdf");
    let mut failures = Vec::new();
    for backend in backends() {
        let mut sim = build(backend, &scene);
        let layout = sim.layout().clone();
        assert_eq!(layout.joint_kinds, [JointKind::Prismatic; 2]);
        let (left, right) = (
            layout.joint("left_finger_joint").unwrap(),
            layout.joint("right_finger_joint").unwrap(),
        );
        let period_s = scene.options.control_period_s();
        let per_second = (1.0 / period_s).round() as usize;
        let (mut hold, mut mimic) = (0.0f64, 0.0f64);
        // Held targets, 1 s each, across the range: the errors 1 s after each jump.
        for target in [-0.015, 0.015, 0.0, -0.005] {
            sim.set_actuator_targets(&[target]).unwrap();
            for _ in 0..per_second {
                step_checked(sim.as_mut(), "hold");
            }
            let q = positions(sim.as_ref());
            hold = hold.max((q[left] - target).abs());
            mimic = mimic.max((q[right] - q[left]).abs());
        }
        // `compare`'s sweep, from its first half second on (it starts with a jump).
        let (mut sweep, mut sum_sq, mut n) = (0.0f64, 0.0, 0usize);
        for step in 0..(4 * per_second) {
            let targets = open_close_targets(&layout, step as f64 * period_s, 2.0, 0.6);
            sim.set_actuator_targets(&targets).unwrap();
            step_checked(sim.as_mut(), "sweep");
            if (step + 1) as f64 * period_s > 0.5 {
                let q = positions(sim.as_ref());
                let e = q[left] - targets[0];
                sweep = sweep.max(e.abs());
                sum_sq += e * e;
                n += 1;
                mimic = mimic.max((q[right] - q[left]).abs());
            }
        }
        println!(
            "{backend}: held-target error {:.3} mm, sweep error max {:.3} mm rms {:.3} mm, \
             mimic |q_r - q_l| max {:.3} mm",
            hold * 1e3,
            sweep * 1e3,
            (sum_sq / n as f64).sqrt() * 1e3,
            mimic * 1e3
        );
        for (what, value, tolerance) in [
            ("hold", hold, HOLD_TOLERANCE_M),
            ("sweep", sweep, SWEEP_TOLERANCE_M),
            ("mimic", mimic, MIMIC_TOLERANCE_M),
        ] {
            if value >= tolerance {
                failures.push(format!(
                    "{backend}: {what} error {value} m >= {tolerance} m"
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn prismatic_limits_hold_on_both_engines() {
    let scene = import("parallel_gripper.urdf");
    let dt = scene.options.timestep_s;
    let mut failures = Vec::new();
    for backend in backends() {
        let mut sim = build(backend, &scene);
        let layout = sim.layout().clone();
        let left = layout.joint("left_finger_joint").unwrap();
        // Narrowed at run time (as domain randomization does): the full-range target pushes
        // the finger into [-5, 5] mm's lower end with kp·15 mm = 3 N.
        let mut params = sim.dynamics();
        params.joint_range_rad[left] = [-0.005, 0.005];
        sim.set_dynamics(&params).unwrap();
        sim.set_actuator_targets(&[-0.02]).unwrap();
        let (mut lowest, mut fastest) = (f64::INFINITY, 0.0f64);
        let mut qd = vec![0.0; layout.num_joints()];
        for _ in 0..120 {
            step_checked(sim.as_mut(), "limit");
            lowest = lowest.min(positions(sim.as_ref())[left]);
            sim.joint_velocities(&mut qd);
            fastest = fastest.max(qd[left].abs());
        }
        let pushed = positions(sim.as_ref())[left];
        // Back to the URDF's range, then thrown at its upper limit (20 mm) at 0.5 m/s from
        // 15 mm, both fingers together.
        sim.set_dynamics(&DynamicsParams::nominal(&scene)).unwrap();
        let mut state = sim.state();
        state.engine_cache.clear();
        state
            .joint_positions_rad
            .iter_mut()
            .for_each(|q| *q = 0.015);
        state
            .joint_velocities_rad_s
            .iter_mut()
            .for_each(|v| *v = 0.5);
        state.actuator_targets_rad[0] = 0.02;
        sim.set_state(&state).unwrap();
        let mut highest = f64::NEG_INFINITY;
        for _ in 0..60 {
            step_checked(sim.as_mut(), "impact");
            highest = highest.max(positions(sim.as_ref())[left]);
        }
        let thrown = positions(sim.as_ref())[left];
        println!(
            "{backend}: pushed into -5 mm at up to {fastest:.2} m/s: lowest {:.3} mm, after 2 s \
             {:.3} mm; thrown at 20 mm at 0.5 m/s: highest {:.3} mm, after 1 s {:.3} mm",
            lowest * 1e3,
            pushed * 1e3,
            highest * 1e3,
            thrown * 1e3
        );
        // Both engines act on a limit once it is passed: the overshoot is at most about one
        // physics step of travel at the approach speed; then the limit holds.
        for (what, over, bound) in [
            (
                "pushed overshoot",
                -0.005 - lowest,
                fastest * dt + LIMIT_TOLERANCE_M,
            ),
            (
                "thrown overshoot",
                highest - 0.02,
                0.5 * dt + LIMIT_TOLERANCE_M,
            ),
            ("pushed, held", (-0.005 - pushed).abs(), LIMIT_TOLERANCE_M),
            ("thrown, held", (thrown - 0.02).abs(), LIMIT_TOLERANCE_M),
        ] {
            if over > bound {
                failures.push(format!("{backend}: {what} {over} m > {bound} m"));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The carriage of the `world` robot hangs on its vertical slide: it sags below its target by
/// m·g/kp (0.1 kg · 9.81 m/s² / 200 N/m = 4.9 mm) on both engines, less the friction loss's
/// 0.1 N / 200 N/m = 0.5 mm band.
#[test]
fn vertical_slide_sags_by_its_weight_over_kp() {
    let scene = import("world_slider.urdf");
    assert!(scene.body_id("world").is_none());
    for backend in backends() {
        let mut sim = build(backend, &scene);
        let layout = sim.layout().clone();
        let lift = layout.joint("lift").unwrap();
        let mut targets = vec![0.0; layout.num_actuators()];
        targets[layout.actuator("A_lift").unwrap()] = 0.01;
        sim.set_actuator_targets(&targets).unwrap();
        for _ in 0..240 {
            step_checked(sim.as_mut(), "sag");
        }
        let sag = 0.01 - positions(sim.as_ref())[lift];
        let kp = scene.actuators[layout.actuator("A_lift").unwrap()].kp_nm_per_rad;
        assert_eq!(
            Some(kp),
            UrdfImportOptions::default().default_prismatic_kp_n_per_m
        );
        let expected = 0.1 * 9.81 / kp;
        println!(
            "{backend}: lift sag {:.3} mm (m·g/kp = {:.3} mm)",
            sag * 1e3,
            expected * 1e3
        );
        assert!((sag - expected).abs() < 0.6e-3, "{backend}: sag {sag}");
    }
}

/// The CLI: `compare --urdf` with `--package-path`, and a missing package as a clean error.
#[test]
fn compare_cli_runs_both_fixtures() {
    if backends().len() < 2 {
        println!("compare needs both engines; skipped in this build");
        return;
    }
    let dir = cli_support::scratch("urdf-robots");
    let gripper = fixtures().join("parallel_gripper.urdf");
    let world = fixtures().join("world_slider.urdf");
    let packages = fixtures().join("packages");
    let (gripper, world, packages) = (
        gripper.to_str().unwrap(),
        world.to_str().unwrap(),
        packages.to_str().unwrap(),
    );
    let out = cli_support::ok(
        &dir,
        &[
            "compare",
            "--urdf",
            gripper,
            "--seconds",
            "4",
            "--out",
            "dev.csv",
        ],
    );
    assert!(out.contains("left_finger_joint"), "{out}");
    let csv = std::fs::read_to_string(dir.join("dev.csv")).unwrap();
    assert!(
        csv.contains(",joint_m,left_finger_joint,"),
        "no prismatic rows"
    );
    let out = cli_support::ok(
        &dir,
        &[
            "compare",
            "--urdf",
            world,
            "--package-path",
            packages,
            "--seconds",
            "4",
        ],
    );
    assert!(out.contains("lift") && out.contains("turn"), "{out}");
    let err = cli_support::fails(&dir, &["compare", "--urdf", world, "--seconds", "1"]);
    assert!(
        err.contains("package://inhand_fixtures/meshes/cube_100mm.obj")
            && err.contains("not found"),
        "{err}"
    );
    let err = cli_support::fails(
        &dir,
        &[
            "compare",
            "--urdf",
            world,
            "--package-path",
            "/nonexistent/inhand-pkgs",
        ],
    );
    assert!(
        err.contains("package path /nonexistent/inhand-pkgs: not a directory"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A slide's armature adds to its moving mass as MuJoCo's does: an undamped servo of
/// kp = 20 N/m on 0.05 kg + 0.05 kg armature oscillates with T = 2π·√(0.1/20) = 0.444 s on
/// both engines (within 2 %; semi-implicit Euler stretches the period by O((ω·dt)²)).
#[test]
fn slide_armature_sets_the_servo_period() {
    use inhand::core::glam::{DQuat, DVec3};
    use inhand::core::math::Pose;
    use inhand::core::scene::{Actuator, Body, Inertial, Joint, PrismaticJoint};
    let inertial = |mass_kg: f64| Inertial {
        mass_kg,
        com_m: DVec3::ZERO,
        principal_inertia_kg_m2: DVec3::splat(1e-5),
        principal_axes: DQuat::IDENTITY,
    };
    let mut scene = Scene::new("slide_armature");
    scene.options.gravity_m_s2 = DVec3::ZERO;
    scene.options.timestep_s = 1.0 / 480.0;
    scene.options.substeps = 4;
    scene.add_body(Body {
        name: "rail".into(),
        parent: None,
        pose_in_parent: Pose::IDENTITY,
        joint: Joint::Fixed,
        geoms: Vec::new(),
        inertial: inertial(1.0),
        sites: Vec::new(),
    });
    scene.add_body(Body {
        name: "cart".into(),
        parent: Some(0),
        pose_in_parent: Pose::IDENTITY,
        joint: Joint::Prismatic(PrismaticJoint {
            name: "rail_slide".into(),
            axis: DVec3::new(1.0, 1.0, 0.0).normalize(),
            range_m: None,
            damping_n_s_per_m: 0.0,
            armature_kg: 0.05,
            friction_loss_n: 0.0,
        }),
        geoms: Vec::new(),
        inertial: inertial(0.05),
        sites: Vec::new(),
    });
    scene.actuators.push(Actuator {
        name: "cart_servo".into(),
        joint: "rail_slide".into(),
        kp_nm_per_rad: 20.0,
        kd_nm_s_per_rad: 0.0,
        force_limit_nm: 100.0,
        target_range_rad: [-0.1, 0.1],
        tendon: Vec::new(),
    });
    let want = std::f64::consts::TAU * (0.1f64 / 20.0).sqrt();
    for backend in backends() {
        let mut sim = build(backend, &scene);
        sim.set_actuator_targets(&[0.02]).unwrap();
        // Upward crossings of the target: the period is their spacing.
        let (mut last, mut crossings) = (-0.02, Vec::new());
        while crossings.len() < 4 && sim.time_s() < 3.0 {
            step_checked(sim.as_mut(), "armature");
            let e = positions(sim.as_ref())[0] - 0.02;
            if last < 0.0 && e >= 0.0 {
                crossings.push(sim.time_s());
            }
            last = e;
        }
        assert_eq!(crossings.len(), 4, "{backend}: {crossings:?}");
        let period = (crossings[3] - crossings[0]) / 3.0;
        println!("{backend}: slide servo period {period:.4} s (want {want:.4} s)");
        assert!((period / want - 1.0).abs() < 0.02, "{backend}: {period}");
    }
}
