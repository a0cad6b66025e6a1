//! A cluster's learner: the project's PPO update on the merged rollouts of its workers, and
//! the environment face the training loop ([`crate::runner::run`]) sees, so that a cluster run
//! writes the run directory `inhand train` writes.

use std::path::PathBuf;
use std::sync::{Arc, Mutex, MutexGuard};

use candle_core::Tensor;
use inhand_core::env::{EnvError, EnvSpec, EpisodeRecord, VecEnv};
use inhand_core::rng::RngState;
use serde::Serialize;

use super::collector::Collector;
use super::messages::{Broadcast, Hello, Report, WorkerRunState, WorkerSpec, VERSION};
use crate::checkpoint::RunState;
use crate::config::Config;
use crate::error::{LearnError, Result};
use crate::nets::Hidden;
use crate::ppo::Counters;
use crate::rollout::RolloutBuffer;
use crate::runner::{Learner, SaveContext};

/// A worker's answer to one broadcast.
#[derive(Clone, Debug)]
pub enum WorkerReply {
    /// Its encoded [`Report`].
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
struct Shared {
    transport: Box<dyn Transport>,
    host: Box<dyn VecEnv>,
    plan: ClusterPlan,
    training_state: serde_json::Value,
    metrics: Vec<f64>,
    pending_reset: Option<u64>,
    pending_restore: Option<serde_json::Value>,
    acting: serde_json::Value,
    stats: ClusterStats,
}

impl Shared {
    fn followed(&self) -> bool {
        self.plan.workers > 1
    }
}

fn lock(shared: &Mutex<Shared>) -> Result<MutexGuard<'_, Shared>> {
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

/// Broadcasts answered by no usable rollout before the run gives up.
const MAX_EMPTY_ROUNDS: u64 = 3;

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
        ClusterLearner {
            learner,
            shared: Arc::clone(&self.shared),
        }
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

/// A learner on a cluster: collects through the workers, updates here.
pub struct ClusterLearner<L> {
    /// The learner: its weights, optimizer, normalizers and counters are the run's.
    pub learner: L,
    shared: Arc<Mutex<Shared>>,
}

/// PPO on a cluster.
pub type ClusterPpo = ClusterLearner<crate::ppo::Ppo>;

impl<L: Collector> ClusterLearner<L> {
    /// One broadcast and the merge of its rollouts; returns the episodes that ended, with
    /// `env_index` counted over the workers in order (as rows of one environment).
    fn collect_remote(&mut self) -> Result<Vec<EpisodeRecord>> {
        let shared = Arc::clone(&self.shared);
        let mut guard = lock(&shared)?;
        let s = &mut *guard;
        let weights = self.learner.acting_agent().weights()?;
        let restore = match s.pending_restore.take() {
            Some(env) => Some(RunState {
                env,
                learner: self.learner.acting_json()?,
            }),
            None => None,
        };
        let broadcast = Broadcast {
            update: self.learner.counters().updates,
            weights: Vec::new(),
            obs_norm: self.learner.acting_agent().obs_norm.clone(),
            value_norm: self.learner.value_norm().cloned(),
            rng: Some(RngState::of(self.learner.sampling_rng())),
            training_state: Some(s.training_state.clone()),
            reset_seed: s.pending_reset.take(),
            restore,
        }
        .encode(&weights)?;
        let mut reports = Vec::new();
        while reports.is_empty() {
            for reply in s.transport.collect(&broadcast)? {
                match reply {
                    WorkerReply::Failed { worker, reason } => {
                        s.stats.failed_replies += 1;
                        log::warn!("cluster: worker {worker} failed ({reason}); its rollout is not in update {}", self.learner.counters().updates + 1);
                    }
                    WorkerReply::Report(bytes) => {
                        let report = Report::decode(&bytes)?;
                        if report.header.worker == 0 {
                            // Worker 0 drew from the learner's stream: continue it, learned
                            // from or not.
                            self.learner.set_sampling_rng(report.header.rng.restore());
                        }
                        if let Some(what) = report.non_finite() {
                            s.stats.refused_batches += 1;
                            log::warn!(
                                "cluster: worker {} returned non-finite {what}; its rollout is refused ({} refused so far)",
                                report.header.worker,
                                s.stats.refused_batches
                            );
                            continue;
                        }
                        reports.push(report);
                    }
                }
            }
            if reports.is_empty() {
                s.stats.empty_rounds += 1;
                if s.stats.empty_rounds >= MAX_EMPTY_ROUNDS {
                    return Err(LearnError::Cluster(format!(
                        "{MAX_EMPTY_ROUNDS} broadcasts got no usable rollout from any worker (see cluster.json)"
                    )));
                }
            }
        }
        reports.sort_by_key(|r| r.header.worker);
        s.stats.live_workers = reports.len();
        let episodes = self.merge(&mut *s, &reports)?;
        s.stats.updates = self.learner.counters().updates + 1;
        if let Some(path) = &s.plan.stats_path {
            let json = serde_json::to_vec_pretty(&s.stats)
                .map_err(|e| LearnError::Cluster(e.to_string()))?;
            inhand_core::atomic_file::write(path, &json).map_err(|e| LearnError::io(path, e))?;
        }
        Ok(episodes)
    }

