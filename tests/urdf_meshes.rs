//! Robots described the way public URDFs describe them (issue 40): collision meshes in
//! millimetres scaled by 0.001, adjacent links whose hulls overlap at the joint, a `world`
//! link, mesh-free frames on fixed joints, one mesh reused by every leg, mimic fingers. The
//! fixtures in `assets/tests/fixtures/` (`arm6_meshes`, `quadruped_meshes`, `gripper_meshes`,
//! `humanoid_meshes`) and their meshes are this project's own.
//!
//! What blew up, and why: URDF imports let every link collide with every other. A link's hull
//! overlaps its parent's at rest (a joint housing sits inside the parent's); Rapier pushes the
//! two apart inside one multibody, and the first control step diverges (`compare` on arm6:
//! `shoulder_pan_joint diverged (q = 36624, q̇ = 53064)` at t = 8 ms). MuJoCo's soft contacts
//! only strain against the overlap. The rule now (`inhand::core::scene` `filter` docs): the
//! URDF importer keeps parent and child links apart, a base welded to the world included, in
//! both engines (Rapier: a contact-pair hook; MuJoCo: `<exclude>`), and other link pairs
//! collide. [`parent_contacts_blow_up_rapier`] keeps the old behaviour reproducible.
//!
//! Tolerances: [`JOINT_TOLERANCE_RAD`] over each run's second half (the sweep starts with a
//! jump of every target that saturates every servo, see `tests/urdf_arms.rs`); the gripper's
//! fingers [`FINGER_TOLERANCE_M`] over the whole run. Every run is checked contact-free: the
//! overlapping parent–child pairs are filtered, and no other pair touches over the sweep.
//!
//! Measured (release, this machine, 10 s): arm6 joints ≤ 0.079 rad over the whole run (the
//! start-up jump), quadruped ≤ 2.7 mrad, gripper fingers ≤ 3.1 mm whole run, humanoid servoed
//! joints ≤ 3.1e-6 rad (unfiltered, Rapier diverges at 8 ms: `waist_yaw` at q = −80 993).

mod common;

use std::path::{Path, PathBuf};

use common::{backends, build, joint_gap, max_of, record_sweep, SweepSample as Sample};
use inhand::assets::urdf::{load_mesh_hulls, scene_from_urdf_file, UrdfImportOptions};
use inhand::core::{Scene, SimError};

const JOINT_TOLERANCE_RAD: f64 = 0.02;
const FINGER_TOLERANCE_M: f64 = 0.005;
const SECONDS: f64 = 10.0;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/tests/fixtures")
}

fn import_with(file: &str, filter_parent: bool) -> Scene {
    let options = UrdfImportOptions {
        package_paths: vec![fixtures().join("packages")],
        filter_parent,
        ..UrdfImportOptions::default()
    };
    scene_from_urdf_file(&fixtures().join(file), &options, Some(&load_mesh_hulls))
        .unwrap_or_else(|e| panic!("{file}: {e}"))
}

/// `compare`'s sweep for [`SECONDS`] on every engine: stable and contact-free.
fn sweep_everywhere(scene: &Scene) -> Vec<Vec<Sample>> {
    backends()
        .into_iter()
        .map(|backend| {
            let mut sim = build(backend, scene);
            let samples = record_sweep(sim.as_mut(), SECONDS)
                .unwrap_or_else(|e| panic!("`{}` on {backend}: {e}", scene.name));
            for s in &samples {
                assert_eq!(
                    s.touching, 0,
                    "`{}` on {backend}: contact at t = {:.3} s",
                    scene.name, s.time_s
                );
                assert!(s.q.iter().all(|q| q.is_finite()));
            }
            samples
        })
        .collect()
}

/// The parent–child pairs are excluded, the rest is not: on arm6 every adjacent pair, the
/// base (welded to the world) and the tool frame (welded to the last link) included.
#[test]
fn adjacent_links_are_excluded_and_others_are_not() {
    let scene = import_with("arm6_meshes.urdf", true);
    let id = |name: &str| scene.body_id(name).unwrap_or_else(|| panic!("{name}"));
    let chain = [
        "base_link",
        "shoulder_link",
        "upper_arm_link",
        "forearm_link",
        "wrist_1_link",
        "wrist_2_link",
        "wrist_3_link",
    ];
    for pair in chain.windows(2) {
        assert!(
            !scene.bodies_may_collide(Some(id(pair[0])), Some(id(pair[1]))),
            "{pair:?}"
        );
    }
    assert!(!scene.bodies_may_collide(Some(id("wrist_2_link")), Some(id("tool0"))));
    assert!(scene.bodies_may_collide(Some(id("base_link")), Some(id("upper_arm_link"))));
    assert!(scene.bodies_may_collide(Some(id("forearm_link")), Some(id("wrist_2_link"))));
    let unfiltered = import_with("arm6_meshes.urdf", false);
    assert!(unfiltered.collision_excludes.is_empty());
}

