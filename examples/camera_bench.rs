//! Camera and point-cloud throughput on the palm-up hand scene with the paper's two cameras.
//!
//! Prints rays/s and two-camera frames/s on one core and on all cores, and the time per step
//! of the cloud pipeline (back-projection, merge, crop, sampling, goal cloud, augmentation,
//! voxelization). No physics engine is involved: the bodies sit at the poses of a fixed state.
//! A "ray" is one pixel: pixels whose 16×16 tile no part's projected bounds reach cost almost
//! nothing, so rays/s grows with the empty share of the image.
//!
//! ```text
//! cargo run --release --example camera_bench            # 320×240, 50 frames
//! cargo run --release --example camera_bench -- --tiny  # a quick check that it runs
//! ```

use std::time::Instant;

use inhand::assets::scenes::{hand_scene, HandSceneConfig};
use inhand::core::geometry::camera::CameraConfig;
use inhand::core::geometry::cloud::{observation, scene_cloud, CloudConfig, GoalCloud};
use inhand::core::geometry::TriMesh;
use inhand::core::glam::{DQuat, DVec3};
use inhand::core::math::Pose;
use inhand::tasks::vision_rig::VisionRig;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let tiny = std::env::args().any(|a| a == "--tiny");
    let (width_px, height_px, frames) = if tiny { (64, 48, 2) } else { (320, 240, 50) };
    let scene = hand_scene(&HandSceneConfig::palm_up_with_cube());
    let object = scene.body_id("object").ok_or("no object body")?;
    let mesh = TriMesh::cuboid(DVec3::splat(0.025));
    let template = CameraConfig {
        width_px,
        height_px,
        ..CameraConfig::default()
    };
    let rig = VisionRig::paper(&scene, Some((object, &mesh)), &template)?;
    let mut poses = scene.rest_poses();
    poses[object] = Pose::new(
        DVec3::new(0.09, 0.0, 0.06),
        DQuat::from_axis_angle(DVec3::new(1.0, 1.0, 0.3).normalize(), 0.7),
    );
    let rays_per_frame = (rig.cameras.len() * (width_px * height_px) as usize) as f64;

    let time_frames = |threads: usize| -> Result<f64, Box<dyn std::error::Error>> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        let fps = pool.install(|| {
            rig.render(&poses)?; // warm-up
            let t = Instant::now();
            for _ in 0..frames {
                std::hint::black_box(rig.render(&poses)?);
            }
            Ok::<_, inhand::core::geometry::camera::CameraError>(
                frames as f64 / t.elapsed().as_secs_f64(),
            )
        })?;
        Ok(fps)
    };
    let all = rayon::current_num_threads();
    println!(
        "hand scene, {} visual parts, {} cameras at {width_px}x{height_px}, {frames} frames",
        rig.model.parts().len(),
        rig.cameras.len()
    );
    for threads in [1, all] {
        let fps = time_frames(threads)?;
        println!(
            "{threads:>2} thread(s): {fps:8.1} two-camera frames/s, {:6.2} Mrays/s ({:6.2} Mrays/s per core)",
            fps * rays_per_frame / 1e6,
            fps * rays_per_frame / 1e6 / threads as f64
        );
    }

    let images = rig.render(&poses)?;
    let hits: usize = images.iter().map(|i| i.hits()).sum();
    let config = CloudConfig {
        scene_points: if tiny { 500 } else { 15_000 },
        goal_points: if tiny { 200 } else { 5_000 },
        ..CloudConfig::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let goal = GoalCloud::sample(&mesh, config.goal_points, [0.9, 0.2, 0.1], &mut rng)?;
    let steps = if tiny { 2 } else { 50 };
    let (mut cloud_s, mut voxel_count) = (0.0, 0);
    for _ in 0..steps {
        let t = Instant::now();
        let scene_points = scene_cloud(&rig.cameras, &images, &config, &mut rng)?;
        let obs = observation(scene_points, &goal, DQuat::IDENTITY, &config, &mut rng)?;
        cloud_s += t.elapsed().as_secs_f64();
        voxel_count += obs.voxels.len();
    }
    println!(
        "cloud + voxelization: {:.2} ms per step ({hits} pixels hit, {} + {} points, {:.0} voxels of {} mm on average)",
        cloud_s / steps as f64 * 1e3,
        config.scene_points,
        config.goal_points,
        voxel_count as f64 / steps as f64,
        config.voxel_m * 1e3
    );
    Ok(())
}
