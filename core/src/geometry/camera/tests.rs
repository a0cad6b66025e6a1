use glam::{DQuat, DVec3};

use super::*;
use crate::geometry::mesh::TriMesh;
use crate::math::Pose;
use crate::scene::{Body, FreeJoint, Geom, Inertial, Joint, Scene, Shape};

/// A scene with one loose body holding `shape`, placed at the world origin.
pub(crate) fn one_body(shape: Shape) -> Scene {
    let mut scene = Scene::new("one");
    scene.add_body(Body {
        name: "thing".into(),
        parent: None,
        pose_in_parent: Pose::IDENTITY,
        joint: Joint::Free(FreeJoint {
            name: "thing_free".into(),
            damping: 0.0,
        }),
        geoms: vec![Geom::new("thing_geom", shape, Pose::IDENTITY, 1.0)],
        inertial: Inertial {
            mass_kg: 1.0,
            com_m: DVec3::ZERO,
            principal_inertia_kg_m2: DVec3::splat(0.01),
            principal_axes: DQuat::IDENTITY,
        },
        sites: Vec::new(),
    });
    scene
}

/// A camera at `position` looking at the origin, odd resolution so the centre pixel's ray is
/// the optical axis.
pub(crate) fn camera_at(position: [f64; 3], up: [f64; 3]) -> Camera {
    Camera::new(CameraConfig {
        position_m: position,
        focus_m: [0.0; 3],
        up,
        width_px: 65,
        height_px: 49,
        vertical_fov_rad: 0.8,
        max_depth_m: 5.0,
    })
    .unwrap()
}

fn centre_depth(image: &RgbdImage) -> f32 {
    image.depth_m[image.index(image.width_px / 2, image.height_px / 2)]
}

#[test]
fn primitives_give_the_analytic_depth_at_the_centre_pixel() {
    let at = [0.3, -0.4, 0.5]; // |at| = 0.7071
    let dist = DVec3::from_array(at).length();
    // A ball seen along a diagonal: the axis ray stops at distance − radius.
    let model = VisualModel::new(&one_body(Shape::Sphere { radius_m: 0.05 })).unwrap();
    let image = model
        .render(&camera_at(at, [0.0, 0.0, 1.0]), &[Pose::IDENTITY])
        .unwrap();
    let got = centre_depth(&image) as f64;
    assert!(
        (got - (dist - 0.05)).abs() < 1e-6,
        "depth {got}, want {}",
        dist - 0.05
    );
    // A box face seen head-on: z-depth is constant over the face.
    let model = VisualModel::new(&one_body(Shape::Box {
        half_extents_m: DVec3::new(0.04, 0.05, 0.06),
    }))
    .unwrap();
    let image = model
        .render(
            &camera_at([0.0, 0.0, 0.8], [0.0, 1.0, 0.0]),
            &[Pose::IDENTITY],
        )
        .unwrap();
    assert!((centre_depth(&image) as f64 - 0.74).abs() < 1e-6);
    let face = image.depth_m.iter().filter(|&&d| d > 0.0);
    assert!(face.clone().all(|&d| (d as f64 - 0.74).abs() < 1e-6));
    // The face spans 0.08 × 0.10 m at 0.74 m: about that many pixels.
    let f = camera_at([0.0, 0.0, 0.8], [0.0, 1.0, 0.0]).focal_px();
    let expected = (0.08 * f / 0.74) * (0.10 * f / 0.74);
    let hits = image.hits() as f64;
    assert!(
        (hits - expected).abs() < 0.1 * expected,
        "{hits} px vs {expected}"
    );
    // A capsule along z seen from above (its end ball) and from the side (its cylinder).
    let capsule = VisualModel::new(&one_body(Shape::Capsule {
        radius_m: 0.02,
        half_length_m: 0.05,
    }))
    .unwrap();
    let top = capsule
        .render(
            &camera_at([0.0, 0.0, 0.6], [0.0, 1.0, 0.0]),
            &[Pose::IDENTITY],
        )
        .unwrap();
    assert!((centre_depth(&top) as f64 - 0.53).abs() < 1e-6);
    let side = capsule
        .render(
            &camera_at([0.5, 0.0, 0.0], [0.0, 0.0, 1.0]),
            &[Pose::IDENTITY],
        )
        .unwrap();
    assert!((centre_depth(&side) as f64 - 0.48).abs() < 1e-6);
}

