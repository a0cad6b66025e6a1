//! Ball joints on users' robots (issue 12): the humanoid fixture
//! `assets/tests/fixtures/humanoid_ball.urdf` (passive `spherical` shoulders and hips,
//! servoed waist, elbows, knees and ankles) imported as `inhand compare --urdf` imports it,
//! with a fixed pelvis or a floating one, run through `compare`'s open/close sweep (period 2 s,
//! closure 0.6) for 4 s on both engines; its ball joints through export and import; its state
//! through `set_state`; and the CLI.
//!
//! Tolerances, stated once, for motion without contact (checked: nothing touches over the
//! sweep):
//! - [`JOINT_TOLERANCE_RAD`]: the servoed joints between engines over the whole sweep;
//! - [`BALL_DIRECTION_TOLERANCE_RAD`]: the direction of each limb hanging from a ball joint
//!   (its rotated z axis) between engines over the whole sweep: the swing, which gravity
//!   restores;
//! - [`BALL_TOLERANCE_RAD`]: the ball joints' whole rotations between engines (angle of
//!   `R_a⁻¹·R_b`), which includes the twist about the hanging limb. Nothing restores that
//!   twist, so a difference made in the start-up transient (every servo target jumps at
//!   t = 0, as in `tests/urdf_arms.rs`) stays for the rest of the run;
//! - [`FLOATING_BALL_TOLERANCE_RAD`]: ball joints, whole rotation and direction, with the
//!   pelvis floating: in free fall nothing restores the limbs (the whole robot falls at g), so
//!   they drift like the free trunk does; [`FLOATING_BASE_TOLERANCE`]: the floating pelvis's
//!   orientation (rad) and position (m) after 4 s of free fall (78 m) while the limbs swing.
//!
//! Measured (release, this machine): fixed pelvis, servoed joints ≤ 5.0e-4 rad, ball joints
//! ≤ 0.034 rad whole and ≤ 0.021 rad in direction (swings up to 0.62 rad); floating pelvis,
//! servoed ≤ 1.0e-3 rad, ball joints ≤ 0.071 rad, pelvis 9 mm and 0.043 rad apart after its
//! 78.7 m fall. The spherical pendulum of the conformance suite
//! (`inhand_core::conformance::ball_joints_follow_the_scene`) agrees with its small-angle
//! period to 0.07 % on both engines.

mod cli_support;
mod common;

use std::path::{Path, PathBuf};

use common::{backends, build, record_sweep, SweepSample as Sample};
use inhand::assets::mjcf::scene_to_mjcf;
use inhand::assets::urdf::{
    load_mesh_hulls, scene_from_urdf, scene_from_urdf_file, scene_to_urdf, UrdfImportOptions,
};
use inhand::assets::{scene_from_mjcf, MjcfImportOptions};
use inhand::core::conformance::state_difference;
use inhand::core::glam::DVec3;
use inhand::core::math::rotation_distance_rad;
use inhand::core::scene::Joint;
use inhand::core::{Scene, Simulator};

const JOINT_TOLERANCE_RAD: f64 = 0.01;
const BALL_TOLERANCE_RAD: f64 = 0.05;
const BALL_DIRECTION_TOLERANCE_RAD: f64 = 0.03;
const FLOATING_BALL_TOLERANCE_RAD: f64 = 0.15;
/// How far past a 0.15 rad limit a ball joint may swing during the sweep, rad.
const BALL_LIMIT_OVERSHOOT_RAD: f64 = 0.15;
/// Largest difference of the engines' peak angles at a limit, rad.
const BALL_LIMIT_AGREEMENT_RAD: f64 = 0.03;
/// Orientation (rad) and position (m) of the floating pelvis after 4 s.
const FLOATING_BASE_TOLERANCE: (f64, f64) = (0.05, 0.1);

const FIXTURE: &str = "humanoid_ball.urdf";

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/tests/fixtures")
        .join(FIXTURE)
}

