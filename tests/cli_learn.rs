//! The learning subcommands end to end through the real binary: `train` writes a checkpoint,
//! metrics and a learning curve; `eval` runs a checkpoint (Pendulum's episode harness, the hand
//! task's per-object harness at two thresholds) and the random baseline; bad calls fail with a
//! message instead of a panic. Each test runs in its own scratch directory.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("inhand-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

fn inhand(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_inhand"))
        .args(args)
        .current_dir(dir)
        .env("RAYON_NUM_THREADS", "2")
        .output()
        .expect("the inhand binary runs")
}

fn ok(dir: &Path, args: &[&str]) -> String {
    let out = inhand(dir, args);
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "inhand {args:?} failed:\n{text}");
    text
}

#[test]
fn pendulum_train_then_eval() {
    let dir = scratch("pendulum");
    ok(
        &dir,
        &[
            "train",
            "--task",
            "pendulum",
            "--num-envs",
            "8",
            "--total-steps",
            "2048",
            "--out",
            "run",
            "--quiet",
        ],
    );
    for file in ["run/metrics.csv", "run/learning_curve.png"] {
        assert!(dir.join(file).is_file(), "{file} missing");
    }
    let text = ok(
        &dir,
        &["eval", "run", "--episodes-per-object", "4", "--seeds", "0"],
    );
    assert!(text.contains("return"), "{text}");
    let csv = std::fs::read_dir(dir.join("run/checkpoints"))
        .expect("checkpoints")
        .filter_map(Result::ok)
        .map(|e| e.path().join("eval.csv"))
        .find(|p| p.is_file())
        .expect("eval.csv next to the checkpoint");
    let rows = std::fs::read_to_string(csv).expect("csv").lines().count();
    assert!(rows > 4, "header + at least 4 episodes, got {rows} lines");
}

#[test]
fn hand_eval_per_object_at_two_thresholds_and_random_baseline() {
    let dir = scratch("hand");
    ok(
        &dir,
        &[
            "train",
            "--task",
            "up@cube",
            "--num-envs",
            "2",
            "--total-steps",
            "32",
            "--out",
            "run",
            "--quiet",
        ],
    );
    let text = ok(
        &dir,
        &[
            "eval",
            "run",
            "--episodes-per-object",
            "1",
            "--seeds",
            "0,1",
            "--num-envs",
            "2",
            "--success-threshold-rad",
            "0.1,0.4",
            "--out",
            "eval",
        ],
    );
    for theta in ["0.1", "0.4"] {
        let csv = std::fs::read_to_string(dir.join(format!("eval/eval_theta_{theta}.csv")))
            .unwrap_or_else(|e| panic!("θ̄ = {theta} CSV: {e}\n{text}"));
        let lines: Vec<&str> = csv.lines().collect();
        assert!(lines[0].starts_with("object,seeds,episodes_per_seed,success_mean"));
        assert!(
            lines.last().is_some_and(|l| l.starts_with("overall,2,")),
            "{csv}"
        );
    }
    let text = ok(
        &dir,
        &[
            "eval",
            "--random-policy",
            "--task",
            "up@cube",
            "--episodes-per-object",
            "1",
            "--seeds",
            "0",
            "--num-envs",
            "1",
            "--out",
            "random",
        ],
    );
    assert!(text.contains("uniform random actions"), "{text}");
    assert!(dir.join("random/eval_theta_0.1.csv").is_file());
}

#[test]
fn bad_eval_calls_fail_with_a_message() {
    let dir = scratch("bad");
    for args in [
        vec!["eval"],
        vec!["eval", "--random-policy"],
        vec!["eval", "does-not-exist"],
        vec!["eval", "--random-policy", "--task", "sideways"],
    ] {
        let out = inhand(&dir, &args);
        assert!(!out.status.success(), "{args:?} should fail");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("Error"), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    }
}
