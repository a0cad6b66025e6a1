//! The cluster learner on Pendulum through the in-process transport: with one worker it is
//! `inhand train`'s loop bit for bit (MLP and GRU, normalizers on); with two it merges both
//! rollouts; a refused NaN batch and a replaced worker lose no update and count none twice; a
//! worker built on something else is refused at the handshake.

use candle_core::Device;
use inhand_core::env::VecEnv;
use inhand_learners::checkpoint::{load_agent, resolve};
use inhand_learners::cluster::{
    ClusterEnv, ClusterPlan, Fault, LocalTransport, RolloutWorker, WorkerSpec,
};
use inhand_learners::metrics::MetricsRow;
use inhand_learners::runner::{run, RunOutput, RunSummary};
use inhand_learners::{Config, Dagger, Ppo};
use inhand_tasks::pendulum::PendulumVecEnv;

fn config(network: &str, num_envs: usize) -> Config {
    Config::default()
        .with_overrides(&[
            "seed=5",
            &format!("num_envs={num_envs}"),
            "update.rollout_steps=16",
            &format!("total_env_steps={}", 6 * 16 * num_envs),
            &format!("network.kind=\"{network}\""),
            "network.hidden=[16]",
            "network.gru_hidden=8",
            "network.post_gru=[8]",
            "update.minibatches=2",
            "update.epochs=2",
            "network.normalize_observations=true",
            "ppo.normalize_values=true",
            "threads=1",
        ])
        .expect("valid test config")
}

fn pendulum_factory() -> LocalTransport {
    LocalTransport::new(Box::new(|spec: &WorkerSpec| {
        Ok(
            Box::new(PendulumVecEnv::new(spec.config.num_envs, spec.config.seed)?)
                as Box<dyn VecEnv>,
        )
    }))
}

fn plan(cfg: &Config, workers: usize) -> ClusterPlan {
    ClusterPlan {
        workers,
        envs_per_worker: cfg.num_envs / workers,
        task: "pendulum".into(),
        backend: None,
        task_config: serde_json::Value::Null,
        config: cfg.clone(),
        stats_path: None,
        teacher: None,
        vision: false,
    }
}

fn weights(ppo: &Ppo) -> Vec<(String, Vec<u32>)> {
    ppo.agent
        .weights()
        .unwrap()
        .into_iter()
        .map(|w| (w.name, w.values.iter().map(|v| v.to_bits()).collect()))
        .collect()
}

/// A metrics row without its clocks, floats as bits (NaN-safe equality).
fn learned(row: &MetricsRow) -> (u64, u64, usize, Vec<u64>) {
    let mut values = vec![row.mean_return.to_bits(), row.success_rate.to_bits()];
    values.extend(row.extra.iter().map(|v| v.to_bits()));
    (row.update, row.env_steps, row.episodes, values)
}

fn local_run(cfg: &Config) -> (Vec<(String, Vec<u32>)>, RunSummary) {
    let mut env = PendulumVecEnv::new(cfg.num_envs, cfg.seed).unwrap();
    let mut ppo = Ppo::new(cfg.clone(), env.spec(), &Device::Cpu).unwrap();
    let summary = run(&mut ppo, &mut env, &RunOutput::default()).unwrap();
    (weights(&ppo), summary)
}

fn cluster_run(
    cfg: &Config,
    workers: usize,
    transport: LocalTransport,
) -> (Vec<(String, Vec<u32>)>, RunSummary, ClusterEnv) {
    let host = Box::new(PendulumVecEnv::new(1, cfg.seed).unwrap());
    let mut cluster = ClusterEnv::connect(host, Box::new(transport), plan(cfg, workers)).unwrap();
    let ppo = Ppo::new(cfg.clone(), cluster.spec(), &Device::Cpu).unwrap();
    let mut learner = cluster.learner(ppo);
    let summary = run(&mut learner, &mut cluster, &RunOutput::default()).unwrap();
    (weights(&learner.learner), summary, cluster)
}

#[test]
fn one_worker_is_the_local_run_bit_for_bit() {
    for network in ["mlp", "gru"] {
        let cfg = config(network, 4);
        let (local_weights, local) = local_run(&cfg);
        let (cluster_weights, clustered, _) = cluster_run(&cfg, 1, pendulum_factory());
        assert_eq!(local.rows.len(), 6);
        assert_eq!(
            local.rows.iter().map(learned).collect::<Vec<_>>(),
            clustered.rows.iter().map(learned).collect::<Vec<_>>(),
            "{network}: metrics"
        );
        assert!(
            local_weights == cluster_weights,
            "{network}: weights differ"
        );
    }
}

#[test]
fn two_workers_merge_both_rollouts_and_differ_from_one() {
    let cfg = config("mlp", 4);
    let (one, _, _) = cluster_run(&cfg, 1, pendulum_factory());
    let (two, summary, cluster) = cluster_run(&cfg, 2, pendulum_factory());
    assert!(one != two, "two workers collect other episodes than one");
    // Every update learned from both workers' 2 × 16 × 2 rows.
    for (k, row) in summary.rows.iter().enumerate() {
        assert_eq!(row.env_steps, (k as u64 + 1) * 64);
    }
    let stats = cluster.stats().unwrap();
    assert_eq!((stats.workers, stats.live_workers), (2, 2));
    assert_eq!((stats.refused_batches, stats.failed_replies), (0, 0));
    // Deterministic: the same run again gives the same weights.
    let (again, _, _) = cluster_run(&cfg, 2, pendulum_factory());
    assert!(two == again);
}

