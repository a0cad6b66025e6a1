//! Checkpoints round-trip weights, optimizer state, counters and the sampling stream; a write
//! interrupted before its rename leaves the previous checkpoint the `latest` one.

use candle_core::Device;
use inhand_core::env::VecEnv;
use inhand_learners::checkpoint::{load_agent, load_optimizer, load_weights, read_meta, resolve};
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
            "hidden=[16]",
            "rollout_steps=16",
            "total_env_steps=128",
            "checkpoint_every=1",
            "normalize_observations=true",
            "normalize_values=true",
            "kl_target=0.01",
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
