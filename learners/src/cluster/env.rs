//! The cluster as the training loop's environment ([`ClusterEnv`]), what it shares with the
//! learner, and the transport it reaches the workers through.

use std::path::PathBuf;
use std::sync::{Arc, Mutex, MutexGuard};

use inhand_core::env::{EnvError, EnvSpec, EpisodeRecord, VecEnv};
use serde::Serialize;

use super::collector::Collector;
use super::learner::ClusterLearner;
use super::messages::{Hello, WorkerRunState, WorkerSpec, VERSION};
use crate::config::Config;
use crate::error::{LearnError, Result};

/// A worker's answer to one broadcast.
#[derive(Clone, Debug)]
pub enum WorkerReply {
    /// Its encoded [`Report`](super::messages::Report).
    Report(Vec<u8>),
    /// It failed (died, lost its node, raised); the transport has replaced or dropped it.
    Failed {
        /// The worker's index.
        worker: usize,
        /// What happened, for the log.
        reason: String,
    },
}

/// How the learner reaches its workers: Ray actors in the Python package
/// (`inhand.cluster`), threads of this process in [`super::LocalTransport`].
pub trait Transport: Send {
    /// Starts one worker per spec (in order) and returns their handshakes.
    fn start(&mut self, specs: &[WorkerSpec]) -> Result<Vec<Hello>>;
    /// Sends `broadcast` to every live worker and returns their replies, in worker order. A
    /// failed worker is replaced (with `restarts` one higher) or dropped by the transport.
    fn collect(&mut self, broadcast: &[u8]) -> Result<Vec<WorkerReply>>;
    /// Worker 0's run state ([`WorkerRunState`] as JSON bytes), for a one-worker run's
    /// checkpoint.
    fn run_state(&mut self) -> Result<Vec<u8>>;
}

/// What is the same for every worker of a run.
#[derive(Clone, Debug)]
pub struct ClusterPlan {
    /// Workers to start.
    pub workers: usize,
    /// Instances per worker.
    pub envs_per_worker: usize,
    /// Task name.
    pub task: String,
    /// Physics backend (`None` for tasks without one).
    pub backend: Option<String>,
    /// The resolved task configuration.
    pub task_config: serde_json::Value,
    /// The run's learner settings (`num_envs` = workers × envs per worker).
    pub config: Config,
    /// Where `cluster.json` (workers, failures, refused batches) is kept up to date.
    pub stats_path: Option<PathBuf>,
    /// A DAgger run's teacher checkpoint, loaded by every worker; `None` for PPO.
    pub teacher: Option<PathBuf>,
    /// Whether the student is a vision student (its workers render voxel clouds).
    pub vision: bool,
}

/// What the cluster has been through, written to `cluster.json` after every update.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct ClusterStats {
    /// Workers started.
    pub workers: usize,
    /// Workers that answered the last broadcast.
    pub live_workers: usize,
    /// Rollouts refused for non-finite values (never learned from).
    pub refused_batches: u64,
    /// Worker failures the transport reported (each replaced or dropped).
    pub failed_replies: u64,
    /// Broadcasts answered by no usable rollout (sent again).
    pub empty_rounds: u64,
    /// Updates learned.
    pub updates: u64,
}

/// State the learner and the environment face share.
pub(super) struct Shared {
    pub(super) transport: Box<dyn Transport>,
    pub(super) host: Box<dyn VecEnv>,
    pub(super) plan: ClusterPlan,
    pub(super) training_state: serde_json::Value,
    pub(super) metrics: Vec<f64>,
    pub(super) pending_reset: Option<u64>,
    pub(super) pending_restore: Option<serde_json::Value>,
    pub(super) acting: serde_json::Value,
    pub(super) stats: ClusterStats,
}

impl Shared {
    pub(super) fn followed(&self) -> bool {
        self.plan.workers > 1
    }
}

pub(super) fn lock(shared: &Mutex<Shared>) -> Result<MutexGuard<'_, Shared>> {
    shared
        .lock()
        .map_err(|_| LearnError::Cluster("the cluster state is poisoned".into()))
}

/// The cluster as the training loop's environment. Its curricula are those of `host`, a
/// small environment of the same task on the learner, led by the outcomes of every worker's
/// episodes (with one worker, that worker's environment decides them exactly as `inhand
/// train`'s does). It is never stepped: the workers step theirs.
pub struct ClusterEnv {
    spec: EnvSpec,
    shared: Arc<Mutex<Shared>>,
}

