//! Nothing a run wrote is lost through the CLI: one writer per run directory, no fresh run over
//! an existing one, no student over its teacher, torn metrics repaired, kill -9 then `--resume`
//! continuing exactly, and a resume that keeps its own task. Pendulum keeps each run to seconds.

mod cli_support;

use std::path::Path;
use std::time::{Duration, Instant};

use cli_support::{command, fails, ok, scratch};

const TRAIN: [&str; 7] = [
    "train",
    "--task",
    "pendulum",
    "--num-envs",
    "8",
    "--quiet",
    "--final-eval-episodes=0",
];

fn train(dir: &Path, extra: &[&str]) -> String {
    ok(dir, &[&TRAIN[..], extra].concat())
}

fn train_fails(dir: &Path, extra: &[&str]) -> String {
    fails(dir, &[&TRAIN[..], extra].concat())
}

/// Update numbers of a metrics file, checking every line has the header's field count.
fn updates(csv: &Path) -> Vec<u64> {
    let text = std::fs::read_to_string(csv).expect("metrics.csv");
    let mut lines = text.lines();
    let fields = lines.next().expect("header").split(',').count();
    lines
        .map(|l| {
            assert_eq!(l.split(',').count(), fields, "malformed row `{l}`");
            l.split(',').next().unwrap().parse().expect("update number")
        })
        .collect()
}

