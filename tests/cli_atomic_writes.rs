//! Every file a command writes goes through `inhand_core::atomic_file`: with a write that
//! fails at byte N (`INHAND_FAIL_WRITES_AT_BYTE`, a full disk as far as the command can
//! tell), the command fails with the I/O error, the previous file is untouched and no
//! temporary file is left. Covers the PNG, GIF, CSV, JSON, checkpoint and export writers.

mod cli_support;

use std::path::{Path, PathBuf};

use cli_support::{command, ok, scratch};

/// Every file under `dir`, relative, with its bytes.
fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let bytes = std::fs::read(&p).unwrap();
                out.push((p.strip_prefix(dir).unwrap().to_path_buf(), bytes));
            }
        }
    }
    out.sort();
    out
}

/// Runs `args` once to write its files, then again with writes failing at each of `at`:
/// every run fails naming the injected error, and the directory is exactly as before.
fn a_failed_write_changes_nothing(name: &str, args: &[&str], at: &[u64]) {
    let dir = scratch(&format!("atomic-{name}"));
    fails_cleanly_in(&dir, args, at);
}

/// [`a_failed_write_changes_nothing`] in a prepared `dir`.
fn fails_cleanly_in(dir: &Path, args: &[&str], at: &[u64]) {
    let dir = dir.to_path_buf();
    ok(&dir, args);
    let before = files(&dir);
    assert!(!before.is_empty(), "{args:?} wrote nothing");
    for &n in at {
        let out = command(&dir, args)
            .env("INHAND_FAIL_WRITES_AT_BYTE", n.to_string())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?} at byte {n}: {err}");
        assert!(
            err.contains("no space left on device"),
            "{args:?} at byte {n}: {err}"
        );
        assert!(!err.contains("invalid configuration"), "{err}");
        let after = files(&dir);
        let names = |f: &[(PathBuf, Vec<u8>)]| f.iter().map(|(p, _)| p.clone()).collect::<Vec<_>>();
        assert_eq!(
            names(&after),
            names(&before),
            "{args:?} at byte {n}: files differ"
        );
        assert!(after == before, "{args:?} at byte {n}: a file changed");
    }
}

#[test]
fn export_png_gif_csv_and_checkpoints_survive_a_full_disk() {
    a_failed_write_changes_nothing(
        "export",
        &["export", "--format", "urdf", "--out", "hand.urdf"],
        &[0, 100, 9000],
    );
    a_failed_write_changes_nothing(
        "render",
        &[
            "render", "--task", "up@cube", "--width", "48", "--height", "36", "--out", "pics",
        ],
        &[0, 50],
    );
    let policy = Path::new(env!("CARGO_MANIFEST_DIR")).join("policies/up-cube");
    a_failed_write_changes_nothing(
        "gif",
        &[
            "render",
            "--policy",
            policy.to_str().unwrap(),
            "--backend",
            "rapier",
            "--episodes",
            "1",
            "--width",
            "32",
            "--height",
            "24",
            "--out",
            "gif",
        ],
        &[10, 500],
    );
}

#[test]
fn a_run_and_its_plot_survive_a_full_disk() {
    let train = [
        "train",
        "--task",
        "pendulum",
        "--num-envs",
        "8",
        "--total-steps",
        "512",
        "--quiet",
        "--final-eval-episodes=0",
        "--out",
        "run",
    ];
    // The second run refuses to overwrite before it writes; the plot then redraws the curve.
    let dir = scratch("atomic-run");
    let out = command(&dir, &train)
        .env("INHAND_FAIL_WRITES_AT_BYTE", "10")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("no space left on device"), "{err}");
    let leftovers: Vec<_> = files(&dir)
        .into_iter()
        .filter(|(p, _)| p.to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    drop(dir);
    let dir = scratch("atomic-plot");
    ok(&dir, &train);
    fails_cleanly_in(&dir, &["plot", "run", "--out", "curve.png"], &[0, 3000]);
}