    fn merge(&mut self, s: &mut Shared, reports: &[Report]) -> Result<Vec<EpisodeRecord>> {
        for r in reports {
            let b = &r.buffer;
            if r.header.envs != s.plan.envs_per_worker {
                return Err(LearnError::Cluster(format!(
                    "worker {} sent {} environments' rows, {} expected",
                    r.header.worker, r.header.envs, s.plan.envs_per_worker
                )));
            }
            let agent = self.learner.acting_agent();
            if b.input_dim != agent.input_dim() || b.action_dim != agent.action_dim() {
                return Err(LearnError::Cluster(format!(
                    "worker {} sent {}-wide inputs and {}-wide actions, the network takes {} and {}",
                    r.header.worker,
                    b.input_dim,
                    b.action_dim,
                    agent.input_dim(),
                    agent.action_dim()
                )));
            }
        }
        // Observation statistics: the first worker's (it began from the broadcast ones), then
        // what each other worker saw.
        let mut obs_norm = reports[0].header.obs_norm.clone();
        if let Some(norm) = obs_norm.as_mut() {
            for r in &reports[1..] {
                if let Some(added) = &r.header.obs_norm_added {
                    norm.merge(added);
                }
            }
        }
        self.learner.acting_agent_mut().obs_norm = obs_norm;
        let buffers: Vec<&RolloutBuffer> = reports.iter().map(|r| &r.buffer).collect();
        let merged = merge_buffers(&buffers)?;
        let h0 = self.merged_hidden(reports)?;
        self.learner.install_rollout(merged, Some(h0))?;
        let mut episodes = Vec::new();
        let mut offset = 0;
        for r in reports {
            episodes.extend(r.header.episodes.iter().map(|e| EpisodeRecord {
                env_index: e.env_index + offset,
                ..*e
            }));
            offset += r.header.envs;
        }
        if s.followed() {
            let successes: Vec<bool> = episodes.iter().map(|e| e.success).collect();
            s.host.record_outcomes(&successes)?;
            let mut metrics = s.host.end_iteration()?;
            for (k, total) in s.host.iteration_metric_totals().into_iter().enumerate() {
                if total {
                    metrics[k] = reports
                        .iter()
                        .filter_map(|r| r.header.iteration_metrics.get(k))
                        .sum();
                }
            }
            s.metrics = metrics;
            s.training_state = s.host.training_state();
        } else {
            s.metrics = reports[0].header.iteration_metrics.clone();
            s.training_state = reports[0].header.training_state.clone();
        }
        Ok(episodes)
    }

