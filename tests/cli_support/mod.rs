//! Running the real `inhand` binary from integration tests: a scratch directory per test, the
//! command's output, and assertions on success or a clean failure.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A fresh directory for one test, removed when the test passes (kept after a failure, for a
/// look at what the command wrote).
pub struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// A fresh directory for one test (see [`Scratch`]).
pub fn scratch(name: &str) -> Scratch {
    let dir = std::env::temp_dir().join(format!("inhand-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    Scratch(dir)
}

/// The binary with `args`, run in `dir` on two threads.
pub fn command(dir: &Path, args: &[&str]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_inhand"));
    cmd.args(args)
        .current_dir(dir)
        .env("RAYON_NUM_THREADS", "2");
    cmd
}

pub fn inhand(dir: &Path, args: &[&str]) -> Output {
    command(dir, args).output().expect("the inhand binary runs")
}

fn text_of(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Runs and asserts success; returns stdout and stderr.
pub fn ok(dir: &Path, args: &[&str]) -> String {
    let out = inhand(dir, args);
    let text = text_of(&out);
    assert!(out.status.success(), "inhand {args:?} failed:\n{text}");
    text
}

/// Runs and asserts a clean failure (an error message, no panic); returns stderr.
pub fn fails(dir: &Path, args: &[&str]) -> String {
    let out = inhand(dir, args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        !out.status.success(),
        "inhand {args:?} should fail:\n{}",
        text_of(&out)
    );
    assert!(err.contains("Error"), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    err
}

/// Columns of metrics.csv that measure time, not learning (every run has them).
pub const CLOCK_COLUMNS: [&str; 2] = ["wall_s", "env_steps_per_s"];

/// Whether a metrics column measures time: the clock columns, and the vision student's
/// running totals of seconds (`env_s_total`, `act_s_total`, `update_s_total`).
fn is_clock(column: &str) -> bool {
    CLOCK_COLUMNS.contains(&column) || column.ends_with("_s_total")
}

/// metrics.csv without its clock columns, as rows of fields (at least four updates).
pub fn learning_columns(csv: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(csv).expect("metrics.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    for column in CLOCK_COLUMNS {
        assert!(header.contains(&column), "no `{column}` in {header:?}");
    }
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| !is_clock(header[i]))
        .collect();
    let rows: Vec<Vec<String>> = lines
        .map(|line| {
            let fields: Vec<&str> = line.split(',').collect();
            keep.iter().map(|&i| fields[i].to_string()).collect()
        })
        .collect();
    assert!(rows.len() >= 4, "too few updates in {}", csv.display());
    rows
}

/// A file of a run's final checkpoint (`checkpoints/latest` names its directory).
pub fn latest_file(run: &Path, file: &str) -> Vec<u8> {
    let checkpoints = run.join("checkpoints");
    let latest = std::fs::read_to_string(checkpoints.join("latest")).expect("checkpoints/latest");
    std::fs::read(checkpoints.join(latest.trim()).join(file))
        .unwrap_or_else(|e| panic!("{file} of the final checkpoint: {e}"))
}

/// The final checkpoint's weights.
pub fn weights(run: &Path) -> Vec<u8> {
    latest_file(run, "model.safetensors")
}

/// The `--set` keys of a vision task with 80×60 cameras, 2 000 + 500 points and 6 mm voxels,
/// and a small vision student: each vision run of a test takes seconds.
pub const SMALL_VISION: &[&str] = &[
    "--set",
    "task.points.width_px=80",
    "--set",
    "task.points.height_px=60",
    "--set",
    "task.points.cloud.scene_points=2000",
    "--set",
    "task.points.cloud.goal_points=500",
    "--set",
    "task.points.cloud.voxel_m=0.006",
    "--set",
    "vision.stem_channels=8",
    "--set",
    "vision.stage_channels=[8,16]",
    "--set",
    "vision.cloud_embedding=32",
    "--set",
    "vision.gru_width=32",
    "--set",
    "vision.vector_hidden=[32]",
    "--set",
    "update.rollout_steps=16",
    "--set",
    "update.epochs=1",
    "--set",
    "update.minibatches=1",
    "--set",
    "threads=2",
];