#[test]
fn the_mesh_arm_runs_ten_seconds_and_the_engines_agree() {
    let scene = import_with("arm6_meshes.urdf", true);
    assert_eq!(scene.actuators.len(), 6);
    let runs = sweep_everywhere(&scene);
    if let [a, b] = &runs[..] {
        let (late, whole) = (joint_gap(a, b, SECONDS / 2.0), joint_gap(a, b, 0.0));
        println!(
            "arm6_meshes rapier vs mujoco: joints max {:.2e} rad after {} s, whole run \
             {:.4} rad",
            max_of(&late),
            SECONDS / 2.0,
            max_of(&whole)
        );
        assert!(max_of(&late) < JOINT_TOLERANCE_RAD, "{late:?}");
    }
}

#[test]
fn the_mesh_quadruped_runs_ten_seconds_and_the_engines_agree() {
    let scene = import_with("quadruped_meshes.urdf", true);
    assert_eq!(scene.actuators.len(), 12);
    let runs = sweep_everywhere(&scene);
    if let [a, b] = &runs[..] {
        let gap = joint_gap(a, b, 0.0);
        println!(
            "quadruped_meshes rapier vs mujoco: joints max {:.4} rad",
            max_of(&gap)
        );
        assert!(max_of(&gap) < JOINT_TOLERANCE_RAD, "{gap:?}");
    }
}

#[test]
fn the_mimic_gripper_runs_ten_seconds_and_the_engines_agree() {
    let scene = import_with("gripper_meshes.urdf", true);
    assert_eq!(scene.actuators.len(), 1, "the mimic finger has no servo");
    assert_eq!(scene.couplings.len(), 1);
    let runs = sweep_everywhere(&scene);
    if let [a, b] = &runs[..] {
        let gap = joint_gap(a, b, 0.0);
        println!("gripper_meshes rapier vs mujoco: fingers max {gap:.4?} m");
        assert!(max_of(&gap) < FINGER_TOLERANCE_M, "{gap:?}");
    }
}

/// The cause, kept reproducible: without the parent filter the overlapping parent–child
/// hulls push the arm apart on Rapier within the first control steps, while MuJoCo's soft
/// contacts run it (with contacts).
#[test]
fn parent_contacts_blow_up_rapier() {
    let scene = import_with("arm6_meshes.urdf", false);
    for backend in backends() {
        let mut sim = build(backend, &scene);
        match (backend, record_sweep(sim.as_mut(), 1.0)) {
            ("rapier", Err(SimError::Unstable { time_s, reason })) => {
                println!("rapier without the parent filter: unstable at {time_s:.4} s: {reason}");
                assert!(time_s < 0.1, "{time_s}");
            }
            ("rapier", other) => panic!(
                "rapier without the parent filter should diverge, got {:?}",
                other.map(|s| s.len())
            ),
            (_, Ok(samples)) => {
                assert!(
                    samples.iter().any(|s| s.touching > 0),
                    "{backend}: no contact"
                );
            }
            (_, Err(e)) => panic!("{backend}: {e}"),
        }
    }
}

/// The humanoid of `tests/ball_joints.rs` with public-style collision meshes: limb hulls run
/// through their joints (upper arm into forearm, thigh into pelvis and shin) and the torso
/// reaches into the pelvis. Without the parent filter those pairs touch at rest; with it the
/// sweep is contact-free and the engines agree.
#[test]
fn the_mesh_humanoid_runs_ten_seconds_and_the_engines_agree() {
    let overlapping = import_with("humanoid_meshes.urdf", false);
    for backend in backends() {
        match (
            backend,
            record_sweep(build(backend, &overlapping).as_mut(), 0.05),
        ) {
            ("rapier", Err(SimError::Unstable { time_s, reason })) => {
                println!(
                    "humanoid_meshes unfiltered on rapier: unstable at {time_s:.4} s: {reason}"
                );
            }
            ("rapier", other) => panic!(
                "rapier without the parent filter should diverge, got {:?}",
                other.map(|s| s.len())
            ),
            (_, Ok(samples)) => {
                assert!(
                    samples[0].touching > 0,
                    "{backend}: the hulls must overlap at rest"
                )
            }
            (_, Err(e)) => panic!("{backend}: {e}"),
        }
    }
    let scene = import_with("humanoid_meshes.urdf", true);
    assert_eq!(scene.ball_joints().count(), 4);
    let runs = sweep_everywhere(&scene);
    if let [a, b] = &runs[..] {
        let gap = joint_gap(a, b, 0.0);
        println!(
            "humanoid_meshes rapier vs mujoco: servoed joints max {:.2e} rad",
            max_of(&gap)
        );
        assert!(max_of(&gap) < JOINT_TOLERANCE_RAD, "{gap:?}");
    }
}
