use glam::{DQuat, DVec3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use super::*;
use crate::geometry::camera::{Camera, CameraConfig, Paint, VisualModel};
use crate::geometry::mesh::TriMesh;
use crate::math::Pose;
use crate::scene::{Geom, Scene, Shape};

fn rng(seed: u64) -> StdRng {
    StdRng::seed_from_u64(seed)
}

fn cloud_of(points: &[[f32; 3]]) -> PointCloud {
    let mut c = PointCloud::default();
    for (i, p) in points.iter().enumerate() {
        c.push(*p, [0.1 * (i % 10) as f32, 0.5, 0.9], i % 3 == 0);
    }
    c
}

#[test]
fn back_projection_of_a_rendered_plane_recovers_the_plane() {
    // A floor tilted by 0.3 rad about x through (0, 0, 0.02), seen obliquely.
    let mut scene = Scene::new("plane");
    let origin = DVec3::new(0.0, 0.0, 0.02);
    let tilt = DQuat::from_rotation_x(0.3);
    scene.static_geoms.push(Geom::new(
        "floor",
        Shape::Plane,
        Pose::new(origin, tilt),
        1.0,
    ));
    let model = VisualModel::new(&scene).unwrap();
    let camera = Camera::new(CameraConfig {
        position_m: [0.3, -0.5, 0.6],
        focus_m: [0.0, 0.0, 0.0],
        up: [0.0, 0.0, 1.0],
        width_px: 80,
        height_px: 60,
        vertical_fov_rad: 0.9,
        max_depth_m: 10.0,
    })
    .unwrap();
    let image = model.render(&camera, &[]).unwrap();
    assert!(
        image.hits() > image.depth_m.len() / 2,
        "{} hits",
        image.hits()
    );
    let cloud = back_project(&camera, &image, &DepthNoiseConfig::default(), &mut rng(0)).unwrap();
    assert_eq!(cloud.len(), image.hits());
    let normal = tilt * DVec3::Z;
    let worst = cloud
        .points_m
        .iter()
        .map(|p| {
            (DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64) - origin)
                .dot(normal)
                .abs()
        })
        .fold(0.0, f64::max);
    assert!(worst < 1e-5, "farthest point {worst} m off the plane");
    assert!(cloud.goal.iter().all(|g| !g));

    // Depth noise (off by default) moves points off the plane when enabled.
    let noise = DepthNoiseConfig {
        enabled: true,
        ..DepthNoiseConfig::default()
    };
    let noisy = back_project(&camera, &image, &noise, &mut rng(0)).unwrap();
    assert_eq!(noisy.len(), cloud.len());
    assert_ne!(noisy.points_m, cloud.points_m);
}

#[test]
fn voxelization_counts_and_coordinates_of_a_hand_made_cloud() {
    let mut cloud = PointCloud::default();
    cloud.push([0.001, 0.001, 0.001], [1.0, 0.0, 0.0], false);
    cloud.push([-0.001, 0.0, 0.0], [0.0, 0.0, 1.0], false);
    cloud.push([0.002, 0.002, 0.002], [0.0, 1.0, 0.0], true);
    cloud.push([0.0301, 0.0, -0.0031], [0.2, 0.4, 0.6], true);
    let v = voxelize(&cloud, 0.003).unwrap();
    assert_eq!(v.coords, vec![[0, 0, 0], [-1, 0, 0], [10, 0, -2]]);
    assert_eq!(v.counts, vec![2, 1, 1]);
    assert_eq!(v.feature_row(0), &[0.5, 0.5, 0.0, 1.0, 0.5]);
    assert_eq!(v.feature_row(1), &[0.0, 0.0, 1.0, 1.0, 0.0]);
    assert_eq!(v.feature_row(2), &[0.2, 0.4, 0.6, 1.0, 1.0]);
    assert_eq!(v.centre_m(1), [-0.0015, 0.0015, 0.0015]);
    let (coords, features) = VoxelCloud::batch(&[&v, &v]);
    assert_eq!(coords.len(), 6);
    assert_eq!(coords[4], [1, -1, 0, 0]);
    assert_eq!(features.len(), 6 * VOXEL_FEATURES);
    // Out of the 16-bit coordinate range, or not finite: typed errors.
    let mut far = PointCloud::default();
    far.push([200.0, 0.0, 0.0], [0.0; 3], false);
    assert!(matches!(
        voxelize(&far, 0.003),
        Err(CloudError::OutOfRange { index: 0, .. })
    ));
    far.points_m[0] = [f32::NAN, 0.0, 0.0];
    assert!(matches!(
        voxelize(&far, 0.003),
        Err(CloudError::OutOfRange { .. })
    ));
    assert!(voxelize(&cloud, 0.0).is_err());
}