fn import(floating_base: bool) -> Scene {
    let options = UrdfImportOptions {
        floating_base,
        ..UrdfImportOptions::default()
    };
    scene_from_urdf_file(&fixture(), &options, Some(&load_mesh_hulls))
        .unwrap_or_else(|e| panic!("{FIXTURE}: {e}"))
}

fn sweep(sim: &mut dyn Simulator, seconds: f64) -> Vec<Sample> {
    record_sweep(sim, seconds)
        .unwrap_or_else(|e| panic!("{} at t = {:.3} s: {e}", sim.backend_name(), sim.time_s()))
}

#[test]
fn the_humanoid_imports_with_passive_ball_joints() {
    let scene = import(false);
    let balls: Vec<(&str, f64)> = scene
        .ball_joints()
        .map(|(_, j)| (j.name.as_str(), j.damping_nm_s_per_rad))
        .collect();
    assert_eq!(balls.len(), 4, "{balls:?}");
    for (name, damping) in &balls {
        let want = if name.ends_with("hip") { 1.0 } else { 0.3 };
        assert_eq!(*damping, want, "{name}");
    }
    assert_eq!(scene.scalar_joints().count(), 7);
    assert_eq!(scene.actuators.len(), 7, "ball joints are passive");
    assert!(scene
        .actuators
        .iter()
        .all(|a| !a.joint.ends_with("shoulder") && !a.joint.ends_with("hip")));
    // A floating joint below a moving link is refused, naming it.
    let text = std::fs::read_to_string(fixture()).unwrap().replace(
        "name=\"left_hip\" type=\"spherical\"",
        "name=\"left_hip\" type=\"floating\"",
    );
    let err = scene_from_urdf(&text, &UrdfImportOptions::default(), None).unwrap_err();
    assert!(err.to_string().contains("left_hip"), "{err}");
}

#[test]
fn the_humanoid_runs_the_sweep_on_both_engines_and_they_agree() {
    for (what, floating) in [("fixed", false), ("floating", true)] {
        let scene = import(floating);
        let runs: Vec<(&str, Vec<Sample>)> = backends()
            .into_iter()
            .map(|b| (b, sweep(build(b, &scene).as_mut(), 4.0)))
            .collect();
        for (backend, run) in &runs {
            let touching: usize = run.iter().map(|s| s.touching).sum();
            assert_eq!(touching, 0, "{backend} ({what}): the limbs touched");
            let swing = run
                .iter()
                .flat_map(|s| s.balls.iter())
                .map(|b| rotation_distance_rad(b.rotation, Default::default()))
                .fold(0.0f64, f64::max);
            println!("{backend} ({what} pelvis): ball joints swing up to {swing:.3} rad");
            assert!(
                swing > 0.01,
                "{backend}: the passive limbs never moved ({swing} rad)"
            );
        }
        let [(_, a), (_, b)] = &runs[..] else {
            continue;
        };
        let (mut joint_gap, mut ball_gap, mut direction_gap) = (0.0f64, 0.0f64, 0.0f64);
        for (x, y) in a.iter().zip(b) {
            for (p, q) in x.q.iter().zip(&y.q) {
                joint_gap = joint_gap.max((p - q).abs());
            }
            for (p, q) in x.balls.iter().zip(&y.balls) {
                ball_gap = ball_gap.max(rotation_distance_rad(p.rotation, q.rotation));
                let (u, v) = (p.rotation * DVec3::Z, q.rotation * DVec3::Z);
                direction_gap = direction_gap.max(u.angle_between(v));
            }
        }
        let (pa, pb) = (&a.last().unwrap().poses[0], &b.last().unwrap().poses[0]);
        let (turn, shift) = (
            rotation_distance_rad(pa.rotation, pb.rotation),
            (pa.position_m - pb.position_m).length(),
        );
        println!(
            "humanoid ({what} pelvis): servoed joints apart up to {joint_gap:.2e} rad, ball \
             joints up to {ball_gap:.2e} rad (limb directions {direction_gap:.2e} rad); pelvis after 4 s at z = {:.2} / {:.2} m, apart \
             {shift:.2e} m and {turn:.2e} rad",
            pa.position_m.z, pb.position_m.z
        );
        assert!(joint_gap < JOINT_TOLERANCE_RAD, "{what}: {joint_gap}");
        let (whole, direction) = if floating {
            (FLOATING_BALL_TOLERANCE_RAD, FLOATING_BALL_TOLERANCE_RAD)
        } else {
            (BALL_TOLERANCE_RAD, BALL_DIRECTION_TOLERANCE_RAD)
        };
        assert!(ball_gap < whole, "{what}: {ball_gap}");
        assert!(direction_gap < direction, "{what}: {direction_gap}");
        if floating {
            assert!((pa.position_m.z + 78.5).abs() < 0.5, "{pa:?}");
            assert!(
                turn < FLOATING_BASE_TOLERANCE.0 && shift < FLOATING_BASE_TOLERANCE.1,
                "{turn} rad, {shift} m"
            );
        }
    }
}

