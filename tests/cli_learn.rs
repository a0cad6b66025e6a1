//! The learning subcommands end to end through the real binary: `train` writes a checkpoint,
//! metrics and a learning curve; `eval` runs a checkpoint (Pendulum's episode harness, the hand
//! task's per-object harness at two thresholds) and the random baseline; bad calls fail with a
//! message instead of a panic. Each test runs in its own scratch directory.

mod cli_support;

use cli_support::{fails, inhand, ok, scratch};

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

/// `train --init-from` starts a new run from another run's weights and normalizers: with a
/// vanishing learning rate the new run's policy evaluates exactly as the one it started from,
/// and a checkpoint of another network or observation space is refused with a message.
#[test]
fn a_new_run_starts_from_another_runs_weights() {
    let dir = scratch("init-from");
    let pendulum = |out: &str, extra: &[&str]| {
        let mut args = vec![
            "train",
            "--task",
            "pendulum",
            "--num-envs",
            "8",
            "--total-steps",
            "1024",
            "--out",
            out,
            "--quiet",
        ];
        args.extend_from_slice(extra);
        ok(&dir, &args)
    };
    pendulum("first", &[]);
    let tiny_lr = [
        "--set",
        "ppo.actor_lr=1e-30",
        "--set",
        "ppo.critic_lr=1e-30",
    ];
    pendulum(
        "warm",
        &[&["--init-from", "first"][..], &tiny_lr[..]].concat(),
    );
    pendulum("cold", &tiny_lr);
    let returns = |run: &str| {
        let text = ok(
            &dir,
            &["eval", run, "--episodes-per-object", "4", "--seeds", "0"],
        );
        text.lines()
            .find(|l| l.contains("return"))
            .and_then(|l| l.split_once(": return"))
            .unwrap_or_else(|| panic!("no return line in {text}"))
            .1
            .to_string()
    };
    assert_eq!(returns("first"), returns("warm"));
    assert_ne!(returns("first"), returns("cold"));
    let err = fails(
        &dir,
        &[
            "train",
            "--task",
            "up@cube",
            "--num-envs",
            "2",
            "--total-steps",
            "32",
            "--init-from",
            "first",
            "--out",
            "hand",
            "--quiet",
        ],
    );
    assert!(
        err.contains("--init-from") && err.contains("does not fit"),
        "{err}"
    );
    let out = inhand(
        &dir,
        &[
            "train",
            "--resume",
            "--init-from",
            "first",
            "--out",
            "first",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("cannot be used with"),
        "{err}"
    );
}

#[test]
fn hand_eval_per_object_at_two_thresholds_and_random_baseline() {
    let dir = scratch("hand");
    // On the paper's `full` observation (the default preset's is `full_goal_error`), so the
    // widening below has something to widen.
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
            "--set",
            "observation_space=full",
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
    // A `full` policy widens onto `full_goal_error` (the goal error appended), and evaluates
    // there; the way back is refused.
    let widen = |from: &str, space: &str, out: &str| -> Vec<String> {
        let args = "train --task up@cube --num-envs 2 --total-steps 32 --quiet --init-from";
        let mut args: Vec<String> = args.split(' ').map(String::from).collect();
        args.extend(
            [
                from,
                "--set",
                &format!("observation_space={space}"),
                "--out",
                out,
            ]
            .map(String::from),
        );
        args
    };
    let text = ok(&dir, &strs(&widen("run", "full_goal_error", "wide")));
    assert!(text.contains("widened"), "{text}");
    let args: Vec<&str> = "eval wide --episodes-per-object 1 --seeds 0 --num-envs 1"
        .split(' ')
        .collect();
    assert!(ok(&dir, &args).contains("success"));
    let err = fails(&dir, &strs(&widen("wide", "full", "narrow")));
    assert!(err.contains("does not fit"), "{err}");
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

/// The `&str` view of owned arguments.
fn strs(args: &[String]) -> Vec<&str> {
    args.iter().map(String::as_str).collect()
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

/// Task settings reach `train` from a config file's `[task]` table and `--set task.*`; the run
/// records them, `eval` rebuilds that task (and the paper's protocol on request), and bad keys,
/// values and presets fail with messages that say what is valid.
#[test]
fn task_settings_from_file_and_set_reach_the_run_and_eval() {
    let dir = scratch("task-config");
    std::fs::write(
        dir.join("c.toml"),
        "[update]\nepochs = 2\n[task.goals]\ndistribution = \"palm_normal\"\nmin_angle_rad = 0.6\n",
    )
    .unwrap();
    let text = ok(
        &dir,
        &[
            "train",
            "--task",
            "up@cube",
            "--num-envs",
            "2",
            "--total-steps",
            "64",
            "--config",
            "c.toml",
            "--set",
            "task.termination.max_episode_steps=40",
            "--set",
            "task.randomization.observation_noise=0.002",
            "--out",
            "run",
            "--quiet",
            "--final-eval-episodes",
            "2",
        ],
    );
    assert!(text.contains("uniform random actions"), "{text}");
    let run_config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("run/run_config.json")).unwrap())
            .unwrap();
    assert_eq!(run_config["learner"]["update"]["epochs"], 2);
    assert_eq!(run_config["task"]["goals"]["distribution"], "palm_normal");
    assert_eq!(run_config["task"]["termination"]["max_episode_steps"], 40);
    assert_eq!(
        run_config["task"]["randomization"]["observation_noise"],
        0.002
    );
    let header = std::fs::read_to_string(dir.join("run/metrics.csv")).unwrap();
    for column in [
        "sigma",
        "approx_kl",
        "explained_variance",
        "final_error",
        "goal_level",
    ] {
        assert!(header.lines().next().unwrap().contains(column), "{column}");
    }
    for protocol in ["train", "paper"] {
        let text = ok(
            &dir,
            &[
                "eval",
                "run",
                "--episodes-per-object",
                "1",
                "--seeds",
                "0",
                "--num-envs",
                "2",
                "--success-threshold-rad",
                "0.4",
                "--protocol",
                protocol,
                "--out",
                protocol,
            ],
        );
        let want = if protocol == "paper" {
            "Uniform goals"
        } else {
            "PalmNormal goals"
        };
        assert!(text.contains(want), "{protocol}: {text}");
    }
    for (args, needle) in [
        (
            vec!["--set", "task.termination.sucess_threshold_rad=0.2"],
            "success_threshold_rad",
        ),
        (
            vec!["--set", "task.goals.max_angle_rad=9"],
            "goals.max_angle_rad",
        ),
        (vec!["--preset", "fancy"], "paper"),
        (vec!["--set", "nonsense=1"], "valid keys"),
    ] {
        let mut all = vec![
            "train",
            "--task",
            "up@cube",
            "--num-envs",
            "2",
            "--total-steps",
            "32",
        ];
        all.extend(args.iter().copied());
        let out = inhand(&dir, &all);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} should fail");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    }
}
