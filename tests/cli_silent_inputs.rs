//! Inputs that used to be accepted without a word (issue 39) are errors that name the key, the
//! flag or the file. Pendulum and shipped policies keep each call to seconds.

mod cli_support;

use std::path::{Path, PathBuf};

use cli_support::{fails, ok, scratch};

const TRAIN: [&str; 5] = [
    "train",
    "--task",
    "pendulum",
    "--quiet",
    "--final-eval-episodes=0",
];

fn train_fails(dir: &Path, extra: &[&str]) -> String {
    fails(dir, &[&TRAIN[..], extra].concat())
}

fn policy(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("policies")
        .join(name)
}

#[test]
fn a_set_key_that_a_flag_also_sets_is_an_error_not_ignored() {
    let dir = scratch("silent-set-flag");
    let err = train_fails(&dir, &["--num-envs", "8", "--set", "num_envs=banana"]);
    assert!(err.contains("both --num-envs and --set num_envs"), "{err}");
    let err = train_fails(
        &dir,
        &["--total-steps", "512", "--set", "total_env_steps=0"],
    );
    assert!(
        err.contains("both --total-steps and --set total_env_steps"),
        "{err}"
    );
    let err = train_fails(&dir, &["--seed", "1", "--set", " seed = 2"]);
    assert!(err.contains("both --seed and --set seed"), "{err}");
}

#[test]
fn an_unknown_backend_is_an_error_even_without_physics() {
    let dir = scratch("silent-physx");
    let err = train_fails(&dir, &["--backend", "physx", "--total-steps", "512"]);
    assert!(err.contains("unknown backend `physx`"), "{err}");
}

#[test]
fn resume_keeps_the_network_of_its_checkpoint() {
    let dir = scratch("silent-resume-prev");
    ok(
        &dir,
        &[
            &TRAIN[..],
            &["--num-envs", "8", "--total-steps", "512", "--out", "run"],
        ]
        .concat(),
    );
    let err = train_fails(
        &dir,
        &[
            "--out",
            "run",
            "--resume",
            "--total-steps",
            "1024",
            "--set",
            "network.prev_action_input=false",
        ],
    );
    assert!(
        err.contains("prev_action_input = true") && err.contains("would change its network"),
        "{err}"
    );
    let err = train_fails(
        &dir,
        &[
            "--out",
            "run",
            "--resume",
            "--total-steps",
            "1024",
            "--set",
            "network.hidden=[8]",
        ],
    );
    assert!(err.contains("hidden"), "{err}");
}

#[test]
fn init_from_a_policy_of_another_task_is_refused_unless_asked_for_as_eval_refuses_it() {
    let dir = scratch("silent-init-from");
    let up = policy("up-cube");
    let up = up.to_str().unwrap();
    let err = fails(
        &dir,
        &[
            "train",
            "--task",
            "lift@cube",
            "--init-from",
            up,
            "--num-envs",
            "8",
            "--total-steps",
            "128",
            "--quiet",
            "--final-eval-episodes=0",
            "--out",
            "run",
        ],
    );
    assert!(
        err.contains("was trained on the `up` task")
            && err.contains("--task lift@cube")
            && err.contains("--init-across-tasks"),
        "{err}"
    );
    // Asked for by name, a palm-up teacher warm-starts the palm-down table task.
    let text = ok(
        &dir,
        &[
            "train",
            "--task",
            "down-table@cube",
            "--init-from",
            up,
            "--init-across-tasks",
            "--num-envs",
            "8",
            "--total-steps",
            "128",
            "--quiet",
            "--final-eval-episodes=0",
            "--out",
            "across",
        ],
    );
    assert!(text.contains("trained 1 updates"), "{text}");
    let err = fails(
        &dir,
        &[
            "eval",
            up,
            "--task",
            "lift@cube",
            "--episodes-per-object",
            "1",
        ],
    );
    assert!(err.contains("was trained on the `up` task"), "{err}");
}

