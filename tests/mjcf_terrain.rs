//! MJCF height-field terrain (issue 40) on both engines: `<hfield>` with an inline elevation is
//! read as MuJoCo reads it (normalized, scaled by `size[2]`, the attribute's first row at +y),
//! and bodies dropped on it come to rest on the surface the scene describes, on every backend.
//! The fixture `mjcf_terrain.xml` is this project's own: a plateau at +y, a ramp, low ground.

mod common;

use std::path::Path;

use common::{backends, build};
use inhand::assets::mjcf::import::{scene_from_mjcf, scene_from_mjcf_file, MjcfImportOptions};
use inhand::assets::mjcf::scene_to_mjcf;
use inhand::core::scene::Shape;
use inhand::core::Scene;

fn terrain() -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/tests/fixtures/mjcf_terrain.xml");
    scene_from_mjcf_file(&path, &MjcfImportOptions::default(), None).expect("terrain imports")
}

fn field_of(scene: &Scene) -> &inhand::core::scene::HeightField {
    match &scene.static_geoms[0].shape {
        Shape::HeightField(field) => field,
        other => panic!("the terrain is {other:?}"),
    }
}

#[test]
fn an_hfield_is_read_as_mujoco_reads_it_and_survives_export() {
    let scene = terrain();
    let field = field_of(&scene);
    assert_eq!((field.nrow, field.ncol), (5, 4));
    assert_eq!(field.half_extents_m, [1.0, 1.0]);
    // Normalized to [0, 1] × 0.4 m; the plateau (listed first) is the scene's last rows (+y).
    assert_eq!(field.point(4, 0).z, 0.4);
    assert_eq!(field.point(3, 2).z, 0.4);
    assert_eq!(field.point(0, 3).z, 0.0);
    assert_eq!(field.point(4, 0).y, 1.0);
    // Export and import again: the same grid (MuJoCo's layout both ways).
    let xml = scene_to_mjcf(&scene).unwrap();
    let again = scene_from_mjcf(&xml, &MjcfImportOptions::default(), None).unwrap();
    let back = field_of(&again);
    assert_eq!((back.nrow, back.ncol), (5, 4));
    for (a, b) in field.heights_m.iter().zip(&back.heights_m) {
        assert!((a - b).abs() < 1e-12, "{a} vs {b}");
    }
    let lift = again.static_geoms[0].pose.position_m.z - scene.static_geoms[0].pose.position_m.z;
    assert!(lift.abs() < 1e-12, "the exported terrain moved by {lift} m");
}

/// Bodies let go 2 cm above the surface, after 2 s: where they rest (height error, m, and
/// horizontal drift, m) on each backend, and how far apart the engines put them.
///
/// Measured (this machine): the balls rest within 0.1 mm (Rapier) and 0.4 mm (MuJoCo, its soft
/// contact) of the surface and do not move sideways; the engines put them 0.3 mm apart. MuJoCo's
/// box rocks on the field's prisms after it lands and slides 3.5 cm in 2 s (Rapier's rests at
/// once, 0.4 mm of slide), so the box gets the looser bounds.
#[test]
fn bodies_rest_on_the_terrain_on_every_backend() {
    let scene = terrain();
    let body = |name: &str| scene.bodies.iter().position(|b| b.name == name).unwrap();
    // Geom origin at z = −0.1: the plateau at 0.3 m, the low ground at −0.1 m. Bounds on the
    // height error and the slide, m.
    let expected = [
        ("high_ball", 0.3 + 0.05, 2e-3, 0.005),
        ("low_ball", -0.1 + 0.05, 2e-3, 0.005),
        ("crate", 0.3 + 0.04, 5e-3, 0.05),
    ];
    let mut rest = Vec::new();
    for backend in backends() {
        let mut sim = build(backend, &scene);
        let steps = (2.0 / sim.scene().options.control_period_s()).round() as usize;
        for _ in 0..steps {
            sim.step()
                .unwrap_or_else(|e| panic!("terrain on {backend}: {e}"));
        }
        let mut here = Vec::new();
        for (name, z, height_bound, slide_bound) in expected {
            let start = scene.bodies[body(name)].pose_in_parent.position_m;
            let p = sim.body_pose(body(name)).position_m;
            let slide = ((p.x - start.x).powi(2) + (p.y - start.y).powi(2)).sqrt();
            println!(
                "{backend}: {name} height error {:+.4} m, slide {slide:.4} m",
                p.z - z
            );
            assert!(
                (p.z - z).abs() < height_bound,
                "{backend}: {name} rests at z = {:.4} m, the surface says {z:.4} m",
                p.z
            );
            assert!(slide < slide_bound, "{backend}: {name} slid {slide:.4} m");
            here.push(p);
        }
        rest.push(here);
    }
    if let [a, b] = &rest[..] {
        for ((name, _, height_bound, slide_bound), (pa, pb)) in expected.iter().zip(a.iter().zip(b))
        {
            let gap = (*pa - *pb).length();
            println!("{name}: the engines rest {gap:.4} m apart");
            assert!(
                gap < height_bound + slide_bound,
                "{name}: the engines rest {gap:.4} m apart"
            );
        }
    }
}

