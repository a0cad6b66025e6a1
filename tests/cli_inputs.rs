//! Bad or oversized inputs to the CLI fail early with a message that names the bound, instead
//! of aborting on an allocation, filling the disk or being silently ignored; clashing mesh
//! names in a folder give one mesh file per object. Each test runs in its own scratch
//! directory and builds nothing heavy.

mod cli_support;

use std::path::Path;
use std::process::Output;
use std::time::{Duration, Instant};

use cli_support::scratch;
use inhand::assets::objects::mesh_io::write_stl_binary;
use inhand::core::geometry::TriMesh;
use inhand::core::glam::DVec3;

fn inhand(dir: &Path, args: &[&str]) -> (Output, String) {
    let out = cli_support::inhand(dir, args);
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out, text)
}

/// Runs a call that must fail quickly, without a panic, and returns its output.
fn fails(dir: &Path, args: &[&str]) -> String {
    let t = Instant::now();
    let (out, text) = inhand(dir, args);
    assert!(!out.status.success(), "inhand {args:?} succeeded:\n{text}");
    assert_eq!(out.status.code(), Some(1), "inhand {args:?}:\n{text}");
    assert!(
        !text.contains("panicked"),
        "inhand {args:?} panicked:\n{text}"
    );
    assert!(
        t.elapsed() < Duration::from_secs(30),
        "inhand {args:?} took {:?} to fail",
        t.elapsed()
    );
    text
}