#[test]
fn a_threshold_listed_twice_is_an_error() {
    let dir = scratch("silent-thresholds");
    let up = policy("up-cube");
    let err = fails(
        &dir,
        &[
            "eval",
            up.to_str().unwrap(),
            "--success-threshold-rad",
            "0.1,0.4,0.1",
        ],
    );
    assert!(err.contains("lists 0.1 twice"), "{err}");
}

#[test]
fn tiny_vision_cameras_are_refused() {
    let dir = scratch("silent-tiny-camera");
    let err = fails(
        &dir,
        &[
            "train",
            "--task",
            "up@cube",
            "--set",
            "task.points.width_px=2",
            "--set",
            "task.points.height_px=2",
            "--num-envs",
            "8",
            "--total-steps",
            "128",
            "--final-eval-episodes=0",
            "--out",
            "run",
            "--quiet",
        ],
    );
    assert!(err.contains("2 × 2 is too small"), "{err}");
}

/// A bank file of one state for `cube` on `joints`, with `quat` as its orientation.
fn bank_text(joints: &[&str], quat: &str) -> String {
    let q = vec!["0"; joints.len()].join(", ");
    let names: Vec<String> = joints.iter().map(|j| format!("\"{j}\"")).collect();
    format!(
        r#"{{"format": "inhand-state-bank", "version": 1, "joint_names": [{}], "objects": {{"cube": [{{"joint_positions_rad": [{q}], "object_position_m": [0, 0, -0.05], "object_orientation_wxyz": {quat}}}]}}}}"#,
        names.join(", ")
    )
}

#[test]
fn bank_show_checks_the_bank_against_the_hand() {
    let dir = scratch("silent-bank");
    std::fs::write(dir.join("a.json"), bank_text(&["J0", "J1"], "[1, 0, 0, 0]")).unwrap();
    let err = fails(&dir, &["bank", "show", "a.json"]);
    assert!(
        err.contains("a.json does not fit the Shadow hand")
            && err.contains("differ from the scene's"),
        "{err}"
    );
    std::fs::write(dir.join("b.json"), bank_text(&["J0"], "[0.5, 0, 0, 0]")).unwrap();
    let err = fails(&dir, &["bank", "show", "b.json"]);
    assert!(err.contains("has norm 0.5, not 1"), "{err}");
}

#[test]
fn zero_columns_is_an_error_not_one() {
    let dir = scratch("silent-columns");
    let out = cli_support::inhand(
        &dir,
        &["objects", "show", "--columns", "0", "--out", "x.png"],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("--columns") && err.contains("0"), "{err}");
    assert!(!dir.join("x.png").exists());
}

#[test]
fn cache_entries_that_fail_their_check_are_reported_and_rebuilt() {
    let dir = scratch("silent-cache-rejected");
    let args = [
        "objects",
        "generate",
        "--set",
        "daily",
        "--count",
        "2",
        "--variants",
        "1",
        "--fast",
        "--cache",
        "cache",
        "--out",
        "set",
    ];
    let first = ok(&dir, &args);
    assert!(first.contains("0 cache entries rejected"), "{first}");
    // Damage every entry: flip a byte in the middle of each cache file.
    let mut damaged = 0;
    let mut stack = vec![dir.join("cache")];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            let mut bytes = std::fs::read(&path).unwrap();
            let middle = bytes.len() / 2;
            bytes[middle] ^= 0x5a;
            std::fs::write(&path, bytes).unwrap();
            damaged += 1;
        }
    }
    assert!(damaged >= 2, "{damaged} cache files");
    let second = ok(&dir, &args);
    assert!(
        second.contains(&format!("{damaged} cache entries under"))
            && second.contains("failed their check"),
        "{second}"
    );
    // Rebuilt and rewritten: a third run finds them whole.
    let third = ok(&dir, &args);
    assert!(third.contains("0 cache entries rejected"), "{third}");
}
