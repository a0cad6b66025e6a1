//! A run's rollouts from a cluster's workers instead of this process's environment: what
//! `train` and `distill` add when the Python package's `python -m inhand.train` (or
//! `inhand.distill`) runs them on Ray.

use std::path::PathBuf;

use inhand::core::env::VecEnv;
use inhand_learners::cluster::{ClusterEnv, ClusterPlan, Transport};
use inhand_learners::Config;
use inhand_tasks::TaskConfig;

use super::learn::{task_config_json, RunArgs, RunTarget};

/// A cluster to train on instead of an environment in this process: the Python package's
/// `python -m inhand.train` passes its Ray transport.
pub struct ClusterLaunch {
    /// Rollout workers.
    pub workers: usize,
    /// Environments per worker (`num_envs` of the run is workers × this).
    pub envs_per_worker: usize,
    /// How the learner reaches them.
    pub transport: Box<dyn Transport>,
}

/// Where a run's rollouts come from.
pub(super) enum RunEnv {
    Local(Box<dyn VecEnv>),
    Cluster(ClusterEnv),
}

impl RunEnv {
    pub(super) fn as_mut(&mut self) -> &mut dyn VecEnv {
        match self {
            RunEnv::Local(env) => env.as_mut(),
            RunEnv::Cluster(env) => env,
        }
    }

    /// Why `--resume` cannot continue the episodes exactly here (`None`: it can).
    pub(super) fn exact_resume_refused(&self) -> Option<&'static str> {
        match self {
            RunEnv::Cluster(c) if !c.restores_run_states() => {
                Some("a cluster of several workers has no single run state")
            }
            _ => None,
        }
    }
}

/// A cluster run's `num_envs`: workers × envs per worker (a different `--num-envs` is an
/// error).
pub(super) fn set_cluster_envs(
    args: &mut RunArgs,
    cluster: Option<&ClusterLaunch>,
) -> anyhow::Result<()> {
    let Some(c) = cluster else {
        return Ok(());
    };
    let total = c
        .workers
        .checked_mul(c.envs_per_worker)
        .filter(|&n| n > 0)
        .ok_or_else(|| {
            anyhow::anyhow!(
                "--workers {} × --envs-per-worker {} must be at least one environment",
                c.workers,
                c.envs_per_worker
            )
        })?;
    match args.num_envs {
        Some(n) if n != total => anyhow::bail!(
            "--num-envs {n} is not --workers × --envs-per-worker = {} × {} = {total}: give --envs-per-worker only",
            c.workers,
            c.envs_per_worker
        ),
        _ => args.num_envs = Some(total),
    }
    Ok(())
}

/// The run's environment: `env` itself, or the cluster's workers with `env` (one instance) as
/// the learner's host; `teacher` for a DAgger student's workers.
pub(super) fn run_env(
    env: Box<dyn VecEnv>,
    cluster: Option<ClusterLaunch>,
    target: &RunTarget,
    task_config: &Option<TaskConfig>,
    cfg: &Config,
    teacher: Option<PathBuf>,
) -> anyhow::Result<RunEnv> {
    Ok(match cluster {
        None => RunEnv::Local(env),
        Some(c) => RunEnv::Cluster(ClusterEnv::connect(
            env,
            c.transport,
            ClusterPlan {
                workers: c.workers,
                envs_per_worker: c.envs_per_worker,
                task: target.task.clone(),
                backend: task_config.as_ref().map(|_| target.backend.clone()),
                task_config: task_config_json(task_config)?,
                config: cfg.clone(),
                stats_path: Some(target.dir.join("cluster.json")),
                // Workers may run in another directory: give them the teacher's absolute path.
                teacher: teacher.map(|p| p.canonicalize().unwrap_or(p)),
                vision: super::learn::reads_points(cfg),
            },
        )?),
    })
}

/// Prints what a cluster run went through.
pub(super) fn print_cluster_stats(cluster: &ClusterEnv) -> anyhow::Result<()> {
    let stats = cluster.stats()?;
    println!(
        "cluster: {} workers, {} answered the last update; {} failed replies, {} refused batches (cluster.json)",
        stats.workers, stats.live_workers, stats.failed_replies, stats.refused_batches
    );
    Ok(())
}