#[test]
fn augmentation_with_zero_probability_is_the_identity() {
    let cloud = cloud_of(&[[0.0, 0.1, 0.2], [0.3, -0.1, 0.05], [0.01, 0.02, 0.03]]);
    let mut out = cloud.clone();
    let mut r = rng(5);
    let applied = augment(&mut out, &AugmentConfig::off(), &mut r).unwrap();
    assert_eq!(applied, Applied::default());
    assert_eq!(out, cloud);
    // No random number was drawn either.
    assert_eq!(r.gen::<u64>(), rng(5).gen::<u64>());
}

#[test]
fn augmentation_is_deterministic_given_a_seed() {
    let points: Vec<[f32; 3]> = (0..2000)
        .map(|i| [i as f32 * 1e-4, (i % 7) as f32 * 0.01, 0.1])
        .collect();
    let cloud = cloud_of(&points);
    let always = AugmentConfig {
        translate_prob: 1.0,
        jitter_prob: 1.0,
        dropout_prob: 1.0,
        colour_prob: 1.0,
        colour_part_prob: 1.0,
        ..AugmentConfig::default()
    };
    let run = |seed| {
        let mut c = cloud.clone();
        augment(&mut c, &always, &mut rng(seed)).unwrap();
        c
    };
    assert_eq!(run(11), run(11));
    assert_ne!(run(11), run(12));
    assert!(run(11).len() <= cloud.len() && run(11).len() >= cloud.len() * 5 / 10);

    // Translation alone shifts every point by one vector inside ±translate_m.
    let translate = AugmentConfig {
        translate_prob: 1.0,
        ..AugmentConfig::off()
    };
    let mut c = cloud.clone();
    assert!(augment(&mut c, &translate, &mut rng(3)).unwrap().translate);
    let shift: Vec<f32> = (0..3)
        .map(|a| c.points_m[0][a] - cloud.points_m[0][a])
        .collect();
    assert!(shift.iter().all(|s| s.abs() <= 0.04 + 1e-6));
    for (p, q) in c.points_m.iter().zip(&cloud.points_m) {
        for a in 0..3 {
            assert!((p[a] - q[a] - shift[a]).abs() < 1e-6);
        }
    }
    // Jitter alone moves about 10 % of the points, each coordinate by at most the clip.
    let jitter = AugmentConfig {
        jitter_prob: 1.0,
        ..AugmentConfig::off()
    };
    let mut c = cloud.clone();
    augment(&mut c, &jitter, &mut rng(4)).unwrap();
    let moved = c
        .points_m
        .iter()
        .zip(&cloud.points_m)
        .filter(|(p, q)| p != q)
        .count();
    assert!((100..300).contains(&moved), "{moved} of 2000 moved");
    let most = c
        .points_m
        .iter()
        .zip(&cloud.points_m)
        .flat_map(|(p, q)| (0..3).map(move |a| (p[a] - q[a]).abs()))
        .fold(0.0f32, f32::max);
    assert!(most <= 0.015 + 1e-6);
    // Goal points stay untouched when asked.
    let scene_only = AugmentConfig {
        include_goal: false,
        ..always
    };
    let mut c = cloud.clone();
    augment(&mut c, &scene_only, &mut rng(6)).unwrap();
    let goal_before: Vec<_> = (0..cloud.len())
        .filter(|&i| cloud.goal[i])
        .map(|i| cloud.points_m[i])
        .collect();
    let goal_after: Vec<_> = (0..c.len())
        .filter(|&i| c.goal[i])
        .map(|i| c.points_m[i])
        .collect();
    assert_eq!(goal_before, goal_after);
}