/// Mid-sweep states with swinging ball joints restore: warm bit for bit, cold to f32
/// round-off, and the runs after them go on as before.
#[test]
fn ball_joint_states_restore_warm_and_cold() {
    let scene = import(true);
    for backend in backends() {
        let mut sim = build(backend, &scene);
        sweep(sim.as_mut(), 0.5);
        let state = sim.state();
        assert!(state
            .ball_joints
            .iter()
            .any(|b| b.angular_velocity_rad_s.length() > 1e-3));
        let after = sweep(sim.as_mut(), 0.25);

        let mut warm = build(backend, &scene);
        warm.set_state(&state).unwrap();
        assert_eq!(
            state_difference(&warm.state(), &state),
            None,
            "{backend}: warm"
        );
        let replay = sweep(warm.as_mut(), 0.25);
        let last = |run: &[Sample]| run.last().unwrap().balls.clone();
        assert_eq!(last(&after), last(&replay), "{backend}: warm replay");

        let mut cold_state = state.clone();
        cold_state.engine_cache.clear();
        let mut cold = build(backend, &scene);
        cold.set_state(&cold_state).unwrap();
        let read = cold.state();
        for (x, y) in read.ball_joints.iter().zip(&state.ball_joints) {
            assert!(
                rotation_distance_rad(x.rotation, y.rotation) < 1e-6
                    && (x.angular_velocity_rad_s - y.angular_velocity_rad_s).length() < 1e-5,
                "{backend}: cold restore read back {x:?}, set {y:?}"
            );
        }
        let cold_run = sweep(cold.as_mut(), 0.25);
        let gap = last(&after)
            .iter()
            .zip(&last(&cold_run))
            .map(|(x, y)| rotation_distance_rad(x.rotation, y.rotation))
            .fold(0.0f64, f64::max);
        println!("{backend}: cold restore, 0.25 s later the ball joints are {gap:.2e} rad apart");
        assert!(gap < 1e-3, "{backend}: {gap}");
    }
}

