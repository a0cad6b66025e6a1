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
            let img = super::render::set_contact_sheet(&set, hulls, 44, 11, 112).unwrap();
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

/// A tetrahedron with its right angle at the origin, legs `s` along +x, +y, +z, outward.
fn tetra_at(s: f64) -> inhand_core::geometry::TriMesh {
    inhand_core::geometry::TriMesh::new(
        vec![DVec3::ZERO, DVec3::X * s, DVec3::Y * s, DVec3::Z * s],
        vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    )
}

/// Two tetrahedra touching only at the origin (mirror images through it): every edge is
/// shared by exactly two triangles, but the vertex at the origin is not manifold.
fn bowtie() -> inhand_core::geometry::TriMesh {
    let mut m = tetra_at(0.1);
    m.vertices_m
        .extend([DVec3::X * -0.1, DVec3::Y * -0.1, DVec3::Z * -0.1]);
    // The point reflection flips orientation, so each mirrored triangle is reversed.
    m.triangles
        .extend([[0, 4, 5], [0, 6, 4], [0, 5, 6], [4, 6, 5]]);
    m
}

fn write_obj_file(path: &std::path::Path, mesh: &inhand_core::geometry::TriMesh) {
    let mut text = Vec::new();
    write_obj(&mut text, mesh).unwrap();
    std::fs::write(path, text).unwrap();
}