#[test]
fn goal_points_lie_on_the_rotated_mesh_surface() {
    let half = DVec3::new(0.02, 0.03, 0.025);
    let mesh = TriMesh::cuboid(half);
    let goal = GoalCloud::sample(&mesh, 500, [0.9, 0.2, 0.1], &mut rng(1)).unwrap();
    assert_eq!(goal.points_object_m.len(), 500);
    let rotation = DQuat::from_axis_angle(DVec3::new(0.3, -1.0, 0.4).normalize(), 2.1);
    let position = DVec3::new(0.15, -0.2, 0.22);
    let cloud = goal.placed(rotation, position);
    assert_eq!(cloud.len(), 500);
    assert!(cloud.goal.iter().all(|&g| g));
    for p in &cloud.points_m {
        let world = DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        let local = rotation.inverse() * (world - position);
        let gap = (local.abs() - half).max_element();
        assert!(gap.abs() < 1e-6, "{local:?} is {gap} m off the box surface");
    }
    assert!(matches!(
        GoalCloud::sample(&TriMesh::default(), 10, [0.5; 3], &mut rng(1)),
        Err(CloudError::EmptyMesh)
    ));
    // Painted by side: each point carries its face's colour, wherever the goal turns it.
    let painted = goal.clone().with_paint(Paint::SixDirections);
    let cloud = painted.placed(rotation, position);
    for (p, rgb) in painted.points_object_m.iter().zip(&cloud.rgb) {
        assert_eq!(*rgb, Paint::SixDirections.colour([0.9, 0.2, 0.1], *p));
    }
    let mut colours = cloud.rgb.clone();
    colours.sort_by(|a, b| a.partial_cmp(b).unwrap());
    colours.dedup();
    assert_eq!(colours.len(), 6);
}

#[test]
fn crop_and_sample_are_exact_and_seeded() {
    let points: Vec<[f32; 3]> = (0..100).map(|i| [i as f32 * 0.01, 0.0, 0.0]).collect();
    let mut cloud = cloud_of(&points);
    cloud.crop([0.095, -1.0, -1.0], [0.495, 1.0, 1.0]);
    assert_eq!(cloud.len(), 40);
    assert_eq!(cloud.points_m[0], points[10]);
    let a = cloud.sample(25, &mut rng(2));
    assert_eq!(a, cloud.sample(25, &mut rng(2)));
    assert_eq!(a.len(), 25);
    let mut seen: Vec<u32> = a
        .points_m
        .iter()
        .map(|p| (p[0] * 100.0).round() as u32)
        .collect();
    seen.sort();
    seen.dedup();
    assert_eq!(seen.len(), 25, "without replacement");
    let padded = cloud.sample(100, &mut rng(2));
    assert_eq!(padded.len(), 100);
    assert_eq!(&padded.points_m[..40], &cloud.points_m[..]);
    assert!(PointCloud::default().sample(10, &mut rng(0)).is_empty());
}

