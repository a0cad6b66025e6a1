//! Set-level tests: the whole pipeline on small sets.

use std::path::PathBuf;

use glam::DVec3;
use inhand_core::inertia::{inertial_from_geoms, shape_mass_properties};
use inhand_core::math::Pose;
use inhand_core::scene::{Geom, Shape};
use rand::SeedableRng;

use super::decompose::cache_entry_path;
use super::mesh_io::{write_obj, write_stl_binary};
use super::*;
use crate::scenes::{hand_scene, HandSceneConfig};

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("inhand-objects-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn hull_volume(o: &Object) -> f64 {
    o.hulls()
        .into_iter()
        .map(|h| shape_mass_properties(&Shape::ConvexHull(h)).map_or(0.0, |p| p.volume_m3))
        .sum()
}

#[test]
fn egad_set_has_paper_scaling_closed_meshes_and_fitting_hulls() {
    let set = ObjectSet::generate_with(&SetConfig::fast(SetKind::Egad, 10, 3), None).unwrap();
    assert_eq!(set.objects.len(), 10);
    assert_eq!(set.base_shapes().len(), 2);
    for o in &set.objects {
        assert!(
            (0.05..=0.08).contains(&o.longest_side_m),
            "{}",
            o.longest_side_m
        );
        assert!((0.05..=0.15).contains(&o.mass_kg));
        let mesh = o.mesh();
        mesh.validate_closed_manifold().unwrap();
        assert!((mesh.longest_side_m() - o.longest_side_m).abs() < 1e-12);
        // Every hull is outward (positive volume) and the compound covers the mesh volume
        // without grossly exceeding it.
        for h in o.hulls() {
            let p = shape_mass_properties(&Shape::ConvexHull(h)).unwrap();
            assert!(p.volume_m3 > 0.0);
        }
        let ratio = hull_volume(o) / o.mesh_volume_m3();
        assert!(
            (0.85..1.6).contains(&ratio),
            "{}: hull/mesh volume {ratio}",
            o.name
        );
        let spec = o.to_object_spec(Pose::IDENTITY);
        assert!(spec
            .shapes
            .iter()
            .all(|(s, _)| matches!(s, Shape::ConvexHull(_))));
        let geoms: Vec<Geom> = spec
            .shapes
            .iter()
            .map(|(s, p)| Geom::new("g", s.clone(), *p, 1.0))
            .collect();
        let inertial = inertial_from_geoms(&geoms, spec.mass_kg, 0.01);
        assert!(inertial.principal_inertia_kg_m2.min_element() > 0.0);
        // The mesh frame is centred on the volume centroid: the hull COM is close to it.
        assert!(
            inertial.com_m.length() < 0.1 * o.longest_side_m,
            "{:?}",
            inertial.com_m
        );
    }
    // The objects drop into a hand scene that validates.
    let mut config = HandSceneConfig::palm_up_with_cube();
    config.object =
        Some(set.objects[0].to_object_spec(Pose::from_position(DVec3::new(0.0, 0.0, 0.2))));
    hand_scene(&config).validate().unwrap();
    // Surface points lie within the object's bounds.
    let pts = set.objects[0].surface_points(200, &mut rand::rngs::StdRng::seed_from_u64(1));
    assert_eq!(pts.len(), 200);
    assert!(pts
        .iter()
        .all(|p| p.abs().max_element() <= set.objects[0].longest_side_m));
}

#[test]
fn same_seed_same_set() {
    let a = ObjectSet::generate_with(&SetConfig::fast(SetKind::Egad, 5, 9), None).unwrap();
    let b = ObjectSet::generate_with(&SetConfig::fast(SetKind::Egad, 5, 9), None).unwrap();
    let c = ObjectSet::generate_with(&SetConfig::fast(SetKind::Egad, 5, 10), None).unwrap();
    assert_eq!(a.objects[0].base.mesh, b.objects[0].base.mesh);
    assert_eq!(a.objects[0].base.hulls, b.objects[0].base.hulls);
    let scales = |s: &ObjectSet| {
        s.objects
            .iter()
            .map(|o| o.longest_side_m)
            .collect::<Vec<_>>()
    };
    assert_eq!(scales(&a), scales(&b));
    assert_ne!(a.objects[0].base.mesh, c.objects[0].base.mesh);
}

