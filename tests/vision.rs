//! Cameras and point clouds on real hand scenes: the same state renders the same on every
//! compiled backend, the paper's cameras see the hand, and voxels feed the sparse engine.
//!
//! Cross-engine checks run on every pair of compiled backends (`--features mujoco` adds
//! MuJoCo to the default Rapier); with one backend they check that backend against the
//! engine-independent forward kinematics only.

mod common;

use common::*;
use inhand::assets::scenes::{hand_scene, HandSceneConfig, OBJECT_BODY};
use inhand::core::geometry::camera::{CameraConfig, DEFAULT_PAPER_ANCHOR_M};
use inhand::core::geometry::cloud::{
    observation, scene_cloud, AugmentConfig, CloudConfig, GoalCloud, VoxelCloud,
};
use inhand::core::geometry::TriMesh;
use inhand::core::glam::{DQuat, DVec3};
use inhand::core::kinematics::{body_poses, simulator_body_poses};
use inhand::core::math::{rotation_distance_rad, Pose};
use inhand::core::state::SimState;
use inhand::core::{Scene, Simulator};
use inhand::tasks::vision_rig::{paper_anchor, VisionRig};
use inhand_nn::sparse::Coords;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn small_cameras() -> CameraConfig {
    CameraConfig {
        width_px: 160,
        height_px: 120,
        ..CameraConfig::default()
    }
}

/// The palm-up hand with its cube, fingers half bent, the cube tilted above the palm.
fn posed_hand(sim: &dyn Simulator) -> SimState {
    let mut state = sim.state();
    state.engine_cache.clear();
    let layout = sim.layout();
    for (j, q) in state.joint_positions_rad.iter_mut().enumerate() {
        let [lo, hi] = layout.joint_ranges_rad[j];
        *q = lo + 0.4 * (hi - lo);
    }
    state.free_bodies[0].pose = Pose::new(
        DVec3::new(0.09, 0.005, 0.07),
        DQuat::from_axis_angle(DVec3::new(1.0, 0.5, 0.2).normalize(), 0.8),
    );
    state
}

fn rig(scene: &Scene) -> VisionRig {
    let object = scene.body_id(OBJECT_BODY).expect("object");
    let mesh = TriMesh::cuboid(DVec3::splat(0.025));
    VisionRig::paper(scene, Some((object, &mesh)), &small_cameras()).expect("rig")
}

#[test]
fn the_default_anchor_is_the_palm_up_spawn_centre() {
    let scene = hand_scene(&HandSceneConfig::palm_up_with_cube());
    let anchor = paper_anchor(&scene);
    println!("paper anchor of the built-in palm-up scene: {anchor:?}");
    for (a, b) in anchor.iter().zip(DEFAULT_PAPER_ANCHOR_M) {
        assert!(
            (a - b).abs() < 1e-3,
            "{anchor:?} vs {DEFAULT_PAPER_ANCHOR_M:?}"
        );
    }
}

#[test]
fn forward_kinematics_matches_every_engine() {
    let scene = hand_scene(&HandSceneConfig::palm_up_with_cube());
    for backend in backends() {
        let mut sim = build(backend, &scene);
        let state = posed_hand(sim.as_ref());
        sim.set_state(&state).unwrap();
        let ours = body_poses(&scene, &state).unwrap();
        let engine = simulator_body_poses(sim.as_ref());
        let worst = ours
            .iter()
            .zip(&engine)
            .map(|(a, b)| {
                (a.position_m - b.position_m)
                    .length()
                    .max(rotation_distance_rad(a.rotation, b.rotation))
            })
            .fold(0.0, f64::max);
        println!("{backend}: forward kinematics vs engine body poses: {worst:.2e} (m or rad)");
        assert!(worst < 1e-5, "{backend}: {worst}");
    }
}

