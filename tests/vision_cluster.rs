//! The vision student on a cluster, through the in-process transport: its workers render the
//! cameras and send their voxel clouds with the rollout; with one worker the run is `inhand
//! distill`'s bit for bit (weights and KL), with two the learner merges both workers' clouds
//! and learns from them. Small cameras, coarse voxels and a small network keep it to seconds.

mod vision_support;

use inhand::core::env::VecEnv;
use inhand_learners::checkpoint::load_agent;
use inhand_learners::cluster::{ClusterEnv, ClusterPlan, LocalTransport, WorkerSpec};
use inhand_learners::runner::{run, RunOutput, RunSummary};
use inhand_learners::{Config, LearnError, VisionDagger};
use inhand_tasks::TaskConfig;
use vision_support::{small_config, small_task, teacher_path};

const BACKEND: &str = "rapier";
const TASK: &str = "up@cube";

fn points_env(num_envs: usize, seed: u64, config: TaskConfig) -> Box<dyn VecEnv> {
    Box::new(inhand::envs::make_points_env(TASK, BACKEND, num_envs, seed, config, 1).unwrap())
}

/// Workers that build the points environment their spec describes, as the Python worker does.
fn transport() -> LocalTransport {
    LocalTransport::new(Box::new(|spec: &WorkerSpec| {
        assert!(spec.vision, "a vision run's workers are told so");
        let config: TaskConfig = serde_json::from_value(spec.task_config.clone())
            .map_err(|e| LearnError::Cluster(e.to_string()))?;
        Ok(points_env(spec.config.num_envs, spec.config.seed, config))
    }))
}

/// Weights as bits, by name.
fn weights(dagger: &VisionDagger) -> Vec<(String, Vec<u32>)> {
    inhand_learners::agent::varmap_weights(&dagger.student.varmap)
        .unwrap()
        .into_iter()
        .map(|w| (w.name, w.values.iter().map(|v| v.to_bits()).collect()))
        .collect()
}

fn kl(summary: &RunSummary) -> Vec<u64> {
    summary.rows.iter().map(|r| r.extra[0].to_bits()).collect()
}

fn local(cfg: &Config) -> (Vec<(String, Vec<u32>)>, RunSummary) {
    let mut env = points_env(cfg.num_envs, cfg.seed, small_task());
    let (teacher, _) = load_agent(&teacher_path(), env.spec(), &candle_core::Device::Cpu).unwrap();
    let mut dagger = VisionDagger::new(cfg.clone(), env.spec(), teacher).unwrap();
    let summary = run(&mut dagger, env.as_mut(), &RunOutput::default()).unwrap();
    (weights(&dagger), summary)
}

fn on_cluster(cfg: &Config, workers: usize) -> (Vec<(String, Vec<u32>)>, RunSummary) {
    let plan = ClusterPlan {
        workers,
        envs_per_worker: cfg.num_envs / workers,
        task: TASK.into(),
        backend: Some(BACKEND.into()),
        task_config: serde_json::to_value(small_task()).unwrap(),
        config: cfg.clone(),
        stats_path: None,
        teacher: Some(teacher_path()),
        vision: true,
    };
    let host = points_env(1, cfg.seed, small_task());
    let mut cluster = ClusterEnv::connect(host, Box::new(transport()), plan).unwrap();
    let (teacher, _) =
        load_agent(&teacher_path(), cluster.spec(), &candle_core::Device::Cpu).unwrap();
    let dagger = VisionDagger::new(cfg.clone(), cluster.spec(), teacher).unwrap();
    let mut learner = cluster.learner(dagger);
    let summary = run(&mut learner, &mut cluster, &RunOutput::default()).unwrap();
    (weights(&learner.learner), summary)
}

#[test]
fn one_vision_worker_is_the_local_student_bit_for_bit() {
    let cfg = small_config(2, 2, 1, 1e-3);
    let (local_weights, local_summary) = local(&cfg);
    let (cluster_weights, cluster_summary) = on_cluster(&cfg, 1);
    assert_eq!(kl(&local_summary), kl(&cluster_summary));
    assert_eq!(local_summary.counters, cluster_summary.counters);
    assert!(local_weights == cluster_weights, "weights differ");
}

#[test]
fn two_vision_workers_send_their_clouds_and_the_student_learns_from_both() {
    let cfg = small_config(2, 2, 1, 1e-3);
    let before = {
        let env = points_env(2, cfg.seed, small_task());
        let (teacher, _) =
            load_agent(&teacher_path(), env.spec(), &candle_core::Device::Cpu).unwrap();
        weights(&VisionDagger::new(cfg.clone(), env.spec(), teacher).unwrap())
    };
    let (after, summary) = on_cluster(&cfg, 2);
    assert_eq!(summary.counters.updates, 2);
    assert_eq!(summary.counters.env_steps, 2 * 16 * 2);
    assert!(summary.rows.iter().all(|r| r.extra[0].is_finite()));
    assert!(before != after, "the student did not move");
}