#[test]
fn the_pipeline_gives_the_configured_sizes() {
    let mut scene = Scene::new("box");
    scene.static_geoms.push(Geom::new(
        "block",
        Shape::Box {
            half_extents_m: DVec3::new(0.05, 0.05, 0.05),
        },
        Pose::from_position(DVec3::new(0.1, 0.0, 0.05)),
        1.0,
    ));
    let model = VisualModel::new(&scene).unwrap();
    let template = CameraConfig {
        width_px: 64,
        height_px: 48,
        ..CameraConfig::default()
    };
    let cameras = Camera::paper_pair([0.1, 0.0, 0.0], &template).unwrap();
    let images: Vec<_> = cameras
        .iter()
        .map(|c| model.render(c, &[]).unwrap())
        .collect();
    let config = CloudConfig {
        scene_points: 500,
        goal_points: 200,
        ..CloudConfig::default()
    };
    let scene_points = scene_cloud(&cameras, &images, &config, &mut rng(0)).unwrap();
    assert_eq!(scene_points.len(), 500);
    let goal = GoalCloud::sample(
        &TriMesh::cuboid(DVec3::splat(0.025)),
        200,
        [1.0, 0.0, 0.0],
        &mut rng(0),
    )
    .unwrap();
    let run = |seed| {
        observation(
            scene_points.clone(),
            &goal,
            DQuat::IDENTITY,
            &config,
            &mut rng(seed),
        )
        .unwrap()
    };
    let obs = run(9);
    assert!(obs.cloud.len() <= 700 && obs.cloud.len() > 350);
    assert!(!obs.voxels.is_empty());
    assert_eq!(
        obs.voxels.counts.iter().sum::<u32>() as usize,
        obs.cloud.len()
    );
    assert_eq!(run(9).voxels, obs.voxels);
    assert!(scene_cloud(&cameras, &images[..1], &config, &mut rng(0)).is_err());
}

#[test]
fn configs_reject_unknown_fields_and_bad_values() {
    assert!(serde_json::from_str::<CloudConfig>(r#"{"voxel_size": 0.003}"#).is_err());
    let partial: CloudConfig =
        serde_json::from_str(r#"{"voxel_m": 0.005, "augment": {"translate_prob": 0.0}}"#).unwrap();
    assert_eq!(partial.voxel_m, 0.005);
    assert_eq!(partial.augment.translate_prob, 0.0);
    assert_eq!(partial.augment.jitter_prob, 0.4);
    partial.validate().unwrap();
    let bad = [
        CloudConfig {
            voxel_m: -1.0,
            ..CloudConfig::default()
        },
        CloudConfig {
            crop_min_m: [1.0, 0.0, 0.0],
            crop_max_m: [0.0, 1.0, 1.0],
            ..CloudConfig::default()
        },
        CloudConfig {
            augment: AugmentConfig {
                dropout_prob: 1.5,
                ..AugmentConfig::default()
            },
            ..CloudConfig::default()
        },
        CloudConfig {
            depth_noise: DepthNoiseConfig {
                std_m: f64::NAN,
                ..DepthNoiseConfig::default()
            },
            ..CloudConfig::default()
        },
    ];
    for config in bad {
        assert!(matches!(
            config.validate(),
            Err(CloudError::InvalidConfig(_))
        ));
    }
}

#[test]
fn a_non_finite_depth_and_blind_settings_are_errors() {
    let camera = Camera::new(CameraConfig {
        width_px: 4,
        height_px: 3,
        ..CameraConfig::default()
    })
    .unwrap();
    let mut image = RgbdImage::empty(4, 3);
    image.depth_m[5] = f32::NAN;
    let err = back_project(&camera, &image, &DepthNoiseConfig::default(), &mut rng(0)).unwrap_err();
    assert!(
        matches!(err, CloudError::NonFiniteDepth { u: 1, v: 1, .. }),
        "{err}"
    );
    for (config, want) in [
        (
            CloudConfig {
                scene_points: 0,
                ..CloudConfig::default()
            },
            "scene_points",
        ),
        (
            CloudConfig {
                goal_points: 0,
                ..CloudConfig::default()
            },
            "goal_points",
        ),
        (
            CloudConfig {
                voxel_m: 1e-5,
                ..CloudConfig::default()
            },
            "beyond the sparse index",
        ),
    ] {
        let err = config.validate().unwrap_err().to_string();
        assert!(err.contains(want), "{err}");
    }
    assert!(CloudConfig::default().validate().is_ok());
}
