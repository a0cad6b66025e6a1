//! Same seed, same backend → the same training run on one thread and on two: every metrics
//! column except the clock ones, and the saved weights byte for byte. The thread count reaches
//! both the env's worker pool and the matrix products (`threads` sets `RAYON_NUM_THREADS` when
//! the caller has not), so the test clears the variable the other CLI tests pin.

mod cli_support;

use std::path::Path;

use cli_support::{command, learning_columns, scratch, weights};

fn train_on(dir: &Path, backend: &str, threads: usize, out: &str) {
    let threads = format!("threads={threads}");
    let args = [
        "train",
        "--task",
        "up@cube",
        "--backend",
        backend,
        "--num-envs",
        "8",
        "--total-steps",
        "1024",
        "--seed",
        "5",
        "--quiet",
        "--final-eval-episodes=0",
        "--set",
        "update.rollout_steps=32",
        "--set",
        &threads,
        "--out",
        out,
    ];
    let output = command(dir, &args)
        .env_remove("RAYON_NUM_THREADS")
        .output()
        .expect("the inhand binary runs");
    assert!(
        output.status.success(),
        "inhand {args:?} failed:\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
}

#[test]
fn one_and_two_threads_train_the_same_policy() {
    let dir = scratch("determinism-threads");
    for backend in inhand::backends::compiled_backends() {
        let one = format!("{backend}-1");
        let two = format!("{backend}-2");
        train_on(&dir, backend, 1, &one);
        train_on(&dir, backend, 2, &two);
        let (one, two) = (dir.join(one), dir.join(two));
        assert_eq!(
            learning_columns(&one.join("metrics.csv")),
            learning_columns(&two.join("metrics.csv")),
            "{backend}: metrics differ between 1 and 2 threads"
        );
        assert!(
            weights(&one) == weights(&two),
            "{backend}: weights differ between 1 and 2 threads"
        );
    }
}