#[test]
fn one_state_gives_the_same_depth_on_every_engine() {
    let scene = hand_scene(&HandSceneConfig::palm_up_with_cube());
    let rig = rig(&scene);
    let reference_state = posed_hand(build(backends()[0], &scene).as_ref());
    let reference = rig
        .render(&body_poses(&scene, &reference_state).unwrap())
        .unwrap();
    let hits: usize = reference.iter().map(|i| i.hits()).sum();
    println!("two 160x120 cameras: {hits} pixels see the hand or the cube");
    assert!(
        hits > 2000,
        "the paper's cameras should see the hand: {hits} hits"
    );
    for backend in backends() {
        let mut sim = build(backend, &scene);
        sim.set_state(&reference_state).unwrap();
        // Images depend on poses only: the state itself renders bit for bit the same whichever
        // engine holds it.
        let same = rig
            .render(&body_poses(sim.scene(), &reference_state).unwrap())
            .unwrap();
        assert_eq!(same, reference, "{backend}");
        // What the engine reports back (its state, its body poses) carries its round-off
        // (Rapier stores f32): the same depth to well under a millimetre, a silhouette pixel
        // or two may flip; bit for bit where the engine returns the state exactly.
        let reported = sim.state();
        let from_state = rig.render(&body_poses(&scene, &reported).unwrap()).unwrap();
        let exact = reported.joint_positions_rad == reference_state.joint_positions_rad
            && reported.free_bodies[0].pose == reference_state.free_bodies[0].pose;
        if exact {
            assert_eq!(
                from_state, reference,
                "{backend}: exact state, different image"
            );
        }
        let from_engine = rig.render(&simulator_body_poses(sim.as_ref())).unwrap();
        for (what, images) in [
            ("reported state", &from_state),
            ("engine poses", &from_engine),
        ] {
            for (a, b) in images.iter().zip(&reference) {
                let diffs: Vec<f32> = a
                    .depth_m
                    .iter()
                    .zip(&b.depth_m)
                    .map(|(x, y)| (x - y).abs())
                    .collect();
                let off = diffs.iter().filter(|&&d| d > 1e-4).count();
                let worst_on_surface = diffs
                    .iter()
                    .zip(a.depth_m.iter().zip(&b.depth_m))
                    .filter(|(_, (x, y))| **x > 0.0 && **y > 0.0)
                    .map(|(d, _)| *d)
                    .filter(|&d| d < 1e-3)
                    .fold(0.0f32, f32::max);
                println!(
                    "{backend} ({what}, exact state: {exact}): {off} of {} pixels differ by > 0.1 mm, \
                     largest small difference {worst_on_surface:.1e} m",
                    a.hits()
                );
                assert!(
                    off <= a.hits() / 100 + 2,
                    "{backend} ({what}): {off} pixels differ"
                );
            }
        }
    }
}

#[test]
fn voxels_feed_the_sparse_engine_unchanged() {
    let scene = hand_scene(&HandSceneConfig::palm_up_with_cube());
    let rig = rig(&scene);
    let poses = scene.rest_poses();
    let images = rig.render(&poses).unwrap();
    let config = CloudConfig {
        scene_points: 3000,
        goal_points: 1000,
        augment: AugmentConfig::off(),
        ..CloudConfig::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let points = scene_cloud(&rig.cameras, &images, &config, &mut rng).unwrap();
    let goal = GoalCloud::sample(
        &TriMesh::cuboid(DVec3::splat(0.025)),
        1000,
        [1.0, 0.0, 0.0],
        &mut rng,
    )
    .unwrap();
    let obs = observation(
        points,
        &goal,
        DQuat::from_rotation_z(0.5),
        &config,
        &mut rng,
    )
    .unwrap();
    let goal_voxels = (0..obs.voxels.len())
        .filter(|&i| obs.voxels.feature_row(i)[4] == 1.0)
        .count();
    assert!(goal_voxels > 50 && goal_voxels < obs.voxels.len());
    // The sparse engine's own voxelization of the same points gives the same rows in the
    // same order, and it accepts our batch as is.
    let theirs = Coords::from_points(
        &[&obs.cloud.points_m, &obs.cloud.points_m],
        config.voxel_m as f32,
    )
    .unwrap();
    let (ours, features) = VoxelCloud::batch(&[&obs.voxels, &obs.voxels]);
    assert_eq!(theirs.coords(), &ours[..]);
    assert_eq!(Coords::new(ours).unwrap().len(), 2 * obs.voxels.len());
    assert_eq!(features.len(), 2 * obs.voxels.len() * 5);
}