#[test]
fn objects_show_refuses_a_huge_cell_before_allocating() {
    let dir = scratch("cell");
    let text = fails(
        &dir,
        &["objects", "show", "--cell", "100000", "--out", "x.png"],
    );
    assert!(
        text.contains("100000-pixel pictures would be 800000 x 100014 pixels"),
        "{text}"
    );
    assert!(text.contains("32..=2048 pixels per picture"), "{text}");
    let text = fails(&dir, &["objects", "show", "--cell", "8", "--out", "x.png"]);
    assert!(text.contains("32..=2048 pixels per picture"), "{text}");
    // Nothing was built or written.
    assert!(!dir.join("x.png").exists());
    assert!(!dir.join(".inhand-cache").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn task_object_counts_are_checked() {
    let dir = scratch("task");
    let train = |task: &str| {
        fails(
            &dir,
            &[
                "train",
                "--task",
                task,
                "--total-steps",
                "64",
                "--out",
                "run",
                "--quiet",
            ],
        )
    };
    let text = train("up@cube:5");
    assert!(
        text.contains(
            "object set `cube` takes no count (got `cube:5` in task `up@cube:5`); write `up@cube`"
        ),
        "{text}"
    );
    let text = train("up@egad:100000");
    assert!(
        text.contains("asks for 100000 objects (20000 shapes), which would write about 2.7 GB"),
        "{text}"
    );
    assert!(text.contains("at most 11410 `egad` objects"), "{text}");
    assert!(text.contains("use `up@egad:11410` or fewer"), "{text}");
    let text = train("up@daily:100000");
    assert!(text.contains("about 17.0 GB"), "{text}");
    assert!(text.contains("at most 390 `daily` objects"), "{text}");
    let text = train("up@egad:0");
    assert!(text.contains("must be at least 1"), "{text}");
    let text = train("up@egad:8#8");
    assert!(
        text.contains("object index 8 in task `up@egad:8#8` is outside its 8 objects (0..=7)"),
        "{text}"
    );
    let text = train("up@egad:8#one");
    assert!(text.contains("object index `one`"), "{text}");
    let text = train("up@cube#0");
    assert!(text.contains("object set `cube` has one object"), "{text}");
    // Refused before anything was generated.
    assert!(!dir.join(".inhand-cache").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A closed tetrahedron (OBJ text) with legs `s`.
fn tetra_obj(s: f64) -> String {
    format!("v 0 0 0\nv {s} 0 0\nv 0 {s} 0\nv 0 0 {s}\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
}

/// An axis-aligned box (binary STL) with sides 2·h.
fn box_stl(h: [f64; 3]) -> Vec<u8> {
    let mesh = TriMesh::cuboid(DVec3::from_array(h));
    let mut bytes = Vec::new();
    write_stl_binary(&mut bytes, &mesh).expect("STL into memory");
    bytes
}

#[test]
fn folder_meshes_with_one_stem_get_one_mesh_file_each() {
    let dir = scratch("clash");
    std::fs::create_dir_all(dir.join("meshes-in")).unwrap();
    std::fs::write(dir.join("meshes-in/a.obj"), tetra_obj(0.1)).unwrap();
    std::fs::write(dir.join("meshes-in/a.stl"), box_stl([0.05, 0.03, 0.02])).unwrap();
    let (out, text) = inhand(
        &dir,
        &[
            "objects",
            "generate",
            "--folder",
            "meshes-in",
            "--fast",
            "--no-cache",
            "--out",
            "set",
        ],
    );
    assert!(out.status.success(), "{text}");
    assert!(text.contains("share the object name `a`"), "{text}");
    let csv = std::fs::read_to_string(dir.join("set/manifest.csv")).unwrap();
    let files: Vec<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(9).unwrap())
        .collect();
    assert_eq!(files, ["meshes/a_obj.obj", "meshes/a_stl.obj"], "{csv}");
    let faces = |f: &str| {
        std::fs::read_to_string(dir.join("set").join(f))
            .unwrap()
            .lines()
            .filter(|l| l.starts_with("f "))
            .count()
    };
    assert_eq!(faces(files[0]), 4, "a.obj is the tetrahedron");
    assert_eq!(faces(files[1]), 12, "a.stl is the box");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn simulation_commands_refuse_meaningless_numbers() {
    let dir = scratch("sim-numbers");
    for (args, expected) in [
        (vec!["compare", "--seconds", "NaN"], "seconds = NaN"),
        (vec!["compare", "--seconds=-1"], "seconds = -1"),
        (vec!["compare", "--closure", "2"], "closure = 2"),
        (vec!["bench", "--steps", "0"], "--steps must be ≥ 1"),
        (vec!["bench", "--threads", "0"], "--threads 0"),
    ] {
        let text = fails(&dir, &args);
        assert!(text.contains(expected), "{args:?}: {text}");
    }
}

/// `bench-env` runs every task, `down-air` included (it seeds a small bank when given none).
#[test]
fn bench_env_runs_every_task() {
    let dir = scratch("bench-env");
    for task in ["up", "down-table", "down-air", "lift"] {
        let (out, text) = inhand(
            &dir,
            &[
                "bench-env",
                "--task",
                task,
                "--envs",
                "1",
                "--steps",
                "5",
                "--threads",
                "1",
            ],
        );
        assert!(out.status.success(), "{task}: {text}");
        assert!(
            text.contains(task) && text.contains("sim_s/wall_s"),
            "{text}"
        );
    }
}

/// `bench-table` prints the throughput table of docs/benchmarks.md: a Markdown row per measurement, a
/// column per compiled backend, every task, and ratios that are physically possible.
#[test]
fn bench_table_prints_every_row() {
    let dir = scratch("bench-table");
    let (out, text) = inhand(
        &dir,
        &[
            "bench-table",
            "--physics-steps",
            "20",
            "--env-steps",
            "5",
            "--envs",
            "1",
            "--scaling-envs",
            "2",
        ],
    );
    assert!(out.status.success(), "{text}");
    let rows: Vec<&str> = text.lines().filter(|l| l.starts_with("| ")).collect();
    // With both backends compiled, a row compares them in CPU time.
    let both_backends = cfg!(feature = "mujoco") && cfg!(feature = "rapier");
    assert_eq!(
        rows.len(),
        1 + 2 + 4 + 1 + usize::from(both_backends),
        "{text}"
    );
    if both_backends {
        let row = rows
            .iter()
            .find(|r| r.contains("Rapier ÷ MuJoCo"))
            .expect("the CPU-time row");
        let value: f64 = row
            .split(" | ")
            .nth(1)
            .and_then(|cell| cell.split_whitespace().next())
            .and_then(|v| v.parse().ok())
            .expect("a ratio");
        assert!(
            value > 0.0 && value < 10.0,
            "Rapier ÷ MuJoCo {value}: {text}"
        );
    }
    for task in ["`up`", "`down-table`", "`down-air`", "`lift`"] {
        assert!(rows.iter().any(|r| r.contains(task)), "{task}: {text}");
    }
    for ratio in text.split("env/raw ").skip(1) {
        let value: f64 = ratio[..4].parse().expect("env/raw value");
        assert!(value > 0.0 && value <= 1.0, "env/raw {value}: {text}");
    }
}