#[test]
fn a_nan_batch_is_refused_and_a_failed_worker_replaced_without_losing_an_update() {
    let cfg = config("mlp", 4);
    let mut transport = pendulum_factory();
    transport.inject(1, 1, Fault::Poison);
    transport.inject(3, 0, Fault::Fail);
    let (_, summary, cluster) = cluster_run(&cfg, 2, transport);
    let stats = cluster.stats().unwrap();
    assert_eq!(stats.refused_batches, 1);
    assert_eq!(stats.failed_replies, 1);
    assert_eq!(stats.live_workers, 2, "the replacement answers");
    // Updates 2 and 4 learned from one worker's 32 rows; every other from both (64).
    let steps: Vec<u64> = summary.rows.iter().map(|r| r.env_steps).collect();
    let per_update: Vec<u64> = steps
        .iter()
        .scan(0, |prev, &s| {
            let d = s - *prev;
            *prev = s;
            Some(d)
        })
        .collect();
    assert_eq!(&per_update[..5], &[64, 32, 64, 32, 64]);
    assert!(summary
        .rows
        .iter()
        .all(|r| r.extra.iter().all(|v| !v.is_infinite())));
    let updates: Vec<u64> = summary.rows.iter().map(|r| r.update).collect();
    assert_eq!(updates, (1..=updates.len() as u64).collect::<Vec<_>>());
}

#[test]
fn the_handshake_refuses_a_worker_built_on_something_else() {
    let cfg = config("mlp", 4);
    // A worker whose environment has other sizes than the spec asked for.
    let wrong = LocalTransport::new(Box::new(|_spec: &WorkerSpec| {
        Ok(Box::new(PendulumVecEnv::new(3, 0)?) as Box<dyn VecEnv>)
    }));
    let host = Box::new(PendulumVecEnv::new(1, 0).unwrap());
    let err = ClusterEnv::connect(host, Box::new(wrong), plan(&cfg, 2))
        .err()
        .expect("refused")
        .to_string();
    assert!(
        err.contains("worker 0") && err.contains("3 instances"),
        "{err}"
    );
    // DAgger's mixture follows the run's env steps, which no worker counts.
    let mut mixed = cfg.clone();
    mixed.student.teacher_action_prob = 0.5;
    let err = ClusterEnv::connect(
        Box::new(PendulumVecEnv::new(1, 0).unwrap()),
        Box::new(pendulum_factory()),
        plan(&mixed, 2),
    )
    .err()
    .expect("refused")
    .to_string();
    assert!(err.contains("student.teacher_action_prob"), "{err}");
    // A worker of another version refuses the spec.
    let spec = WorkerSpec {
        version: "0.0.0-other".into(),
        worker: 1,
        workers: 2,
        restarts: 0,
        run_seed: 0,
        task: "pendulum".into(),
        backend: None,
        task_config: serde_json::Value::Null,
        config: Config { num_envs: 2, ..cfg },
        followed: true,
        teacher: None,
        vision: false,
    };
    let env = Box::new(PendulumVecEnv::new(2, 0).unwrap());
    let err = RolloutWorker::new(spec, env, &Device::Cpu)
        .err()
        .expect("refused")
        .to_string();
    assert!(
        err.contains("0.0.0-other") && err.contains("same version"),
        "{err}"
    );
}

#[test]
fn a_dagger_student_on_one_worker_is_the_local_run_bit_for_bit() {
    // A small teacher, saved where the workers load it from.
    let dir = std::env::temp_dir().join(format!("inhand-cluster-dagger-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let cfg = config("mlp", 4);
    let mut env = PendulumVecEnv::new(cfg.num_envs, cfg.seed).unwrap();
    let mut teacher = Ppo::new(cfg.clone(), env.spec(), &Device::Cpu).unwrap();
    let out = RunOutput {
        dir: Some(dir.clone()),
        task: "pendulum".into(),
        ..RunOutput::default()
    };
    run(&mut teacher, &mut env, &out).unwrap();
    let teacher_path = resolve(&dir).unwrap();
    let student_cfg = Config {
        total_env_steps: 4 * 16 * 4,
        ..cfg.clone()
    };
    let dagger = |spec: &inhand_core::env::EnvSpec| {
        let (teacher, _) = load_agent(&teacher_path, spec, &Device::Cpu).unwrap();
        let mut d = Dagger::new(student_cfg.clone(), spec, teacher, &Device::Cpu).unwrap();
        d.teacher_path = Some(teacher_path.clone());
        d
    };
    let student_weights = |d: &Dagger| -> Vec<Vec<u32>> {
        d.student
            .weights()
            .unwrap()
            .into_iter()
            .map(|w| w.values.iter().map(|v| v.to_bits()).collect())
            .collect()
    };
    let mut env = PendulumVecEnv::new(4, student_cfg.seed).unwrap();
    let mut local = dagger(env.spec());
    let local_summary = run(&mut local, &mut env, &RunOutput::default()).unwrap();

    let host = Box::new(PendulumVecEnv::new(1, student_cfg.seed).unwrap());
    let mut plan = plan(&student_cfg, 1);
    plan.teacher = Some(teacher_path.clone());
    let mut cluster = ClusterEnv::connect(host, Box::new(pendulum_factory()), plan).unwrap();
    let mut learner = cluster.learner(dagger(cluster.spec()));
    let summary = run(&mut learner, &mut cluster, &RunOutput::default()).unwrap();
    assert_eq!(local_summary.rows.len(), 4);
    assert_eq!(
        local_summary.rows.iter().map(learned).collect::<Vec<_>>(),
        summary.rows.iter().map(learned).collect::<Vec<_>>()
    );
    assert!(student_weights(&local) == student_weights(&learner.learner));
    let _ = std::fs::remove_dir_all(&dir);
}