#[test]
fn warm_cache_skips_work_and_a_corrupt_entry_is_recomputed() {
    let dir = temp_dir("cache");
    let config = SetConfig::fast(SetKind::Egad, 4, 21);
    let cold = ObjectSet::generate_with(&config, Some(&dir)).unwrap();
    assert_eq!(cold.stats.decompositions_computed, cold.stats.shapes);
    assert!(cold.stats.meshes_built > 0);
    let warm = ObjectSet::generate_with(&config, Some(&dir)).unwrap();
    assert_eq!(warm.stats.decompositions_computed, 0);
    assert_eq!(warm.stats.decompositions_cached, warm.stats.shapes);
    assert_eq!(warm.stats.meshes_built, 0);
    assert_eq!(warm.objects[0].base.hulls, cold.objects[0].base.hulls);
    assert_eq!(warm.objects[0].base.mesh, cold.objects[0].base.mesh);

    // Truncate the decomposition entry: the next run must not trust it.
    let cache = cache::DiskCache::new(&dir).unwrap();
    let entry = cache_entry_path(&cache, &cold.objects[0].base.mesh, &config.decomposition);
    let bytes = std::fs::read(&entry).unwrap();
    std::fs::write(&entry, &bytes[..bytes.len() / 2]).unwrap();
    let again = ObjectSet::generate_with(&config, Some(&dir)).unwrap();
    assert_eq!(again.stats.decompositions_computed, 1);
    assert_eq!(again.objects[0].base.hulls, cold.objects[0].base.hulls);
    // ... and the rewritten entry is good again.
    let last = ObjectSet::generate_with(&config, Some(&dir)).unwrap();
    assert_eq!(last.stats.decompositions_computed, 0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn daily_set_names_classes_and_uses_ycb_scaling() {
    let set = ObjectSet::generate_with(&SetConfig::fast(SetKind::Daily, 12, 1), None).unwrap();
    assert_eq!(set.objects.len(), 12);
    let bases = set.base_shapes();
    let classes: Vec<&str> = bases.iter().map(|b| b.class.as_str()).collect();
    assert_eq!(classes, ["box", "can", "ball"]);
    assert!(set.objects[0].name.starts_with("box_000_v"));
    for o in &set.objects {
        assert!((0.05..=0.12).contains(&o.longest_side_m));
        assert!(!o.base.hulls.is_empty());
    }
}

#[test]
fn folder_loads_obj_and_stl_and_skips_bad_files_with_reasons() {
    let dir = temp_dir("folder");
    std::fs::create_dir_all(dir.join("003_cracker_box/google_16k")).unwrap();
    let tetra = inhand_core::geometry::TriMesh::new(
        vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z],
        vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    );
    let mut obj = Vec::new();
    write_obj(&mut obj, &tetra).unwrap();
    std::fs::write(dir.join("003_cracker_box/google_16k/textured.obj"), &obj).unwrap();
    let mut stl = Vec::new();
    write_stl_binary(&mut stl, &tetra).unwrap();
    std::fs::write(dir.join("wedge.stl"), &stl).unwrap();
    std::fs::write(dir.join("empty.obj"), "").unwrap();
    std::fs::write(dir.join("garbage.obj"), "v 1 2\nf 1 2 3\n").unwrap();
    let mut open = tetra.clone();
    open.triangles.pop();
    let mut open_obj = Vec::new();
    write_obj(&mut open_obj, &open).unwrap();
    std::fs::write(dir.join("open.obj"), &open_obj).unwrap();

    let set = ObjectSet::load_folder(&dir).unwrap();
    let names: Vec<&str> = set.objects.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(names, ["wedge_v0", "003_cracker_box_v0"]);
    let mut skipped: Vec<&str> = set.skipped.iter().map(|s| s.name.as_str()).collect();
    skipped.sort();
    assert_eq!(skipped, ["empty", "garbage", "open"]);
    assert!(set.skipped.iter().all(|s| !s.reason.is_empty()));
    for o in &set.objects {
        assert!((0.05..=0.12).contains(&o.longest_side_m));
        // A tetrahedron is its own hull: the compound volume matches the mesh.
        let ratio = hull_volume(o) / o.mesh_volume_m3();
        assert!((0.9..1.1).contains(&ratio), "{ratio}");
    }
    // A folder with nothing usable is an error, not a panic.
    let bad = temp_dir("folder-bad");
    std::fs::create_dir_all(&bad).unwrap();
    std::fs::write(bad.join("x.stl"), [1u8, 2, 3]).unwrap();
    assert!(matches!(
        ObjectSet::load_folder(&bad),
        Err(ObjectsError::Empty(_))
    ));
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::remove_dir_all(&bad).unwrap();
}

/// Visual check: writes contact sheets of both sets (meshes and hulls) to
/// `$INHAND_SHEET_DIR` (default: the temp dir). Run with `--ignored` and look at them.
#[test]
#[ignore]
fn write_contact_sheets() {
    let out = std::env::var_os("INHAND_SHEET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(std::env::temp_dir);
    for kind in [SetKind::Egad, SetKind::Daily] {
        let set = ObjectSet::generate_with(&SetConfig::new(kind, 220, 0), None).unwrap();
        for hulls in [false, true] {
            let img = super::render::set_contact_sheet(&set, hulls, 44, 11, 112);
            let name = format!("{}{}.png", kind.name(), if hulls { "_hulls" } else { "" });
            super::render::save_png(&img, &out.join(name)).unwrap();
        }
    }
}

/// Throughput figures (the same as `inhand objects bench`): cold vs warm start-up for 200
/// objects of each set with the paper settings. Run with `--ignored --nocapture`.
#[test]
#[ignore]
fn bench_cold_vs_warm_startup() {
    for kind in [SetKind::Egad, SetKind::Daily] {
        let dir = temp_dir(&format!("bench-{}", kind.name()));
        let config = SetConfig::new(kind, 200, 0);
        let t = std::time::Instant::now();
        let cold = ObjectSet::generate_with(&config, Some(&dir)).unwrap();
        let cold_s = t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        let warm = ObjectSet::generate_with(&config, Some(&dir)).unwrap();
        let warm_s = t.elapsed().as_secs_f64();
        let s = &cold.stats;
        eprintln!(
            "{}: {} objects / {} shapes, {} threads | cold {cold_s:.2} s: meshes {:.2} s ({} built, {:.1} shapes/s), \
             V-HACD {:.2} s ({:.2} shapes/s) | warm {warm_s:.3} s (meshes {:.3} s, hulls {:.3} s, {} recomputed) | {:.0}x",
            kind.name(),
            cold.objects.len(),
            s.shapes,
            rayon::current_num_threads(),
            s.mesh_s,
            s.meshes_built,
            s.meshes_built as f64 / s.mesh_s,
            s.decomposition_s,
            s.shapes as f64 / s.decomposition_s,
            warm.stats.mesh_s,
            warm.stats.decomposition_s,
            warm.stats.decompositions_computed,
            cold_s / warm_s
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
