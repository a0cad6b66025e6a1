//! Tests of the learner configuration: presets, files, overrides and bounds.

use super::*;

#[test]
fn defaults_are_the_paper_table() {
    let c = Config::default();
    assert_eq!(
        (c.actor_lr, c.critic_lr, c.epochs, c.minibatches),
        (3e-4, 1e-3, 8, 5)
    );
    assert_eq!(
        (c.clip, c.gae_lambda, c.gamma, c.value_coef),
        (0.1, 0.95, 0.99, 0.0005)
    );
    assert_eq!(c.rollout_steps_for(NetworkKind::Mlp), 8);
    assert_eq!(c.rollout_steps_for(NetworkKind::Gru), 50);
}

#[test]
fn overrides_and_files() {
    let c = Config::default()
        .with_overrides(&["network=gru", "hidden=[64, 64]", "actor_lr=1e-3"])
        .unwrap();
    assert_eq!(c.network, NetworkKind::Gru);
    assert_eq!(c.hidden, vec![64, 64]);
    assert_eq!(c.actor_lr, 1e-3);
    assert!(Config::default().with_overrides(&["nope=1"]).is_err());
    assert!(Config::default().with_overrides(&["epochs=0"]).is_err());
    assert!(Config::default().with_overrides(&["epochs"]).is_err());
    let dir = std::env::temp_dir().join(format!("inhand-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let toml_path = dir.join("c.toml");
    std::fs::write(&toml_path, "num_envs = 8\nnetwork = \"gru\"\n").unwrap();
    let t = Config::from_file(&toml_path).unwrap();
    assert_eq!((t.num_envs, t.network), (8, NetworkKind::Gru));
    let json_path = dir.join("c.json");
    std::fs::write(&json_path, "{\"num_envs\": 4, \"typo\": 1}").unwrap();
    assert!(matches!(
        Config::from_file(&json_path),
        Err(LearnError::Config(_))
    ));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_sizes_and_numbers_are_errors_that_name_the_key() {
    let err = |items: &[&str]| {
        Config::default()
            .with_overrides(items)
            .expect_err("must be refused")
            .to_string()
    };
    assert!(err(&["hidden=[]"]).contains("hidden"));
    assert!(err(&["num_envs=100000000"]).contains("num_envs = 100000000"));
    assert!(err(&["threads=100000"]).contains("threads = 100000"));
    let one_update = err(&["rollout_steps=100000", "total_env_steps=128"]);
    assert!(one_update.contains("total_env_steps = 128"), "{one_update}");
    assert!(err(&["total_env_steps=0"]).contains("total_env_steps = 0"));
    assert!(err(&["adam_beta1=1.5"]).contains("adam_beta1"));
    assert!(err(&["init_log_std=1e30"]).contains("init_log_std"));
    assert!(err(&["max_log_std=5.0"]).contains("max_log_std"));
    assert!(err(&["student_aux_coef=-1.0"]).contains("student_aux_coef"));
    assert!(err(&["student_replay_rollouts=0"]).contains("student_replay_rollouts = 0"));
    let crossed = err(&["min_log_std=-1.0", "max_log_std=-2.0"]);
    assert!(crossed.contains("is above max_log_std"), "{crossed}");
    assert!(err(&["actor_lr=-1"]).contains("actor_lr"));
    // 64 envs × 8 steps = 512 rows; a GRU's minibatches split 64 sequences.
    let many = err(&["minibatches=1000000"]);
    assert!(
        many.contains("minibatches = 1000000 is more than the 512 rows"),
        "{many}"
    );
    assert!(err(&["minibatches=513"]).contains("minibatches = 513"));
    assert!(Config::default()
        .with_overrides(&["minibatches=512"])
        .is_ok());
    let gru = [
        "network=\"gru\"",
        "student_network=\"gru\"",
        "minibatches=65",
    ];
    assert!(err(&gru).contains("minibatches = 65"));
    let dir = std::env::temp_dir().join(format!("inhand-config-inf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("c.toml");
    std::fs::write(
        &path,
        "actor_lr = inf\n[task.rewards]\nsuccess_bonus = nan\n",
    )
    .unwrap();
    let text = Config::from_file(&path).unwrap_err().to_string();
    assert!(text.contains("`actor_lr` is not a finite number"), "{text}");
    // A key given twice in a JSON file is an error naming it, at any depth.
    let json = dir.join("c.json");
    std::fs::write(&json, r#"{"epochs": 2, "epochs": 3}"#).unwrap();
    let text = read_config_file(&json).unwrap_err().to_string();
    assert!(text.contains("duplicate key `epochs`"), "{text}");
    std::fs::write(&json, r#"{"task": {"rewards": {"a": 1, "a": 2}}}"#).unwrap();
    let text = read_config_file(&json).unwrap_err().to_string();
    assert!(text.contains("duplicate key `a`"), "{text}");
    std::fs::write(&path, "[task.rewards]\nsuccess_bonus = nan\n").unwrap();
    let text = read_config_file(&path).unwrap_err().to_string();
    assert!(text.contains("task.rewards.success_bonus"), "{text}");
    std::fs::remove_dir_all(&dir).ok();
}