/// URDF and MJCF export keep ball joints (damping, armature, friction, limit), and import
/// reads them back.
#[test]
fn ball_joints_round_trip_through_urdf_and_mjcf() {
    let mut scene = import(false);
    // A limited one too (MuJoCo's `range="0 MAX"`; URDF `<limit lower="0" upper="MAX"/>`).
    for body in scene.bodies.iter_mut() {
        if let Joint::Ball(ball) = &mut body.joint {
            if ball.name == "left_shoulder" {
                ball.max_angle_rad = Some(1.2);
                ball.friction_loss_nm = 0.05;
            }
        }
    }
    let balls = |s: &Scene| {
        s.ball_joints()
            .map(|(b, j)| {
                format!(
                    "{} on {} max {:?} d {} a {} f {}",
                    j.name,
                    s.bodies[b].name,
                    j.max_angle_rad.map(|m| (m * 1e6).round()),
                    j.damping_nm_s_per_rad,
                    j.armature_kg_m2,
                    j.friction_loss_nm
                )
            })
            .collect::<Vec<_>>()
    };
    let urdf = scene_to_urdf(&scene).unwrap();
    assert!(urdf.urdf.contains("type=\"spherical\""));
    let dir = cli_support::scratch("ball-joints-export");
    for (path, text) in &urdf.meshes {
        let file = dir.join(path);
        std::fs::create_dir_all(file.parent().unwrap()).unwrap();
        std::fs::write(file, text).unwrap();
    }
    std::fs::write(dir.join("humanoid.urdf"), &urdf.urdf).unwrap();
    let from_urdf = scene_from_urdf_file(
        &dir.join("humanoid.urdf"),
        &UrdfImportOptions::default(),
        Some(&load_mesh_hulls),
    )
    .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    // URDF has no armature: the importer's default (equal to the scene's here) comes back.
    assert_eq!(balls(&from_urdf), balls(&scene));
    let options = MjcfImportOptions {
        substeps: scene.options.substeps,
        ..MjcfImportOptions::default()
    };
    let text = scene_to_mjcf(&scene).unwrap();
    assert!(text.contains("type=\"ball\""));
    let from_mjcf = scene_from_mjcf(&text, &options, None).unwrap();
    assert_eq!(balls(&from_mjcf), balls(&scene));
}

/// Rotation-angle limits hold on both engines (MuJoCo's soft limit; Rapier's one-sided
/// spring-damper): every ball joint of the humanoid limited to 0.15 rad, where the sweep swings
/// them up to 0.62 rad, stays within [`BALL_LIMIT_OVERSHOOT_RAD`] of it (the servos' start-up
/// jump throws the shoulders past it: measured peaks 0.273 / 0.175 / 0.156 / 0.156 rad on
/// Rapier, 0.283 / 0.167 / 0.156 / 0.156 on MuJoCo, settling at the limit), and the engines'
/// peaks agree within [`BALL_LIMIT_AGREEMENT_RAD`].
#[test]
fn limited_ball_joints_hold_on_both_engines() {
    let mut scene = import(false);
    for body in scene.bodies.iter_mut() {
        if let Joint::Ball(ball) = &mut body.joint {
            ball.max_angle_rad = Some(0.15);
        }
    }
    let mut peaks = Vec::new();
    for backend in backends() {
        let run = sweep(build(backend, &scene).as_mut(), 4.0);
        let peak: Vec<f64> = (0..4)
            .map(|k| {
                run.iter()
                    .map(|s| rotation_distance_rad(s.balls[k].rotation, Default::default()))
                    .fold(0.0f64, f64::max)
            })
            .collect();
        println!("{backend}: ball joints limited to 0.15 rad peak at {peak:.3?} rad");
        assert!(
            peak.iter().all(|&p| p < 0.15 + BALL_LIMIT_OVERSHOOT_RAD),
            "{backend}: {peak:?}"
        );
        assert!(
            peak.iter().any(|&p| p > 0.15),
            "{backend}: no limit was reached"
        );
        peaks.push(peak);
    }
    if let [a, b] = &peaks[..] {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < BALL_LIMIT_AGREEMENT_RAD, "{a:?} vs {b:?}");
        }
    }
}

#[test]
fn compare_cli_runs_the_humanoid() {
    if backends().len() < 2 {
        println!("compare needs both engines; skipped in this build");
        return;
    }
    let dir = cli_support::scratch("ball-joints");
    let file = fixture();
    let out = cli_support::ok(
        &dir,
        &[
            "compare",
            "--urdf",
            file.to_str().unwrap(),
            "--seconds",
            "2",
            "--out",
            "dev.csv",
        ],
    );
    assert!(
        out.contains("left_knee") && out.contains("left_hip"),
        "{out}"
    );
    let csv = std::fs::read_to_string(dir.join("dev.csv")).unwrap();
    assert!(
        csv.contains(",ball_rotation_rad,left_hip,"),
        "no rows for the ball joints"
    );
    assert!(
        csv.contains(",body_rotation_rad,left_thigh,"),
        "no rows for the bodies on ball joints"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