impl ClusterEnv {
    /// Starts the plan's workers through `transport` and checks every handshake against
    /// `host` (same version, task, backend, observation spaces and action width). `host` is an
    /// environment of the run's task (one instance is enough).
    pub fn connect(
        host: Box<dyn VecEnv>,
        mut transport: Box<dyn Transport>,
        plan: ClusterPlan,
    ) -> Result<Self> {
        if plan.workers == 0 || plan.envs_per_worker == 0 {
            return Err(LearnError::Config(format!(
                "a cluster needs at least one worker with one environment, got {} × {}",
                plan.workers, plan.envs_per_worker
            )));
        }
        if plan.config.student.teacher_action_prob > 0.0 {
            // Its decay reads each learner's own env-step counter, which on a worker counts only
            // that worker's steps (and restarts with it), so the mixture would not follow the run.
            return Err(LearnError::Config(
                "student.teacher_action_prob > 0 (DAgger's mixture) runs in `inhand distill` only, not on a cluster".into(),
            ));
        }
        let specs: Vec<WorkerSpec> = (0..plan.workers)
            .map(|worker| WorkerSpec {
                version: VERSION.to_string(),
                worker,
                workers: plan.workers,
                restarts: 0,
                run_seed: plan.config.seed,
                task: plan.task.clone(),
                backend: plan.backend.clone(),
                task_config: plan.task_config.clone(),
                config: Config {
                    num_envs: plan.envs_per_worker,
                    seed: super::worker_seed(plan.config.seed, worker, 0),
                    ..plan.config.clone()
                },
                followed: plan.workers > 1,
                teacher: plan.teacher.clone(),
                vision: plan.vision,
            })
            .collect();
        let hellos = transport.start(&specs)?;
        check_handshakes(&hellos, host.as_ref(), &plan)?;
        let mut host = host;
        let followed = plan.workers > 1;
        host.follow_curricula(false);
        let spec = EnvSpec {
            num_envs: plan.workers * plan.envs_per_worker,
            ..host.spec().clone()
        };
        let training_state = host.training_state();
        let metrics = vec![f64::NAN; host.iteration_metric_names().len()];
        log::info!(
            "cluster: {} workers × {} envs, curricula decided {}",
            plan.workers,
            plan.envs_per_worker,
            if followed {
                "by the learner on every worker's episodes"
            } else {
                "by the one worker's environment"
            }
        );
        let stats = ClusterStats {
            workers: plan.workers,
            live_workers: plan.workers,
            ..ClusterStats::default()
        };
        Ok(Self {
            spec,
            shared: Arc::new(Mutex::new(Shared {
                transport,
                host,
                plan,
                training_state,
                metrics,
                pending_reset: None,
                pending_restore: None,
                acting: serde_json::Value::Null,
                stats,
            })),
        })
    }

    /// The learner that trains on this cluster, from a learner set up as `inhand train` (or
    /// `inhand distill`) sets up its own: fresh, warm-started or resumed, its `num_envs` the
    /// cluster's.
    pub fn learner<L: Collector>(&self, learner: L) -> ClusterLearner<L> {
        ClusterLearner::new(learner, Arc::clone(&self.shared))
    }

    /// Whether the run's episodes can continue exactly from a checkpoint's run state (one
    /// worker: its environment is the run's).
    pub fn restores_run_states(&self) -> bool {
        lock(&self.shared).is_ok_and(|s| s.plan.workers == 1)
    }

    /// What the cluster has been through so far.
    pub fn stats(&self) -> Result<ClusterStats> {
        Ok(lock(&self.shared)?.stats.clone())
    }
}

fn check_handshakes(hellos: &[Hello], host: &dyn VecEnv, plan: &ClusterPlan) -> Result<()> {
    if hellos.len() != plan.workers {
        return Err(LearnError::Cluster(format!(
            "{} workers answered the handshake, {} were started",
            hellos.len(),
            plan.workers
        )));
    }
    let spaces: Vec<(String, usize)> = host
        .spec()
        .observation_spaces
        .iter()
        .map(|s| (s.name.clone(), s.dim))
        .collect();
    for h in hellos {
        let k = h.worker;
        let fail = |what: String| Err(LearnError::Cluster(format!("worker {k}: {what}")));
        if h.version != VERSION {
            return fail(format!(
                "runs inhand {}, the learner {VERSION}: install the same version on every node",
                h.version
            ));
        }
        if h.task != plan.task || h.backend != plan.backend {
            return fail(format!(
                "built `{}` on {:?}, the learner trains `{}` on {:?}",
                h.task, h.backend, plan.task, plan.backend
            ));
        }
        if h.spaces != spaces || h.action_dim != host.spec().action_dim {
            return fail(format!(
                "its environment has spaces {:?} and {} actions, the learner's {spaces:?} and {}: a different task build",
                h.spaces,
                h.action_dim,
                host.spec().action_dim
            ));
        }
        if h.num_envs != plan.envs_per_worker {
            return fail(format!(
                "has {} environments, {} were asked for",
                h.num_envs, plan.envs_per_worker
            ));
        }
    }
    Ok(())
}

