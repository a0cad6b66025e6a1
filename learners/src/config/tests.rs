//! Tests of the learner configuration: presets, files, overrides and bounds.

use super::*;

#[test]
fn defaults_are_the_paper_table() {
    let c = Config::default();
    assert_eq!(
        (
            c.ppo.actor_lr,
            c.ppo.critic_lr,
            c.update.epochs,
            c.update.minibatches
        ),
        (3e-4, 1e-3, 8, 5)
    );
    assert_eq!(
        (c.ppo.clip, c.ppo.gae_lambda, c.ppo.gamma, c.ppo.value_coef),
        (0.1, 0.95, 0.99, 0.0005)
    );
    assert_eq!(c.rollout_steps_for(NetworkKind::Mlp), 8);
    assert_eq!(c.rollout_steps_for(NetworkKind::Gru), 50);
}

#[test]
fn overrides_and_files() {
    let c = Config::default()
        .with_overrides(&[
            "network.kind=gru",
            "network.hidden=[64, 64]",
            "ppo.actor_lr=1e-3",
        ])
        .unwrap();
    assert_eq!(c.network.kind, NetworkKind::Gru);
    assert_eq!(c.network.hidden, vec![64, 64]);
    assert_eq!(c.ppo.actor_lr, 1e-3);
    assert!(Config::default().with_overrides(&["nope=1"]).is_err());
    assert!(Config::default()
        .with_overrides(&["update.epochs=0"])
        .is_err());
    assert!(Config::default()
        .with_overrides(&["update.epochs"])
        .is_err());
    let dir = std::env::temp_dir().join(format!("inhand-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let toml_path = dir.join("c.toml");
    std::fs::write(&toml_path, "num_envs = 8\n[network]\nkind = \"gru\"\n").unwrap();
    let t = Config::from_file(&toml_path).unwrap();
    assert_eq!((t.num_envs, t.network.kind), (8, NetworkKind::Gru));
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
    assert!(err(&["network.hidden=[]"]).contains("network.hidden"));
    assert!(err(&["num_envs=100000000"]).contains("num_envs = 100000000"));
    assert!(err(&["threads=100000"]).contains("threads = 100000"));
    let one_update = err(&["update.rollout_steps=100000", "total_env_steps=128"]);
    assert!(one_update.contains("total_env_steps = 128"), "{one_update}");
    assert!(err(&["total_env_steps=0"]).contains("total_env_steps = 0"));
    assert!(err(&["update.adam_beta1=1.5"]).contains("update.adam_beta1"));
    assert!(err(&["network.init_log_std=1e30"]).contains("network.init_log_std"));
    assert!(err(&["ppo.max_log_std=5.0"]).contains("ppo.max_log_std"));
    assert!(err(&["student.aux_coef=-1.0"]).contains("student.aux_coef"));
    assert!(err(&["student.replay_rollouts=0"]).contains("student.replay_rollouts = 0"));
    assert!(err(&["student.update_fraction=0"]).contains("student.update_fraction = 0"));
    assert!(err(&["student.update_fraction=1.5"]).contains("student.update_fraction = 1.5"));
    let negative = err(&["student.encoder_grad_fraction=-0.5"]);
    assert!(
        negative.contains("student.encoder_grad_fraction = -0.5"),
        "{negative}"
    );
    assert!(err(&["student.teacher_action_prob=1.5"]).contains("student.teacher_action_prob = 1.5"));
    let crossed = err(&["ppo.min_log_std=-1.0", "ppo.max_log_std=-2.0"]);
    assert!(crossed.contains("is above ppo.max_log_std"), "{crossed}");
    assert!(err(&["ppo.actor_lr=-1"]).contains("ppo.actor_lr"));
    // 64 envs × 8 steps = 512 rows; a GRU's minibatches split 64 sequences.
    let many = err(&["update.minibatches=1000000"]);
    assert!(
        many.contains("update.minibatches = 1000000 is more than the 512 rows"),
        "{many}"
    );
    assert!(err(&["update.minibatches=513"]).contains("update.minibatches = 513"));
    assert!(Config::default()
        .with_overrides(&["update.minibatches=512"])
        .is_ok());
    let gru = [
        "network.kind=\"gru\"",
        "student.network=\"gru\"",
        "update.minibatches=65",
    ];
    assert!(err(&gru).contains("update.minibatches = 65"));
    let dir = std::env::temp_dir().join(format!("inhand-config-inf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("c.toml");
    std::fs::write(
        &path,
        "[ppo]\nactor_lr = inf\n[task.rewards]\nsuccess_bonus = nan\n",
    )
    .unwrap();
    let text = Config::from_file(&path).unwrap_err().to_string();
    assert!(
        text.contains("`ppo.actor_lr` is not a finite number"),
        "{text}"
    );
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

#[test]
fn flat_keys_are_errors_that_name_their_nested_place() {
    let err = |items: &[&str]| {
        Config::default()
            .with_overrides(items)
            .expect_err("a flat key must be refused")
            .to_string()
    };
    let text = err(&["actor_lr=1e-3"]);
    assert!(text.contains("`actor_lr` is now `ppo.actor_lr`"), "{text}");
    assert!(err(&["network=gru"]).contains("`network` is now `network.kind`"));
    assert!(err(&["student_vision.stage_channels=[8]"])
        .contains("`student_vision.stage_channels` is now `vision.stage_channels`"));
    assert!(err(&["student_lr=1e-3"]).contains("`student.lr`"));
    // A config file too, whatever its format.
    let table = serde_json::json!({"gamma": 0.9, "num_envs": 8});
    let text = Config::default()
        .with_table(&table)
        .unwrap_err()
        .to_string();
    assert!(text.contains("`gamma` is now `ppo.gamma`"), "{text}");
    let nested = serde_json::json!({"ppo": {"gamma": 0.9}, "network": {"kind": "gru"}});
    let c = Config::default().with_table(&nested).unwrap();
    assert_eq!((c.ppo.gamma, c.network.kind), (0.9, NetworkKind::Gru));
}

#[test]
fn a_flat_checkpoint_config_migrates_to_the_same_settings() {
    // Every key of the flat layout, each at a value other than its default.
    let flat: serde_json::Value = serde_json::from_str(
        r#"{
        "seed": 3, "num_envs": 16, "total_env_steps": 5000, "network": "gru",
        "hidden": [32, 16], "gru_hidden": 24, "post_gru": [8], "prev_action_input": false,
        "init_log_std": -1.5, "observation_space": "reduced", "actor_lr": 1e-3,
        "critic_lr": 2e-3, "adam_beta1": 0.8, "adam_beta2": 0.99, "adam_eps": 1e-6,
        "epochs": 3, "minibatches": 2, "clip": 0.3, "gae_lambda": 0.9, "gamma": 0.97,
        "value_coef": 0.5, "entropy_coef": 0.01, "rollout_steps": 12, "anneal_lr": true,
        "max_grad_norm": 0.7, "normalize_advantages": false, "reward_scale": 0.1,
        "normalize_observations": true, "observation_clip": 4.0, "normalize_values": true,
        "kl_target": 0.02, "adaptive_lr_bounds": [1e-5, 1e-3], "min_log_std": -3.0,
        "max_log_std": -0.5, "student_space": "points", "student_network": "gru",
        "student_lr": 5e-4, "student_state_dependent_std": false, "student_deterministic": true,
        "student_aux_coef": 0.3, "student_replay_rollouts": 2,
        "student_vision": {"stage_channels": [8, 8]}, "checkpoint_every": 7, "threads": 1
    }"#,
    )
    .unwrap();
    assert_eq!(flat.as_object().unwrap().len(), MOVED_KEYS.len() + 6);
    let mut value = flat.clone();
    let moved = migrate_flat_keys(&mut value).unwrap();
    assert_eq!(moved.len(), MOVED_KEYS.len());
    let c: Config = serde_json::from_value(value).unwrap();
    let expected = Config {
        seed: 3,
        num_envs: 16,
        total_env_steps: 5000,
        observation_space: Some("reduced".into()),
        network: NetworkConfig {
            kind: NetworkKind::Gru,
            hidden: vec![32, 16],
            gru_hidden: 24,
            post_gru: vec![8],
            prev_action_input: false,
            init_log_std: -1.5,
            normalize_observations: true,
            observation_clip: 4.0,
        },
        update: UpdateConfig {
            rollout_steps: Some(12),
            epochs: 3,
            minibatches: 2,
            max_grad_norm: 0.7,
            adam_beta1: 0.8,
            adam_beta2: 0.99,
            adam_eps: 1e-6,
        },
        ppo: PpoConfig {
            actor_lr: 1e-3,
            critic_lr: 2e-3,
            anneal_lr: true,
            kl_target: 0.02,
            adaptive_lr_bounds: [1e-5, 1e-3],
            clip: 0.3,
            gae_lambda: 0.9,
            gamma: 0.97,
            value_coef: 0.5,
            entropy_coef: 0.01,
            normalize_advantages: false,
            reward_scale: 0.1,
            normalize_values: true,
            min_log_std: Some(-3.0),
            max_log_std: Some(-0.5),
        },
        student: StudentConfig {
            space: Some("points".into()),
            network: NetworkKind::Gru,
            lr: 5e-4,
            state_dependent_std: false,
            deterministic: true,
            aux_coef: 0.3,
            replay_rollouts: 2,
            // Newer than the flat layout: their defaults.
            update_fraction: 1.0,
            encoder_grad_fraction: 1.0,
            teacher_action_prob: 0.0,
            teacher_action_decay_env_steps: 0,
        },
        vision: SparseImpalaConfig {
            stage_channels: vec![8, 8],
            ..SparseImpalaConfig::default()
        },
        checkpoint_every: 7,
        threads: 1,
    };
    assert_eq!(c, expected);
    // The nested layout reads back as itself; a key in both layouts is refused.
    let nested = serde_json::to_value(&expected).unwrap();
    let mut again = nested.clone();
    assert!(migrate_flat_keys(&mut again).unwrap().is_empty());
    assert_eq!(again, nested);
    let mut both = nested;
    both["gamma"] = serde_json::json!(0.5);
    assert!(migrate_flat_keys(&mut both)
        .unwrap_err()
        .contains("`gamma`"));
}