#[test]
fn bowtie_vertex_is_rejected_naming_the_file() {
    let m = bowtie();
    // The edge-manifold check alone accepts it: that is the hole this closes.
    m.validate_closed_manifold().unwrap();
    let e = check_vertex_manifold(&m).unwrap_err();
    assert!(e.contains("not manifold at vertex 0"), "{e}");
    assert!(e.contains("bowtie"), "{e}");
    assert!(normalize_mesh(&m, true).is_err());
    // Manifold shapes pass: a tetrahedron, a box, and every daily class.
    check_vertex_manifold(&tetra_at(1.0)).unwrap();
    check_vertex_manifold(&inhand_core::geometry::TriMesh::cuboid(DVec3::ONE)).unwrap();
    let daily = ObjectSet::generate_with(&SetConfig::fast(SetKind::Daily, 10, 0), None).unwrap();
    assert_eq!(daily.skipped, []);

    let dir = temp_dir("bowtie");
    std::fs::create_dir_all(&dir).unwrap();
    write_obj_file(&dir.join("bowtie.obj"), &m);
    write_obj_file(&dir.join("good.obj"), &tetra_at(0.1));
    let set = ObjectSet::load_folder(&dir).unwrap();
    let names: Vec<&str> = set.objects.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(names, ["good_v0"]);
    assert_eq!(set.skipped.len(), 1);
    let reason = &set.skipped[0].reason;
    assert_eq!(set.skipped[0].name, "bowtie");
    assert!(reason.contains("bowtie.obj"), "{reason}");
    assert!(reason.contains("not manifold at vertex"), "{reason}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[cfg(unix)]
#[test]
fn symlink_loops_and_links_out_of_the_folder_are_not_followed() {
    use std::os::unix::fs::symlink;
    let base = temp_dir("symlinks");
    let (root, outside) = (base.join("set"), base.join("outside"));
    std::fs::create_dir_all(root.join("sub")).unwrap();
    std::fs::create_dir_all(&outside).unwrap();
    write_obj_file(&root.join("a.obj"), &tetra_at(0.1));
    write_obj_file(&root.join("sub/b.obj"), &tetra_at(0.2));
    write_obj_file(&outside.join("c.obj"), &tetra_at(0.3));
    symlink(&root, root.join("sub/loop")).unwrap(); // to an ancestor
    symlink("..", root.join("sub/up")).unwrap(); // relative, to the parent
    symlink(root.join("sub"), root.join("sub/self")).unwrap(); // to itself
    symlink(&outside, root.join("out")).unwrap(); // out of the folder
    let found = super::folder::find_meshes(&root).unwrap();
    let names: Vec<&str> = found.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, ["a", "sub"]);
    let set = ObjectSet::load_folder(&root).unwrap();
    assert_eq!(set.objects.len(), 2);
    // A symlink to a directory inside the folder that is not otherwise reached is followed.
    let inner = base.join("set-with-link");
    std::fs::create_dir_all(inner.join(".hidden/x")).unwrap();
    write_obj_file(&inner.join(".hidden/x/d.obj"), &tetra_at(0.1));
    symlink(inner.join(".hidden/x"), inner.join("a_link")).unwrap();
    let found = super::folder::find_meshes(&inner).unwrap();
    assert_eq!(found.len(), 1, "{found:?}");
    std::fs::remove_dir_all(&base).unwrap();
}

#[test]
fn clashing_stems_get_distinct_names_mesh_files_and_cache_entries() {
    let dir = temp_dir("clash");
    let cache = temp_dir("clash-cache");
    std::fs::create_dir_all(&dir).unwrap();
    let tetra = tetra_at(0.1);
    let cube = inhand_core::geometry::TriMesh::cuboid(DVec3::new(0.05, 0.03, 0.02));
    write_obj_file(&dir.join("a.obj"), &tetra);
    let mut stl = Vec::new();
    write_stl_binary(&mut stl, &cube).unwrap();
    std::fs::write(dir.join("a.stl"), &stl).unwrap();

    let mut config = SetConfig::fast(SetKind::Folder, usize::MAX, 0);
    config.variants_per_shape = 1;
    let set = ObjectSet::load_folder_with(&dir, &config, Some(&cache)).unwrap();
    let names: Vec<&str> = set.objects.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(names, ["a_obj_v0", "a_stl_v0"]);
    let bases = set.base_shapes();
    assert_eq!(bases[0].mesh.triangles.len(), 4, "a.obj is the tetrahedron");
    assert_eq!(bases[1].mesh.triangles.len(), 12, "a.stl is the box");
    // One manifest row and one mesh file per object, no two the same.
    let manifest = manifest::Manifest::new(&set, |n| format!("meshes/{n}.obj"));
    let files: std::collections::HashSet<&str> = manifest
        .objects
        .iter()
        .map(|r| r.mesh_file.as_str())
        .collect();
    assert_eq!(files.len(), 2, "{files:?}");
    // Each shape has its own cached decomposition.
    let entries: Vec<PathBuf> = bases
        .iter()
        .map(|b| {
            cache_entry_path(
                &cache::DiskCache::new(&cache).unwrap(),
                &b.mesh,
                &config.decomposition,
            )
        })
        .collect();
    assert_ne!(entries[0], entries[1]);
    assert!(entries.iter().all(|p| p.is_file()), "{entries:?}");
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::remove_dir_all(&cache).unwrap();
}

#[test]
fn far_out_coordinates_are_named_errors_not_empty_meshes() {
    let dir = temp_dir("far");
    std::fs::create_dir_all(&dir).unwrap();
    let mut text = Vec::new();
    write_obj(&mut text, &tetra_at(0.1)).unwrap();
    let mut text = String::from_utf8(text).unwrap();
    text.push_str("v 1e12 0 0\nf 1 2 5\n");
    let path = dir.join("far.obj");
    std::fs::write(&path, &text).unwrap();
    let e = mesh_io::read_mesh(&path).unwrap_err();
    let line = text.lines().position(|l| l.starts_with("v 1e12")).unwrap() + 1;
    let msg = e.to_string();
    assert!(matches!(e, mesh_io::MeshIoError::Coordinate { value, .. } if value == 1e12));
    assert_eq!(
        msg,
        format!(
            "{}: line {line}: coordinate 1e12 is out of range (|coordinate| must be at most 1e6 mesh units)",
            path.display()
        )
    );
    let e = mesh_io::parse_obj("v 0 NaN 0\n", "n.obj")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "n.obj: line 1: coordinate NaN is not finite (|coordinate| must be at most 1e6 mesh units)"
    );
    let e = mesh_io::parse_obj("v 0 0 1e400\n", "i.obj")
        .unwrap_err()
        .to_string();
    assert!(e.contains("coordinate inf is not finite"), "{e}");
    let mut far = tetra_at(0.1);
    far.vertices_m[3].z = 1e12;
    let mut stl = Vec::new();
    write_stl_binary(&mut stl, &far).unwrap();
    let e = mesh_io::parse_stl(&stl, "far.stl").unwrap_err().to_string();
    // Binary STL stores f32: 1e12 reads back as 9.99999995904e11.
    assert!(
        e.starts_with("far.stl: facet 1: coordinate 9.99999995904e11 is out of range"),
        "{e}"
    );
    // In a folder the mesh is skipped with that reason, and the set says so.
    match ObjectSet::load_folder(&dir) {
        Err(ObjectsError::Empty(reason)) => assert!(reason.contains("coordinate 1e12"), "{reason}"),
        other => panic!("expected Empty, got {other:?}"),
    }
    // Within the bound but far from the rest: welding would merge the real shape away, and
    // the error says so instead of "mesh is empty".
    let mut stray = tetra_at(0.001);
    stray.vertices_m.push(DVec3::new(1e5, 0.0, 0.0));
    stray.triangles.push([0, 1, 4]);
    let e = normalize_mesh(&stray, true).unwrap_err();
    assert!(
        e.contains("welding vertices closer than") && e.contains("stray vertex"),
        "{e}"
    );
    assert!(normalize_mesh(&stray, false).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn contact_sheet_size_is_checked_before_allocating() {
    use super::render::{sheet_size, MAX_CELL_PX};
    assert_eq!(sheet_size(48, 8, 128).unwrap(), (1024, 6 * 142));
    assert!(sheet_size(1, 1, MAX_CELL_PX).is_ok());
    for (items, columns, cell) in [
        (48, 8, 100_000),
        (48, 8, 16),
        (48, 100_000, 128),
        (10_000, 8, 2048),
    ] {
        let e = sheet_size(items, columns, cell).unwrap_err();
        assert!(matches!(e, ObjectsError::SheetTooLarge { .. }));
        let msg = e.to_string();
        assert!(
            msg.contains("the limits are 32..=2048 pixels per picture"),
            "{msg}"
        );
    }
    let e = sheet_size(48, 8, 100_000).unwrap_err().to_string();
    assert_eq!(
        e,
        "contact sheet of 8 column(s) x 6 row(s) of 100000-pixel pictures would be 800000 x \
         600084 pixels; the limits are 32..=2048 pixels per picture, 16384 pixels per side and \
         100000000 pixels in all"
    );
}

#[test]
fn progress_handles_any_total() {
    for total in [0, 1, 7, 1000] {
        let p = Progress::new("test", total);
        for _ in 0..total + 3 {
            p.tick();
        }
        p.set(total, " extra");
    }
}
