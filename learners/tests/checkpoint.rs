//! Checkpoints round-trip weights, optimizer state, counters and the sampling stream; a write
//! interrupted before its rename leaves the previous checkpoint the `latest` one.

use candle_core::Device;
use inhand_core::env::VecEnv;
use inhand_learners::checkpoint::{
    load_agent, load_optimizer, load_weights, load_weights_widened, read_meta, resolve,
};
use inhand_learners::runner::{run, Learner, RunOutput, SaveContext};
use inhand_learners::{Config, Ppo};
use inhand_tasks::pendulum::PendulumVecEnv;

#[test]
fn save_resume_and_interrupted_write() {
    let dir = std::env::temp_dir().join(format!("inhand-ckpt-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    let cfg = Config::default()
        .with_overrides(&[
            "num_envs=4",
            "network.hidden=[16]",
            "update.rollout_steps=16",
            "total_env_steps=128",
            "checkpoint_every=1",
            "network.normalize_observations=true",
            "ppo.normalize_values=true",
            "ppo.kl_target=0.01",
        ])
        .unwrap();
    let mut env = PendulumVecEnv::new(4, 0).unwrap();
    let mut ppo = Ppo::new(cfg.clone(), env.spec(), &Device::Cpu).unwrap();
    let out = RunOutput {
        dir: Some(dir.clone()),
        task: "pendulum".into(),
        backend: None,
        task_config: serde_json::json!({"recorded": true}),
        show_progress: false,
        max_wall_s: None,
    };
    let summary = run(&mut ppo, &mut env, &out).unwrap();
    assert_eq!(summary.counters.updates, 2);
    assert!(dir.join("learning_curve.png").is_file() && dir.join("metrics.csv").is_file());

    let ckpt = resolve(&dir).unwrap();
    assert!(ckpt.ends_with("update_00000002"));
    let meta = read_meta(&ckpt).unwrap();
    let mut restored = Ppo::new(cfg, env.spec(), &Device::Cpu).unwrap();
    load_weights(&ckpt, &mut restored.agent).unwrap();
    load_optimizer(&ckpt, &mut restored.optim, meta.optimizer_steps).unwrap();
    restored.set_rng(meta.rng.restore());
    let (saved, loaded) = (
        ppo.optim.state_tensors().unwrap(),
        restored.optim.state_tensors().unwrap(),
    );
    assert_eq!(saved.len(), loaded.len());
    for (k, v) in &saved {
        let flat = |t: &candle_core::Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert_eq!(flat(v), flat(&loaded[k]), "{k}");
    }
    let weights = |p: &Ppo| -> Vec<Vec<f32>> {
        let data = p.agent.varmap.data().lock().unwrap();
        let mut names: Vec<_> = data.keys().cloned().collect();
        names.sort();
        names
            .iter()
            .map(|n| {
                data[n]
                    .as_tensor()
                    .flatten_all()
                    .unwrap()
                    .to_vec1::<f32>()
                    .unwrap()
            })
            .collect()
    };
    assert_eq!(weights(&ppo), weights(&restored));
    assert_eq!(restored.rng(), ppo.rng());
    // Normalizer statistics and the adapted learning rate travel with the checkpoint, and an
    // agent rebuilt for evaluation acts exactly like the trained one.
    assert_eq!(meta.value_norm, ppo.value_norm);
    assert_eq!(meta.lr_scale, Some(ppo.lr_scale));
    assert_eq!(meta.task_config, serde_json::json!({"recorded": true}));
    let (agent, _) = load_agent(&ckpt, env.spec(), &Device::Cpu).unwrap();
    assert_eq!(agent.obs_norm, ppo.agent.obs_norm);
    assert!(agent.obs_norm.as_ref().is_some_and(|n| n.count > 100.0));
    let state = agent.start(4).unwrap();
    let (mut a, mut b) = (Vec::new(), Vec::new());
    agent.env_inputs(&env, &state, &mut a);
    ppo.agent.env_inputs(&env, &state, &mut b);
    assert_eq!(a, b);
    assert!(a.iter().all(|v| v.abs() <= 5.0));

    // A save killed before its rename: only a hidden temporary directory exists.
    std::fs::create_dir_all(dir.join("checkpoints/.update_00000003.tmp-1")).unwrap();
    std::fs::write(
        dir.join("checkpoints/.update_00000003.tmp-1/model.safetensors"),
        b"partial",
    )
    .unwrap();
    assert_eq!(resolve(&dir).unwrap(), ckpt);
    // Saving again works and moves `latest`.
    restored.counters = meta.counters;
    restored.counters.updates += 1;
    let ctx = SaveContext {
        task: "pendulum".into(),
        ..SaveContext::default()
    };
    let new = restored.save(&dir.join("checkpoints"), &ctx).unwrap();
    assert_eq!(resolve(&dir).unwrap(), new);
    std::fs::remove_dir_all(&dir).ok();
}

/// A checkpoint of a tiny pendulum policy, saved into `dir`.
fn small_checkpoint(dir: &std::path::Path) -> (std::path::PathBuf, PendulumVecEnv) {
    std::fs::remove_dir_all(dir).ok();
    let cfg = Config::default()
        .with_overrides(&[
            "num_envs=2",
            "network.hidden=[8]",
            "update.rollout_steps=4",
            "total_env_steps=8",
        ])
        .unwrap();
    let env = PendulumVecEnv::new(2, 0).unwrap();
    let ppo = Ppo::new(cfg, env.spec(), &Device::Cpu).unwrap();
    let ctx = SaveContext {
        task: "pendulum".into(),
        ..SaveContext::default()
    };
    (ppo.save(dir, &ctx).unwrap(), env)
}

fn flip_byte(path: &std::path::Path, at_fraction: f64) {
    let mut bytes = std::fs::read(path).unwrap();
    let i = ((bytes.len() as f64 * at_fraction) as usize).min(bytes.len() - 1);
    bytes[i] ^= 0x10;
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn corrupt_weights_and_missing_checksums_are_refused_naming_the_file() {
    use inhand_learners::LearnError;
    let dir = std::env::temp_dir().join(format!("inhand-ckpt-sum-{}", std::process::id()));
    let (ckpt, env) = small_checkpoint(&dir);
    let meta = read_meta(&ckpt).unwrap();
    for file in ["model.safetensors", "optimizer.safetensors"] {
        let sum = &meta.checksums[file];
        assert_eq!(sum.len(), 64, "{file}: {sum}");
        let bytes = std::fs::read(ckpt.join(file)).unwrap();
        assert_eq!(*sum, inhand_learners::checkpoint::sha256_hex(&bytes));
    }
    let pristine = |f: &str| std::fs::read(ckpt.join(f)).unwrap();
    let (model, optim) = (
        pristine("model.safetensors"),
        pristine("optimizer.safetensors"),
    );
    let (agent, _) = load_agent(&ckpt, env.spec(), &Device::Cpu).unwrap();
    let expect_corrupt = |err: LearnError, file: &str| match err {
        LearnError::Checkpoint { path, reason } => {
            assert!(path.ends_with(file), "{}", path.display());
            assert!(reason.contains("corrupt"), "{reason}");
        }
        other => panic!("expected a checkpoint error naming {file}, got {other}"),
    };

    // One flipped byte in the weights (late in the file: tensor data, not the header).
    flip_byte(&ckpt.join("model.safetensors"), 0.9);
    let err = load_agent(&ckpt, env.spec(), &Device::Cpu)
        .map(|_| ())
        .unwrap_err();
    expect_corrupt(err, "model.safetensors");
    let mut ppo = Ppo::new(meta.config.clone(), env.spec(), &Device::Cpu).unwrap();
    expect_corrupt(
        load_weights(&ckpt, &mut ppo.agent).map(|_| ()).unwrap_err(),
        "model.safetensors",
    );
    std::fs::write(ckpt.join("model.safetensors"), &model).unwrap();

    // And in the optimizer moments.
    flip_byte(&ckpt.join("optimizer.safetensors"), 0.9);
    expect_corrupt(
        load_optimizer(&ckpt, &mut ppo.optim, meta.optimizer_steps).unwrap_err(),
        "optimizer.safetensors",
    );
    std::fs::write(ckpt.join("optimizer.safetensors"), &optim).unwrap();
    load_optimizer(&ckpt, &mut ppo.optim, meta.optimizer_steps).unwrap();

    let (again, _) = load_agent(&ckpt, env.spec(), &Device::Cpu).unwrap();
    assert_eq!(again.net.spec, agent.net.spec);

    // Removing the `checksums` field does not switch verification off: refused.
    let mut json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(ckpt.join("config.json")).unwrap()).unwrap();
    json.as_object_mut().unwrap().remove("checksums");
    std::fs::write(ckpt.join("config.json"), serde_json::to_vec(&json).unwrap()).unwrap();
    match load_agent(&ckpt, env.spec(), &Device::Cpu)
        .map(|_| ())
        .unwrap_err()
    {
        LearnError::Checkpoint { path, reason } => {
            assert!(path.ends_with("model.safetensors"), "{}", path.display());
            assert!(reason.contains("records no `checksums`"), "{reason}");
        }
        other => panic!("{other}"),
    }

    // A damaged `config.json` asking for a huge network is refused before it is built.
    json["net"]["hidden"] = serde_json::json!([16384, 16384]);
    std::fs::write(ckpt.join("config.json"), serde_json::to_vec(&json).unwrap()).unwrap();
    match read_meta(&ckpt).unwrap_err() {
        LearnError::Checkpoint { path, reason } => {
            assert!(path.ends_with("config.json"), "{}", path.display());
            assert!(reason.contains("bytes of weights"), "{reason}");
        }
        other => panic!("{other}"),
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[cfg(target_os = "linux")]
#[test]
fn a_failed_save_names_the_file() {
    let tensors: std::collections::HashMap<String, candle_core::Tensor> = [(
        "w".to_string(),
        candle_core::Tensor::zeros((64, 64), candle_core::DType::F32, &Device::Cpu).unwrap(),
    )]
    .into();
    let save = inhand_learners::checkpoint::save_tensors;
    // `/dev/full` opens, and every write fails with "No space left on device": a full disk.
    // (The weights are written in place, never renamed over the target.)
    if std::path::Path::new("/dev/full").exists() {
        let err = save(std::path::Path::new("/dev/full"), &tensors)
            .unwrap_err()
            .to_string();
        assert!(err.contains("/dev/full") && err.contains("space"), "{err}");
    }
    let missing = std::env::temp_dir().join("inhand-no-such-dir/sub/model.safetensors");
    let err = save(&missing, &tensors).unwrap_err().to_string();
    assert!(
        err.contains("inhand-no-such-dir/sub/model.safetensors"),
        "{err}"
    );
}

#[test]
fn shipped_policies_still_read() {
    // The checks added to `read_meta` (network bounds, size against the weights, a valid
    // learner config) must accept every checkpoint we ship.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies");
    let mut seen = 0;
    for entry in std::fs::read_dir(&root).unwrap() {
        let dir = entry.unwrap().path();
        if dir.join("config.json").is_file() {
            read_meta(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
            seen += 1;
        }
    }
    assert!(seen >= 1, "no policies under {}", root.display());
}

/// A wall-time limit ends the run after the update that passes it, with the final checkpoint
/// and curve written as at the step budget.
#[test]
fn a_wall_time_limit_stops_after_one_update_and_still_saves() {
    let dir = std::env::temp_dir().join(format!("inhand-wall-limit-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let cfg = Config::default()
        .with_overrides(&[
            "num_envs=4",
            "update.rollout_steps=16",
            "total_env_steps=6400",
        ])
        .unwrap();
    let mut env = PendulumVecEnv::new(4, 0).unwrap();
    let mut ppo = Ppo::new(cfg, env.spec(), &Device::Cpu).unwrap();
    let out = RunOutput {
        dir: Some(dir.clone()),
        task: "pendulum".into(),
        max_wall_s: Some(0.0),
        ..Default::default()
    };
    let summary = run(&mut ppo, &mut env, &out).unwrap();
    assert_eq!(summary.counters.updates, 1, "one update, then the limit");
    assert_eq!(summary.counters.env_steps, 64);
    let ckpt = summary.last_checkpoint.expect("final checkpoint written");
    assert!(ckpt.is_dir() && dir.join("learning_curve.png").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_policy_widened_onto_more_inputs_acts_as_before_and_refuses_other_changes() {
    let dir = std::env::temp_dir().join(format!("inhand-widen-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    let overrides = [
        "num_envs=2",
        "network.hidden=[8, 8]",
        "network.normalize_observations=true",
    ];
    let cfg = Config::default().with_overrides(&overrides).unwrap();
    let env = PendulumVecEnv::new(2, 0).unwrap();
    let mut narrow = Ppo::new(cfg.clone(), env.spec(), &Device::Cpu).unwrap();
    narrow.agent.observe(&[0.5, -0.2, 3.0, 0.1, 0.9, -1.0]);
    let ckpt = narrow.save(&dir, &SaveContext::default()).unwrap();

    // The same space with two more entries per row.
    let mut spec = env.spec().clone();
    spec.observation_spaces
        .push(inhand_core::env::ObservationSpace {
            name: "wide".into(),
            dim: 5,
        });
    let wide_cfg = cfg.with_overrides(&["observation_space=\"wide\""]).unwrap();
    let mut wide = Ppo::new(wide_cfg, &spec, &Device::Cpu).unwrap();
    load_weights_widened(&ckpt, &mut wide.agent, (&[0.0, 0.5], &[1.0, 0.25])).unwrap();
    let norm = wide.agent.obs_norm.as_ref().unwrap();
    assert_eq!(&norm.mean[3..], &[0.0, 0.5]);
    assert_eq!(
        &norm.mean[..3],
        &narrow.agent.obs_norm.as_ref().unwrap().mean[..]
    );

    let obs = [0.3, -0.9, 1.5, 0.8, 0.4, -0.1];
    let act = |agent: &inhand_learners::agent::Agent, rows: &[f32]| {
        let mut state = agent.start(2).unwrap();
        let mut inputs = Vec::new();
        agent.inputs(rows, &state, &mut inputs);
        let out = agent.act(&inputs, &mut state).unwrap();
        (out.mean, out.value.unwrap())
    };
    let before = act(&narrow.agent, &obs);
    for extra in [[0.0, 0.0], [5.0, -3.0]] {
        let rows: Vec<f32> = obs
            .chunks(3)
            .flat_map(|r| r.iter().copied().chain(extra))
            .collect();
        assert_eq!(act(&wide.agent, &rows), before, "new inputs {extra:?}");
    }

    // Statistics for every new input, and nothing else may differ.
    assert!(load_weights_widened(&ckpt, &mut wide.agent, (&[0.0], &[1.0])).is_err());
    let deeper = Config::default()
        .with_overrides(&[
            "num_envs=2",
            "network.hidden=[8, 16]",
            "observation_space=\"wide\"",
        ])
        .unwrap();
    let mut deeper = Ppo::new(deeper, &spec, &Device::Cpu).unwrap();
    let err = load_weights_widened(&ckpt, &mut deeper.agent, (&[0.0, 0.0], &[1.0, 1.0]))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("only the observation width may differ"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
