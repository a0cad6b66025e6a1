//! A cluster's learner: the project's update (PPO's or DAgger's) on the merged rollouts of its
//! workers, so that a cluster run writes the run directory `inhand train` writes.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use candle_core::Tensor;
use inhand_core::env::{EpisodeRecord, VecEnv};
use inhand_core::geometry::cloud::VoxelCloud;
use inhand_core::rng::RngState;

use super::collector::{Collector, RolloutParts};
use super::env::{lock, Shared, WorkerReply};
use super::messages::{Broadcast, Report};
use crate::checkpoint::RunState;
use crate::config::Config;
use crate::error::{LearnError, Result};
use crate::ppo::Counters;
use crate::rollout::RolloutBuffer;
use crate::runner::{Learner, SaveContext};
use inhand_nn::nets::Hidden;

/// Broadcasts answered by no usable rollout before the run gives up.
const MAX_EMPTY_ROUNDS: u64 = 3;

/// A learner on a cluster: collects through the workers, updates here.
pub struct ClusterLearner<L> {
    /// The learner: its weights, optimizer, normalizers and counters are the run's.
    pub learner: L,
    shared: Arc<Mutex<Shared>>,
}

/// PPO on a cluster.
pub type ClusterPpo = ClusterLearner<crate::ppo::Ppo>;

impl<L: Collector> ClusterLearner<L> {
    pub(super) fn new(learner: L, shared: Arc<Mutex<Shared>>) -> Self {
        Self { learner, shared }
    }

    /// One broadcast and the merge of its rollouts; returns the episodes that ended, with
    /// `env_index` counted over the workers in order (as rows of one environment).
    fn collect_remote(&mut self) -> Result<Vec<EpisodeRecord>> {
        let shared = Arc::clone(&self.shared);
        let mut guard = lock(&shared)?;
        let s = &mut *guard;
        let weights = self.learner.acting_weights()?;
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
            obs_norm: self.learner.obs_norm().cloned(),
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
            let (input_dim, action_dim) = self.learner.widths();
            if b.input_dim != input_dim || b.action_dim != action_dim {
                return Err(LearnError::Cluster(format!(
                    "worker {} sent {}-wide inputs and {}-wide actions, the network takes {input_dim} and {action_dim}",
                    r.header.worker, b.input_dim, b.action_dim,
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
        self.learner.set_obs_norm(obs_norm);
        let buffers: Vec<&RolloutBuffer> = reports.iter().map(|r| &r.buffer).collect();
        let steps = reports[0].buffer.steps;
        let clouds: Vec<(&[VoxelCloud], usize)> = reports
            .iter()
            .map(|r| (r.clouds.as_slice(), r.buffer.envs))
            .collect();
        let aux: Vec<(&[f32], usize)> = reports
            .iter()
            .map(|r| (r.aux_targets.as_slice(), r.buffer.envs))
            .collect();
        let aux_width = reports[0].header.aux_dim;
        let parts = RolloutParts {
            buffer: merge_buffers(&buffers)?,
            h0: Some(self.merged_hidden(reports)?),
            clouds: interleave(&clouds, steps, 1),
            aux_targets: interleave(&aux, steps, aux_width),
        };
        self.learner.install_rollout(parts)?;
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
        let device = &self.learner.device();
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
    let field = |get: fn(&RolloutBuffer) -> &[f32], width: usize| {
        let rows: Vec<(&[f32], usize)> = parts.iter().map(|p| (get(p), p.envs)).collect();
        interleave(&rows, steps, width)
    };
    let dones: Vec<(&[bool], usize)> = parts.iter().map(|p| (p.dones.as_slice(), p.envs)).collect();
    Ok(RolloutBuffer {
        steps,
        envs,
        input_dim,
        action_dim,
        target_dim,
        inputs: field(|p| &p.inputs, input_dim),
        actions: field(|p| &p.actions, action_dim),
        log_probs: field(|p| &p.log_probs, 1),
        values: field(|p| &p.values, 1),
        rewards: field(|p| &p.rewards, 1),
        dones: interleave(&dones, steps, 1),
        keep: field(|p| &p.keep, 1),
        advantages: field(|p| &p.advantages, 1),
        returns: field(|p| &p.returns, 1),
        targets: field(|p| &p.targets, target_dim),
    })
}

/// Step-major rows of several workers as rows of one environment: for each step, worker 0's
/// `envs` rows of `width` values, then worker 1's, … (`parts`: each worker's values and
/// environments).
fn interleave<T: Clone>(parts: &[(&[T], usize)], steps: usize, width: usize) -> Vec<T> {
    let total: usize = parts.iter().map(|(v, _)| v.len()).sum();
    let mut out = Vec::with_capacity(total);
    for t in 0..steps {
        for &(values, envs) in parts {
            let rows = t * envs..(t + 1) * envs;
            if let Some(chunk) = values.get(rows.start * width..rows.end * width) {
                out.extend_from_slice(chunk);
            }
        }
    }
    out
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
    fn config(&self) -> &Config {
        self.learner.config()
    }
    fn counters(&self) -> Counters {
        self.learner.counters()
    }
    /// With one worker, the checkpoint keeps its acting state (fetched with the run state).
    fn save(&self, dir: &std::path::Path, ctx: &SaveContext) -> Result<PathBuf> {
        let acting = lock(&self.shared)?.acting.clone();
        self.learner.save_with_acting(dir, ctx, acting)
    }
}