fn stepped_by_workers() -> EnvError {
    EnvError::Setup(
        "a cluster's environments are stepped by its workers, not by the learner".into(),
    )
}

impl VecEnv for ClusterEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }
    /// Every worker resets from this seed (worker `k` from its offset) before its next rollout.
    fn reset(&mut self, seed: u64) -> std::result::Result<(), EnvError> {
        let mut s = lock(&self.shared).map_err(|e| EnvError::Setup(e.to_string()))?;
        s.pending_reset = Some(seed);
        s.pending_restore = None;
        Ok(())
    }
    fn reset_masked(&mut self, _seed: u64, _mask: &[bool]) -> std::result::Result<(), EnvError> {
        Err(stepped_by_workers())
    }
    fn step(&mut self, _actions: &[f32]) -> std::result::Result<(), EnvError> {
        Err(stepped_by_workers())
    }
    fn observations(&self, _space: usize) -> &[f32] {
        &[]
    }
    fn final_observations(&self, _space: usize) -> &[f32] {
        &[]
    }
    fn rewards(&self) -> &[f32] {
        &[]
    }
    fn terminated(&self) -> &[bool] {
        &[]
    }
    fn truncated(&self) -> &[bool] {
        &[]
    }
    fn take_finished_episodes(&mut self) -> Vec<EpisodeRecord> {
        Vec::new()
    }
    fn iteration_metric_names(&self) -> Vec<String> {
        lock(&self.shared).map_or_else(|_| Vec::new(), |s| s.host.iteration_metric_names())
    }
    fn iteration_metric_totals(&self) -> Vec<bool> {
        lock(&self.shared).map_or_else(|_| Vec::new(), |s| s.host.iteration_metric_totals())
    }
    /// The values the last rollouts produced (curricula decided when they were merged).
    fn end_iteration(&mut self) -> std::result::Result<Vec<f64>, EnvError> {
        let s = lock(&self.shared).map_err(|e| EnvError::Setup(e.to_string()))?;
        Ok(s.metrics.clone())
    }
    fn training_state(&self) -> serde_json::Value {
        lock(&self.shared).map_or(serde_json::Value::Null, |s| s.training_state.clone())
    }
    fn restore_training_state(
        &mut self,
        state: &serde_json::Value,
    ) -> std::result::Result<(), EnvError> {
        let mut s = lock(&self.shared).map_err(|e| EnvError::Setup(e.to_string()))?;
        s.host.restore_training_state(state)?;
        s.training_state = state.clone();
        Ok(())
    }
    /// One worker: its environment's run state (fetched from it), else `None`.
    fn run_state(&self) -> std::result::Result<Option<serde_json::Value>, EnvError> {
        let mut s = lock(&self.shared).map_err(|e| EnvError::Setup(e.to_string()))?;
        if s.plan.workers != 1 {
            return Ok(None);
        }
        let bytes = s
            .transport
            .run_state()
            .map_err(|e| EnvError::Setup(format!("worker 0's run state: {e}")))?;
        let state: WorkerRunState = serde_json::from_slice(&bytes)
            .map_err(|e| EnvError::Setup(format!("worker 0's run state: {e}")))?;
        s.acting = state.acting;
        Ok(state.env)
    }
    /// One worker: its environment continues from `state` at the next rollout.
    fn restore_run_state(
        &mut self,
        state: &serde_json::Value,
    ) -> std::result::Result<(), EnvError> {
        let mut s = lock(&self.shared).map_err(|e| EnvError::Setup(e.to_string()))?;
        if s.plan.workers != 1 {
            return Err(EnvError::Setup(format!(
                "a run state is one environment's; this cluster runs {} (resume reseeds them)",
                s.plan.workers
            )));
        }
        s.pending_restore = Some(state.clone());
        s.pending_reset = None;
        Ok(())
    }
}