#[test]
fn poses_move_the_picture_and_meshes_match_primitives() {
    let half = DVec3::new(0.03, 0.04, 0.05);
    let scene = one_body(Shape::Box {
        half_extents_m: half,
    });
    let primitive = VisualModel::new(&scene).unwrap();
    let mut meshed = VisualModel::new(&scene).unwrap();
    meshed
        .set_body_mesh(0, &TriMesh::cuboid(half), None)
        .unwrap();
    assert_eq!(meshed.parts().len(), 1);
    assert_eq!(meshed.body_colour(0), primitive.body_colour(0));
    let camera = camera_at([0.35, 0.25, 0.3], [0.0, 0.0, 1.0]);
    let pose = Pose::new(
        DVec3::new(0.02, -0.01, 0.03),
        DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 0.5).normalize(), 0.9),
    );
    let a = primitive.render(&camera, &[pose]).unwrap();
    let b = meshed.render(&camera, &[pose]).unwrap();
    let differ = a
        .depth_m
        .iter()
        .zip(&b.depth_m)
        .filter(|(x, y)| (**x - **y).abs() > 1e-5)
        .count();
    // f32 mesh vs f64 box: only silhouette pixels may flip.
    assert!(
        differ <= a.hits() / 50,
        "{differ} of {} pixels differ",
        a.hits()
    );
    // Moving the body moves the image: the posed render differs from the rest render.
    let rest = primitive.render(&camera, &[Pose::IDENTITY]).unwrap();
    assert_ne!(rest.depth_m, a.depth_m);
    // A back-projected hit lies on the posed box surface.
    let k = a.depth_m.iter().position(|&d| d > 0.0).unwrap();
    let (u, v) = ((k % 65) as f64 + 0.5, (k / 65) as f64 + 0.5);
    let local = pose
        .inverse()
        .transform_point(camera.back_project(u, v, a.depth_m[k] as f64));
    let outside = (local.abs() - half).max_element();
    assert!(outside.abs() < 1e-5, "{local:?}");
}

#[test]
fn images_do_not_depend_on_the_thread_count() {
    let scene = one_body(Shape::Capsule {
        radius_m: 0.03,
        half_length_m: 0.04,
    });
    let model = VisualModel::new(&scene).unwrap();
    let camera = camera_at([0.2, 0.3, 0.25], [0.0, 0.0, 1.0]);
    let pose = Pose::new(DVec3::new(0.01, 0.0, 0.0), DQuat::from_rotation_x(0.4));
    let many = model.render(&camera, &[pose]).unwrap();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| model.render(&camera, &[pose]).unwrap());
    assert_eq!(many, one);
    assert!(many.hits() > 100);
}

#[test]
fn projection_inverts_back_projection() {
    let camera = camera_at([0.4, -0.3, 0.6], [0.0, 0.0, 1.0]);
    for (u, v, d) in [(0.0, 0.0, 0.5), (10.3, 40.7, 1.2), (64.9, 48.9, 0.1)] {
        let p = camera.back_project(u, v, d);
        let (u2, v2, d2) = camera.project(p).unwrap();
        assert!((u - u2).abs() < 1e-9 && (v - v2).abs() < 1e-9 && (d - d2).abs() < 1e-12);
    }
    assert!(
        camera.project(DVec3::new(0.8, -0.6, 1.2)).is_none(),
        "behind the camera"
    );
    // Image up is world up: a point above the focus projects above the centre (smaller v).
    let (_, v, _) = camera.project(DVec3::new(0.0, 0.0, 0.05)).unwrap();
    assert!(v < 24.5);
}

#[test]
fn paper_cameras_sit_beside_the_palm_and_look_down_at_it() {
    let anchor = [0.1, 0.0, 0.0];
    let [a, b] = Camera::paper_pair(anchor, &CameraConfig::default()).unwrap();
    let close = |p: DVec3, q: [f64; 3]| (p - DVec3::from_array(q)).length() < 1e-12;
    assert!(close(a.position_m(), [0.1, -0.6, 0.8]));
    assert!(close(b.position_m(), [0.1, 0.45, 0.8]));
    assert_eq!(a.config().focus_m, [0.1, -0.08, 0.15]);
    assert_eq!(b.config().focus_m, [0.1, 0.045, 0.15]);
    for c in [&a, &b] {
        assert!(c.forward().z < -0.7, "looks down: {:?}", c.forward());
        assert_eq!((c.width_px(), c.height_px()), (320, 240));
    }
    // The default camera is the first paper camera around the default anchor.
    let default = Camera::new(CameraConfig::default()).unwrap();
    let [first, _] = Camera::paper_pair(DEFAULT_PAPER_ANCHOR_M, &CameraConfig::default()).unwrap();
    assert_eq!(default, first);
}

