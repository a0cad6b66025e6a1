//! Exact resume: a run killed with -9 and continued with `--resume` is the run that would have
//! happened. Its metrics (clock columns aside), its final weights and its optimizer state are
//! byte-identical to an uninterrupted run with the same seed: PPO on the pendulum, PPO with a
//! GRU on the hand with randomization and short episodes on every compiled backend, DAgger, and
//! the vision student (cameras, cloud sampling streams, its GRU).

mod cli_support;

use std::path::Path;
use std::time::{Duration, Instant};

use cli_support::{command, latest_file, learning_columns, ok, scratch, weights, SMALL_VISION};

/// Starts `args` (which must write `--out run`), waits until `checkpoints/update_{at}` is
/// complete and `extra_ms` more, and kills the process with SIGKILL.
fn kill_after_checkpoint(dir: &Path, args: &[&str], at: u64, extra_ms: u64) {
    let mut child = command(dir, args).spawn().expect("the run starts");
    let checkpoint = dir.join(format!("run/checkpoints/update_{at:08}/config.json"));
    let start = Instant::now();
    while !checkpoint.is_file() {
        if let Ok(Some(status)) = child.try_wait() {
            panic!("the run ended ({status}) before checkpoint {at}");
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no checkpoint {at} in 120 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(extra_ms));
    child.kill().expect("kill -9");
    child.wait().expect("reaped");
}

/// The uninterrupted run in `dir/whole` and the killed-and-resumed one in `dir/run` agree;
/// `resume` is the command that continues it.
fn assert_resume_is_exact(
    dir: &Path,
    what: &str,
    (args, resume): (&[&str], &[&str]),
    kill_at: u64,
    extra_ms: u64,
) {
    let whole = dir.join("whole");
    std::fs::create_dir_all(&whole).unwrap();
    ok(&whole, &[args, &["--out", "run"]].concat());
    kill_after_checkpoint(dir, &[args, &["--out", "run"]].concat(), kill_at, extra_ms);
    let resumed = ok(
        dir,
        &[resume, &["--out", "run", "--resume", "--quiet"]].concat(),
    );
    assert!(
        resumed.contains("resuming exactly"),
        "{what}: the resume did not restore the run state:\n{resumed}"
    );
    let (a, b) = (whole.join("run"), dir.join("run"));
    assert_eq!(
        learning_columns(&a.join("metrics.csv")),
        learning_columns(&b.join("metrics.csv")),
        "{what}: metrics differ after kill -9 and --resume"
    );
    assert!(weights(&a) == weights(&b), "{what}: final weights differ");
    assert!(
        latest_file(&a, "optimizer.safetensors") == latest_file(&b, "optimizer.safetensors"),
        "{what}: final optimizer state differs"
    );
}

const PENDULUM: [&str; 12] = [
    "--task",
    "pendulum",
    "--num-envs",
    "8",
    "--total-steps",
    "8192",
    "--seed",
    "3",
    "--set",
    "checkpoint_every=2",
    "--quiet",
    "--final-eval-episodes=0",
];

#[test]
fn pendulum_ppo_resumes_exactly() {
    let dir = scratch("exact-resume-pendulum");
    let args = [&["train"], &PENDULUM[..]].concat();
    let resume = ["train", "--final-eval-episodes=0"];
    assert_resume_is_exact(&dir, "pendulum", (&args, &resume), 6, 37);
}

#[test]
fn hand_ppo_resumes_exactly_on_every_backend() {
    for backend in inhand::backends::compiled_backends() {
        let dir = scratch(&format!("exact-resume-hand-{backend}"));
        let args = [
            "train",
            "--task",
            "up@cube",
            "--backend",
            backend,
            "--num-envs",
            "4",
            "--total-steps",
            "1280",
            "--seed",
            "5",
            "--quiet",
            "--final-eval-episodes=0",
            "--set",
            "update.rollout_steps=32",
            "--set",
            "network.kind=gru",
            "--set",
            "checkpoint_every=1",
            // Randomization (dynamics resampled at every reset, observation and action
            // noise) and episodes short enough to end inside the run.
            "--set",
            "task.randomization.observation_noise=0.002",
            "--set",
            "task.termination.max_episode_steps=40",
        ];
        let resume = ["train", "--final-eval-episodes=0"];
        assert_resume_is_exact(&dir, backend, (&args, &resume), 4, 60);
    }
}

#[test]
fn dagger_resumes_exactly() {
    let dir = scratch("exact-resume-dagger");
    let teacher = dir.join("teacher");
    std::fs::create_dir_all(&teacher).unwrap();
    ok(
        &teacher,
        &[&["train"], &PENDULUM[..], &["--out", "run"]].concat(),
    );
    let teacher_dir = teacher.join("run");
    let teacher_arg = teacher_dir.to_str().expect("utf-8 path");
    // No --task: a student learns its teacher's task (here the pendulum, not the default cube).
    let args = [
        "distill",
        "--teacher",
        teacher_arg,
        "--num-envs",
        "8",
        "--total-steps",
        "8192",
        "--seed",
        "4",
        "--set",
        "checkpoint_every=2",
        "--set",
        "student.space=\"noisy\"",
        "--quiet",
    ];
    let resume = ["distill", "--teacher", teacher_arg];
    assert_resume_is_exact(&dir, "dagger", (&args, &resume), 6, 23);
}

#[test]
fn vision_dagger_resumes_exactly() {
    let dir = scratch("exact-resume-vision");
    let teacher = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("policies/up-cube");
    let teacher = teacher.to_str().expect("utf-8 path");
    let mut args = vec![
        "distill",
        "--teacher",
        teacher,
        "--backend",
        "rapier",
        "--num-envs",
        "2",
        "--total-steps",
        "192",
        "--seed",
        "8",
        "--quiet",
        "--set",
        "student.space=\"points\"",
    ];
    args.extend_from_slice(SMALL_VISION);
    args.extend_from_slice(&[
        "--set",
        "checkpoint_every=1",
        "--set",
        "task.termination.max_episode_steps=20",
    ]);
    let resume = ["distill", "--teacher", teacher];
    assert_resume_is_exact(&dir, "vision dagger", (&args, &resume), 2, 150);
}