    /// The hidden state every merged row began from, workers' rows in order.
    fn merged_hidden(&self, reports: &[Report]) -> Result<Hidden> {
        let device = &self.learner.acting_agent().device;
        let envs: usize = reports.iter().map(|r| r.header.envs).sum();
        let cat = |part: fn(&Report) -> &Option<Vec<f32>>| -> Result<Option<Tensor>> {
            if reports.iter().all(|r| part(r).is_none()) {
                return Ok(None);
            }
            let mut rows = Vec::new();
            for r in reports {
                rows.extend_from_slice(part(r).as_deref().ok_or_else(|| {
                    LearnError::Cluster(format!(
                        "worker {} sent no hidden state where the others did",
                        r.header.worker
                    ))
                })?);
            }
            let width = rows.len() / envs.max(1);
            Ok(Some(Tensor::from_vec(rows, (envs, width), device)?))
        };
        Ok(Hidden {
            actor: cat(|r| &r.h0_actor)?,
            critic: cat(|r| &r.h0_critic)?,
        })
    }
}

/// The rollouts of several workers as one of all their environments: step `t`'s rows are
/// worker 0's environments, then worker 1's, …
pub fn merge_buffers(parts: &[&RolloutBuffer]) -> Result<RolloutBuffer> {
    let first = parts
        .first()
        .ok_or_else(|| LearnError::Cluster("no rollout to merge".into()))?;
    let (steps, input_dim, action_dim, target_dim) = (
        first.steps,
        first.input_dim,
        first.action_dim,
        first.target_dim,
    );
    if parts.iter().any(|p| {
        p.steps != steps
            || p.input_dim != input_dim
            || p.action_dim != action_dim
            || p.target_dim != target_dim
    }) {
        return Err(LearnError::Cluster(
            "workers sent rollouts of different lengths or widths".into(),
        ));
    }
    if parts.len() == 1 {
        return Ok((*first).clone());
    }
    let envs: usize = parts.iter().map(|p| p.envs).sum();
    let mut out = RolloutBuffer {
        steps,
        envs,
        input_dim,
        action_dim,
        target_dim,
        ..RolloutBuffer::default()
    };
    for t in 0..steps {
        for p in parts {
            let rows = t * p.envs..(t + 1) * p.envs;
            let wide = |v: &Vec<f32>, w: usize| v[rows.start * w..rows.end * w].to_vec();
            out.inputs.extend(wide(&p.inputs, input_dim));
            out.actions.extend(wide(&p.actions, action_dim));
            out.log_probs.extend(wide(&p.log_probs, 1));
            out.values.extend(wide(&p.values, 1));
            out.rewards.extend(wide(&p.rewards, 1));
            out.dones.extend_from_slice(&p.dones[rows.clone()]);
            out.keep.extend(wide(&p.keep, 1));
            out.advantages.extend(wide(&p.advantages, 1));
            out.returns.extend(wide(&p.returns, 1));
            out.targets.extend(wide(&p.targets, target_dim));
        }
    }
    Ok(out)
}

impl<L: Collector> Learner for ClusterLearner<L> {
    fn collect(&mut self, _env: &mut dyn VecEnv) -> Result<Vec<EpisodeRecord>> {
        self.collect_remote()
    }
    fn update(&mut self) -> Result<Vec<f64>> {
        self.learner.update()
    }
    fn extra_names(&self) -> &'static [&'static str] {
        self.learner.extra_names()
    }
    fn counters(&self) -> Counters {
        self.learner.counters()
    }
    fn total_env_steps(&self) -> u64 {
        self.learner.total_env_steps()
    }
    fn checkpoint_every(&self) -> u64 {
        self.learner.checkpoint_every()
    }
    /// With one worker, the checkpoint keeps its acting state (fetched with the run state).
    fn save(&self, dir: &std::path::Path, ctx: &SaveContext) -> Result<PathBuf> {
        let acting = lock(&self.shared)?.acting.clone();
        self.learner.save_with_acting(dir, ctx, acting)
    }
}