fn wall_clock(csv: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(csv).expect("metrics.csv");
    text.lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn existing_runs_and_teachers_are_never_overwritten() {
    let dir = scratch("rundir-overwrite");
    train(&dir, &["--total-steps", "512", "--out", "run"]);
    let before = std::fs::read_to_string(dir.join("run/metrics.csv")).unwrap();
    let err = train_fails(&dir, &["--total-steps", "256", "--out", "run"]);
    assert!(
        err.contains("already holds a run") && err.contains("--resume"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("run/metrics.csv")).unwrap(),
        before
    );
    let err = fails(
        &dir,
        &[
            "distill",
            "--teacher",
            "run",
            "--out",
            "run",
            "--task",
            "pendulum",
            "--quiet",
        ],
    );
    assert!(err.contains("holds the teacher"), "{err}");
    // Resuming keeps the run's own task: another one is refused, none continues it.
    let err = fails(
        &dir,
        &[
            "train",
            "--task",
            "up@cube",
            "--total-steps",
            "1024",
            "--out",
            "run",
            "--resume",
        ],
    );
    assert!(err.contains("trains `pendulum`"), "{err}");
    let resumed = ok(
        &dir,
        &[
            "train",
            "--out",
            "run",
            "--resume",
            "--total-steps",
            "1024",
            "--quiet",
        ],
    );
    assert!(resumed.contains("1024 env steps"), "{resumed}");
    assert_eq!(
        updates(&dir.join("run/metrics.csv")),
        (1..=16).collect::<Vec<_>>()
    );
    // A `latest` pointer that leaves the run directory is refused, not followed.
    std::fs::write(dir.join("run/checkpoints/latest"), "../../elsewhere").unwrap();
    let err = train_fails(&dir, &["--total-steps", "2048", "--out", "run", "--resume"]);
    assert!(err.contains("must name a checkpoint inside"), "{err}");
}

#[test]
fn a_second_writer_is_refused_and_kill_9_then_resume_continues_exactly() {
    let dir = scratch("rundir-kill");
    let mut first = command(
        &dir,
        &[
            &TRAIN[..],
            &[
                "--total-steps",
                "100000000",
                "--out",
                "run",
                "--set",
                "checkpoint_every=2",
            ],
        ]
        .concat(),
    )
    .spawn()
    .expect("train starts");
    let latest = dir.join("run/checkpoints/latest");
    let start = Instant::now();
    while !latest.is_file() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no checkpoint in 60 s"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let err = train_fails(&dir, &["--total-steps", "512", "--out", "run", "--resume"]);
    assert!(err.contains("another process is writing this run"), "{err}");
    std::thread::sleep(Duration::from_millis(300));
    first.kill().expect("kill -9");
    first.wait().expect("reaped");
    // A torn last line, as a crash mid-append leaves it.
    let csv = dir.join("run/metrics.csv");
    let mut text = std::fs::read_to_string(&csv).unwrap();
    text.push_str("999,12");
    std::fs::write(&csv, text).unwrap();
    let saved: u64 = std::fs::read_to_string(&latest).unwrap()["update_".len()..]
        .trim()
        .parse()
        .unwrap();
    let total = (saved + 6) * 64;
    train(
        &dir,
        &[
            "--total-steps",
            &total.to_string(),
            "--out",
            "run",
            "--resume",
        ],
    );
    assert_eq!(
        updates(&csv),
        (1..=saved + 6).collect::<Vec<_>>(),
        "rows after the checkpoint are redone once, none missing or doubled"
    );
    let wall = wall_clock(&csv);
    assert!(
        wall.windows(2).all(|w| w[1] >= w[0]),
        "the wall clock continues across the resume: {wall:?}"
    );
}

#[test]
fn bad_numbers_are_errors_before_anything_runs() {
    let dir = scratch("rundir-numbers");
    for (extra, expected) in [
        (vec!["--set", "network.hidden=[]"], "hidden"),
        (vec!["--total-steps", "0"], "total_env_steps = 0"),
        (vec!["--num-envs", "100000000"], "num_envs = 100000000"),
        (vec!["--set", "threads=2000"], "threads = 2000"),
        (
            vec![
                "--set",
                "update.rollout_steps=100000",
                "--total-steps",
                "128",
            ],
            "less than one update",
        ),
        (vec!["--set", "update.adam_beta2=1"], "adam_beta2"),
        (vec!["--set", "network.init_log_std=1e30"], "init_log_std"),
    ] {
        // `--total-steps 10000` unless a case sets it: a mistake in a case must not train long.
        let mut args = vec!["train", "--task", "pendulum", "--quiet", "--out", "bad"];
        args.extend(&extra);
        if !extra.contains(&"--total-steps") {
            args.extend(["--total-steps", "10000"]);
        }
        let err = fails(&dir, &args);
        assert!(err.contains(expected), "{extra:?}: {err}");
    }
    std::fs::write(dir.join("inf.toml"), "actor_lr = inf\n").unwrap();
    let err = train_fails(&dir, &["--config", "inf.toml", "--out", "bad"]);
    assert!(err.contains("`actor_lr` is not a finite number"), "{err}");
    for (extra, expected) in [
        (vec!["--success-threshold-rad", "100"], "(0, π)"),
        (vec!["--seeds", "0,0"], "twice"),
        (vec!["--episodes-per-object", "0"], "≥ 1"),
    ] {
        let err = fails(
            &dir,
            &[
                &[
                    "eval",
                    "--random-policy",
                    "--task",
                    "up@cube",
                    "--num-envs",
                    "1",
                ][..],
                &extra[..],
            ]
            .concat(),
        );
        assert!(err.contains(expected), "{extra:?}: {err}");
    }
}

/// A hand run resumes on the backend it was trained on; naming another one is an error.
#[test]
fn resume_keeps_the_backend_of_the_run() {
    let dir = scratch("rundir-backend");
    let hand = |extra: &[&str]| -> Vec<String> {
        let mut args: Vec<String> = [
            "train",
            "--num-envs",
            "2",
            "--quiet",
            "--final-eval-episodes=0",
            "--out",
            "run",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        args.extend(extra.iter().map(|s| s.to_string()));
        args
    };
    let first = hand(&[
        "--task",
        "up@cube",
        "--backend",
        "rapier",
        "--total-steps",
        "32",
    ]);
    ok(&dir, &first.iter().map(String::as_str).collect::<Vec<_>>());
    let other = hand(&["--resume", "--backend", "mujoco", "--total-steps", "64"]);
    if inhand::backends::compiled_backends().contains(&"mujoco") {
        let err = fails(&dir, &other.iter().map(String::as_str).collect::<Vec<_>>());
        assert!(err.contains("trains on `rapier`, not `mujoco`"), "{err}");
    }
    let same = hand(&["--resume", "--total-steps", "64"]);
    let text = ok(&dir, &same.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(text.contains("64 env steps"), "{text}");
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("run/run_config.json")).unwrap())
            .unwrap();
    assert_eq!(config["backend"], "rapier");
    assert_eq!(config["task_name"], "up@cube");
}
