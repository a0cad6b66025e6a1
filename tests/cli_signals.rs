//! SIGTERM and SIGINT stop `train` gracefully: the update in progress finishes, the final
//! checkpoint, metrics and curve are written, the lock is released and the exit status is 75;
//! the run then resumes. A second signal exits at once. Real subprocesses, Pendulum.
#![cfg(target_os = "linux")]

mod cli_support;

use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use cli_support::{command, ok, scratch};

const TRAIN: [&str; 11] = [
    "train",
    "--task",
    "pendulum",
    "--num-envs",
    "8",
    "--total-steps",
    "100000000",
    "--quiet",
    "--final-eval-episodes=0",
    "--out",
    "run",
];

/// Starts a long training run and waits until it has logged `rows` updates.
fn start_training(dir: &Path, rows: usize) -> Child {
    let mut child = command(dir, &TRAIN)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t = Instant::now();
    loop {
        let logged = std::fs::read_to_string(dir.join("run/metrics.csv"))
            .map(|t| t.lines().count().saturating_sub(1))
            .unwrap_or(0);
        if logged >= rows {
            return child;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!("training ended early: {status}");
        }
        assert!(t.elapsed() < Duration::from_secs(60), "no progress");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn signal(child: &Child, sig: i32) {
    // SAFETY: plain kill(2) of our own child.
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
}

fn last_update(dir: &Path) -> u64 {
    let text = std::fs::read_to_string(dir.join("run/metrics.csv")).unwrap();
    text.lines()
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

#[test]
fn sigterm_and_sigint_save_a_final_checkpoint_and_exit_75() {
    for (sig, name) in [(libc::SIGTERM, "term"), (libc::SIGINT, "int")] {
        let dir = scratch(&format!("signal-{name}"));
        let child = start_training(&dir, 2);
        signal(&child, sig);
        let t = Instant::now();
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        let text = format!("{}{err}", String::from_utf8_lossy(&out.stdout));
        assert_eq!(out.status.code(), Some(75), "{name}: {text}");
        assert!(t.elapsed() < Duration::from_secs(30), "{name}: slow stop");
        assert!(text.contains("--resume"), "{text}");
        // The final checkpoint is the last logged update.
        let update = last_update(&dir);
        let latest = std::fs::read_to_string(dir.join("run/checkpoints/latest")).unwrap();
        assert_eq!(latest.trim(), format!("update_{update:08}"), "{name}");
        assert!(dir.join("run/learning_curve.png").is_file());
        // The lock is free and the run continues from there.
        let resumed = ok(
            &dir,
            &[
                "train",
                "--out",
                "run",
                "--resume",
                "--total-steps",
                &((update + 2) * 8 * 8).to_string(),
                "--quiet",
                "--final-eval-episodes=0",
            ],
        );
        assert!(resumed.contains("trained"), "{resumed}");
        assert!(last_update(&dir) > update);
    }
}

#[test]
fn a_second_signal_exits_at_once() {
    let dir = scratch("signal-twice");
    let child = start_training(&dir, 1);
    // Two different signals (two of the same kind may merge into one while pending): the
    // second handled exits at once with 128 + its number, before any final save.
    signal(&child, libc::SIGTERM);
    signal(&child, libc::SIGINT);
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        matches!(out.status.code(), Some(130 | 143)),
        "{:?}: {err}",
        out.status
    );
    assert!(
        !err.contains("stopped by a signal; what was done is saved"),
        "{err}"
    );
}

#[test]
fn a_run_without_a_finished_checkpoint_names_the_command_that_clears_it() {
    let dir = scratch("signal-no-checkpoint");
    // What a kill -9 during the first checkpoint leaves: metrics, a lock, a torn save.
    std::fs::create_dir_all(dir.join("run/checkpoints/.update_00000001.tmp-999")).unwrap();
    std::fs::write(dir.join("run/metrics.csv"), "update,env_steps\n").unwrap();
    for extra in [&[][..], &["--resume"][..]] {
        let args = [&TRAIN[..], extra].concat();
        let out = command(&dir, &args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{extra:?}: {err}");
        assert!(
            err.contains("stopped before its first finished checkpoint")
                && err.contains("rm -r -- 'run'"),
            "{extra:?}: {err}"
        );
    }
}

/// Runs `eval args` in `dir`, sends SIGTERM after 1.5 s and checks that it stops within
/// `within` with exit status 75, saying why.
fn assert_eval_stops_on_sigterm(dir: &Path, args: &[&str], within: Duration) {
    let child = command(dir, &[&["eval"], args].concat())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    signal(&child, libc::SIGTERM);
    let t = Instant::now();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(75), "{args:?}: {err}");
    assert!(t.elapsed() < within, "{args:?}: slow stop");
    assert!(err.contains("stopped on request"), "{args:?}: {err}");
}

#[test]
fn sigterm_abandons_an_evaluation_with_exit_75() {
    let dir = scratch("signal-eval");
    let policy = Path::new(env!("CARGO_MANIFEST_DIR")).join("policies/up-cube");
    let args = [
        policy.to_str().unwrap(),
        "--backend",
        "rapier",
        "--episodes-per-object",
        "100000",
        "--out",
        "ev",
    ];
    assert_eval_stops_on_sigterm(&dir, &args, Duration::from_secs(30));
}

#[test]
fn sigterm_abandons_a_pendulum_evaluation_with_exit_75() {
    let dir = scratch("signal-eval-pendulum");
    ok(
        &dir,
        &[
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
        ],
    );
    let args = ["run", "--episodes-per-object", "100000000"];
    assert_eval_stops_on_sigterm(&dir, &args, Duration::from_secs(10));
}