#[test]
fn bad_configs_and_inputs_are_typed_errors() {
    let bad = [
        CameraConfig {
            width_px: 0,
            ..CameraConfig::default()
        },
        CameraConfig {
            vertical_fov_rad: 3.2,
            ..CameraConfig::default()
        },
        CameraConfig {
            focus_m: CameraConfig::default().position_m,
            ..CameraConfig::default()
        },
        CameraConfig {
            up: [0.0, 0.0, 0.0],
            ..CameraConfig::default()
        },
        CameraConfig {
            max_depth_m: f64::NAN,
            ..CameraConfig::default()
        },
    ];
    for config in bad {
        assert!(matches!(
            Camera::new(config),
            Err(CameraError::InvalidConfig(_))
        ));
    }
    let toml_like = r#"{"width_px": 64, "fov": 1.0}"#;
    assert!(
        serde_json::from_str::<CameraConfig>(toml_like).is_err(),
        "unknown field"
    );
    let partial: CameraConfig = serde_json::from_str(r#"{"width_px": 64}"#).unwrap();
    assert_eq!(partial.height_px, 240);

    let mut model = VisualModel::new(&one_body(Shape::Sphere { radius_m: 0.1 })).unwrap();
    let camera = Camera::new(CameraConfig::default()).unwrap();
    assert!(matches!(
        model.render(&camera, &[]),
        Err(CameraError::WrongPoseCount {
            expected: 1,
            got: 0
        })
    ));
    assert!(matches!(
        model.set_body_mesh(3, &TriMesh::cuboid(DVec3::ONE), None),
        Err(CameraError::UnknownBody { .. })
    ));
    assert!(matches!(
        model.set_body_mesh(0, &TriMesh::default(), None),
        Err(CameraError::BadMesh { .. })
    ));
    assert!(matches!(
        render_points(&camera, &[[0.0; 3]], &[], 0.01),
        Err(CameraError::WrongColourCount { .. })
    ));
}

#[test]
fn colours_come_from_geoms_or_the_scheme() {
    let mut scene = one_body(Shape::Sphere { radius_m: 0.05 });
    let scheme = ColourScheme {
        ambient: 1.0,
        ..ColourScheme::default()
    };
    let model = VisualModel::with_colours(&scene, scheme.clone()).unwrap();
    assert_eq!(model.body_colour(0), Some(scheme.free_body_colour("thing")));
    scene.bodies[0].geoms[0].rgb = Some([0.0, 1.0, 0.2]);
    let model = VisualModel::with_colours(&scene, scheme).unwrap();
    let image = model
        .render(
            &camera_at([0.0, 0.0, 0.5], [0.0, 1.0, 0.0]),
            &[Pose::IDENTITY],
        )
        .unwrap();
    // Flat shading (ambient 1): exactly the geom's colour.
    assert_eq!(image.rgb[image.index(32, 24)], [0, 255, 51]);
    assert_eq!(image.part[image.index(32, 24)], 0);
    assert_eq!(image.part[0], RgbdImage::NO_HIT);
    assert_eq!(image.rgb[0], [0, 0, 0]);
}

#[test]
fn six_direction_paint_tells_a_cubes_faces_apart() {
    let cube = one_body(Shape::Box {
        half_extents_m: DVec3::splat(0.03),
    });
    let scheme = ColourScheme {
        ambient: 1.0,
        ..ColourScheme::default()
    };
    // Looking down the diagonal: three faces in view.
    let camera = camera_at([0.3, 0.3, 0.3], [0.0, 0.0, 1.0]);
    let colours_seen = |model: &VisualModel, rotation: DQuat| {
        let pose = Pose {
            position_m: DVec3::ZERO,
            rotation,
        };
        let image = model.render(&camera, &[pose]).unwrap();
        let mut seen: Vec<[u8; 3]> = (0..image.rgb.len())
            .filter(|&i| image.part[i] == 0)
            .map(|i| image.rgb[i])
            .collect();
        seen.sort();
        seen.dedup();
        seen
    };
    let mut model = VisualModel::with_colours(&cube, scheme).unwrap();
    let quarter_turn = DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2);
    let solid = colours_seen(&model, DQuat::IDENTITY);
    assert_eq!(solid.len(), 1, "{solid:?}");
    // A solid cube looks the same after a quarter turn.
    assert_eq!(colours_seen(&model, quarter_turn), solid);
    model.set_body_paint(0, Paint::SixDirections).unwrap();
    let painted = colours_seen(&model, DQuat::IDENTITY);
    let to_u8 = |c: [f32; 3]| c.map(|v| (f64::from(v) * 255.0).round() as u8);
    let mut expected: Vec<[u8; 3]> = [0, 2, 4].map(|i| to_u8(SIX_DIRECTION_RGB[i])).to_vec();
    expected.sort();
    assert_eq!(painted, expected, "+x, +y and +z faces in view");
    // A quarter turn about z brings −x into view instead of +y: the poses now differ.
    assert_ne!(colours_seen(&model, quarter_turn), painted);
    assert!(model.set_body_paint(3, Paint::SixDirections).is_err());
}

#[test]
fn point_splats_keep_the_nearest_point() {
    let camera = camera_at([0.0, 0.0, 1.0], [0.0, 1.0, 0.0]);
    let points = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.5], [5.0, 0.0, 0.0]];
    let rgb = [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]];
    let image = render_points(&camera, &points, &rgb, 0.01).unwrap();
    let k = image.index(32, 24);
    assert_eq!(image.part[k], 1);
    assert_eq!(image.rgb[k], [0, 0, 255]);
    assert!((image.depth_m[k] - 0.5).abs() < 1e-6);
    assert!(!image.part.contains(&2), "off-screen point drawn");
}