#[test]
fn bad_hfields_are_errors_naming_the_attribute() {
    let model = |hfield: &str, geom: &str| {
        format!(r#"<mujoco><asset>{hfield}</asset><worldbody>{geom}</worldbody></mujoco>"#)
    };
    let geom = r#"<geom type="hfield" hfield="h"/>"#;
    let cases = [
        (
            r#"<hfield name="h" nrow="2" ncol="2" size="1 1 1 0" elevation="0 1 2"/>"#,
            geom,
            "3 values for 2 × 2",
        ),
        (
            r#"<hfield name="h" nrow="1" ncol="2" size="1 1 1 0"/>"#,
            geom,
            "at least 2",
        ),
        (
            r#"<hfield name="h" file="no_such_terrain.png" size="1 1 1 0"/>"#,
            geom,
            "cannot read",
        ),
        (
            r#"<hfield name="h" file="t.png" nrow="2" ncol="2" size="1 1 1 0"/>"#,
            geom,
            "not both",
        ),
        (
            r#"<hfield name="h" nrow="2" ncol="2" size="1 0 1 0"/>"#,
            geom,
            "must be positive",
        ),
        (
            r#"<hfield name="h" nrow="2" ncol="2" size="1 1 1 0"/>"#,
            r#"<geom type="hfield" hfield="other"/>"#,
            "other",
        ),
        (
            r#"<hfield name="h" nrow="2" ncol="2" size="1 1 1 0"/>"#,
            r#"<body><freejoint/><geom type="hfield" hfield="h"/></body>"#,
            "only be static",
        ),
    ];
    for (hfield, geom, want) in cases {
        let err = scene_from_mjcf(&model(hfield, geom), &MjcfImportOptions::default(), None)
            .expect_err(hfield)
            .to_string();
        assert!(err.contains(want), "{hfield} {geom}: {err}");
        assert!(
            err.contains("line"),
            "{hfield}: the error names no line: {err}"
        );
    }
}

/// Elevation files as MuJoCo 3.17 reads them (measured through its Python bindings on the same
/// bytes): a PNG's rows run from +y down, like the inline attribute; the binary format's rows
/// (little-endian `i32 nrow, i32 ncol`, then `f32`s) from −y up, as MuJoCo stores them; both
/// are normalized to [0, 1]. A PNG of grey levels 50 … 200 written `[[50 100 125] [150 175
/// 200]]` and a binary file of `0 1 2 / 3 4 6` give MuJoCo's `hfield_data` `[0.667 0.833 1 0
/// 0.333 0.5]` and `[0 0.167 0.333 0.5 0.667 1]`. A colour PNG's elevation is its red channel.
#[test]
fn elevation_files_are_read_as_mujoco_reads_them() {
    let dir = std::env::temp_dir().join(format!("inhand_hfield_{}", std::process::id()));
    let meshes = dir.join("terrain");
    std::fs::create_dir_all(&meshes).unwrap();
    image::GrayImage::from_raw(3, 2, vec![50, 100, 125, 150, 175, 200])
        .unwrap()
        .save(meshes.join("grey.png"))
        .unwrap();
    // Red carries the elevation; green and blue would give it reversed or flat.
    let rgb: Vec<u8> = [50u8, 100, 125, 150, 175, 200]
        .iter()
        .flat_map(|&v| [v, 255 - v, 30])
        .collect();
    image::RgbImage::from_raw(3, 2, rgb)
        .unwrap()
        .save(meshes.join("colour.png"))
        .unwrap();
    let mut binary = Vec::new();
    binary.extend_from_slice(&2i32.to_le_bytes());
    binary.extend_from_slice(&3i32.to_le_bytes());
    for v in [0f32, 1.0, 2.0, 3.0, 4.0, 6.0] {
        binary.extend_from_slice(&v.to_le_bytes());
    }
    std::fs::write(meshes.join("field.bin"), &binary).unwrap();
    std::fs::write(meshes.join("short.bin"), &binary[..20]).unwrap();
    let load = |file: &str| {
        let path = dir.join("model.xml");
        std::fs::write(
            &path,
            format!(
                r#"<mujoco><compiler meshdir="terrain"/><asset><hfield name="h" file="{file}" size="1 1 2 0"/></asset><worldbody><geom type="hfield" hfield="h"/></worldbody></mujoco>"#
            ),
        )
        .unwrap();
        scene_from_mjcf_file(&path, &MjcfImportOptions::default(), None)
            .map(|scene| field_of(&scene).heights_m.clone())
            .map_err(|e| e.to_string())
    };
    let mujoco_png = [0.6667, 0.8333, 1.0, 0.0, 0.3333, 0.5];
    let mujoco_bin = [0.0, 0.1667, 0.3333, 0.5, 0.6667, 1.0];
    for (file, want) in [
        ("grey.png", mujoco_png),
        ("colour.png", mujoco_png),
        ("field.bin", mujoco_bin),
    ] {
        let heights = load(file).unwrap_or_else(|e| panic!("{file}: {e}"));
        for (h, w) in heights.iter().zip(want) {
            // size[2] = 2 m scales MuJoCo's normalized data.
            assert!(
                (h - 2.0 * w).abs() < 1e-3,
                "{file}: {heights:?} vs {want:?}"
            );
        }
    }
    let err = load("short.bin").expect_err("short");
    assert!(err.contains("short.bin") && err.contains("line 1"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
