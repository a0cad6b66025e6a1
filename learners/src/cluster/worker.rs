//! A cluster's rollout worker: one vector environment and a copy of the learner that acts with
//! the weights of every [`Broadcast`] and returns its rollout, collected by `Ppo::collect` (or
//! `Dagger::collect` / `VisionDagger::collect` for a student), the code `inhand train`
//! (`inhand distill`) collects with.

use candle_core::Device;
use inhand_core::env::VecEnv;

use super::collector::Collector;
use super::messages::{
    Broadcast, Hello, Report, ReportHeader, WorkerRunState, WorkerSpec, VERSION,
};
use crate::checkpoint::load_agent;
use crate::dagger::Dagger;
use crate::error::{LearnError, Result};
use crate::ppo::Ppo;
use crate::vision_dagger::VisionDagger;
use inhand_core::rng::RngState;
use inhand_nn::nets::Hidden;

/// The environment seed of worker `worker` after `restarts` replacements, for a run seed:
/// worker 0's first start is the run's own seed (so one worker collects what `inhand train`
/// collects), every other slot and restart a well-separated one.
pub fn worker_seed(seed: u64, worker: usize, restarts: u32) -> u64 {
    seed.wrapping_add((worker as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
        .wrapping_add(u64::from(restarts).wrapping_mul(0xD1B5_4A32_D192_ED03))
}

/// One worker: environment, learner copy, and its place in the cluster.
pub struct RolloutWorker {
    env: Box<dyn VecEnv>,
    learner: Box<dyn Collector>,
    spec: WorkerSpec,
    poison_next: bool,
    collected: bool,
}

impl RolloutWorker {
    /// A worker for `spec` on `env`, built by the caller from the spec's task, backend, task
    /// configuration, `config.num_envs` and `config.seed` (the way `inhand train` builds its
    /// environment). A learner of another inhand version is refused.
    pub fn new(spec: WorkerSpec, mut env: Box<dyn VecEnv>, device: &Device) -> Result<Self> {
        if spec.version != VERSION {
            return Err(LearnError::Cluster(format!(
                "worker {} runs inhand {VERSION}, the learner {}: install the same version on every node",
                spec.worker, spec.version
            )));
        }
        env.follow_curricula(spec.followed);
        let cant_act = |e: LearnError| {
            LearnError::Cluster(format!(
                "worker {} cannot act on the environment it built: {e}",
                spec.worker
            ))
        };
        let learner: Box<dyn Collector> = match &spec.teacher {
            None => Box::new(Ppo::new(spec.config.clone(), env.spec(), device).map_err(cant_act)?),
            Some(path) => {
                let (teacher, _) = load_agent(path, env.spec(), device).map_err(|e| {
                    LearnError::Cluster(format!(
                        "worker {} cannot load the teacher {} (every node must read it at that path): {e}",
                        spec.worker,
                        path.display()
                    ))
                })?;
                if spec.vision {
                    let mut dagger = VisionDagger::new(spec.config.clone(), env.spec(), teacher)
                        .map_err(cant_act)?;
                    dagger.teacher_path = Some(path.clone());
                    Box::new(dagger)
                } else {
                    let mut dagger = Dagger::new(spec.config.clone(), env.spec(), teacher, device)
                        .map_err(cant_act)?;
                    dagger.teacher_path = Some(path.clone());
                    Box::new(dagger)
                }
            }
        };
        Ok(Self {
            env,
            learner,
            spec,
            poison_next: false,
            collected: false,
        })
    }

    /// What the learner checks at the handshake.
    pub fn hello(&self) -> Hello {
        let spec = self.env.spec();
        Hello {
            version: VERSION.to_string(),
            worker: self.spec.worker,
            task: self.spec.task.clone(),
            backend: self.spec.backend.clone(),
            num_envs: spec.num_envs,
            action_dim: spec.action_dim,
            spaces: spec
                .observation_spaces
                .iter()
                .map(|s| (s.name.clone(), s.dim))
                .collect(),
        }
    }

    /// Acts on a broadcast: takes its weights and normalizers (worker 0 also its sampling
    /// stream), applies its curricula, reset or restore, collects one rollout and returns the
    /// encoded [`Report`].
    pub fn collect(&mut self, broadcast: &[u8]) -> Result<Vec<u8>> {
        let (b, weights) = Broadcast::decode(broadcast)?;
        let first = self.spec.worker == 0;
        self.learner.set_acting_weights(&weights)?;
        self.learner.set_obs_norm(b.obs_norm.clone());
        self.learner.set_value_norm(b.value_norm.clone());
        if let (true, Some(rng)) = (first, &b.rng) {
            self.learner.set_sampling_rng(rng.restore());
        }
        // Followers take the learner's curricula every time; a lone worker decides its own
        // (as `inhand train`'s environment does) and takes them only when it starts (a resumed
        // run, or a replacement).
        if let Some(state) = b
            .training_state
            .as_ref()
            .filter(|_| self.spec.followed || !self.collected)
        {
            self.env.restore_training_state(state)?;
        }
        if let Some(seed) = b.reset_seed {
            self.env
                .reset(worker_seed(seed, self.spec.worker, self.spec.restarts))?;
            self.learner.restart_episodes();
        }
        if let (true, Some(restore)) = (first, &b.restore) {
            self.env.restore_run_state(&restore.env)?;
            self.learner
                .restore_acting_json(&restore.learner, self.env.spec().num_envs)?;
        }
        self.collected = true;
        let before = self.learner.obs_norm().cloned();
        let episodes = self.learner.collect_here(self.env.as_mut())?;
        let iteration_metrics = self.env.end_iteration()?;
        let parts = self.learner.last_rollout()?;
        let buffer = parts.buffer;
        let (h0_actor, h0_critic) = hidden_rows(parts.h0.as_ref())?;
        let obs_norm = self.learner.obs_norm().cloned();
        let obs_norm_added = match (&obs_norm, &before) {
            (Some(after), Some(before)) => after.since(before),
            _ => None,
        };
        let mut report = Report {
            header: ReportHeader {
                worker: self.spec.worker,
                update: b.update,
                steps: buffer.steps,
                envs: buffer.envs,
                input_dim: buffer.input_dim,
                action_dim: buffer.action_dim,
                target_dim: buffer.target_dim,
                episodes,
                obs_norm,
                obs_norm_added,
                rng: RngState::of(self.learner.sampling_rng()),
                training_state: self.env.training_state(),
                iteration_metrics,
                hidden: (false, false),
                cloud_voxels: Vec::new(),
                voxel_m: 0.0,
                aux_dim: 0,
            },
            buffer,
            h0_actor,
            h0_critic,
            clouds: parts.clouds,
            aux_targets: parts.aux_targets,
        };
        if std::mem::take(&mut self.poison_next) {
            if let Some(r) = report.buffer.rewards.first_mut() {
                *r = f32::NAN;
            }
        }
        report.encode()
    }

    /// The environment's run state and the acting state of its episodes in flight, as JSON
    /// bytes (what a one-worker run's checkpoint keeps).
    pub fn run_state(&self) -> Result<Vec<u8>> {
        let state = WorkerRunState {
            env: self.env.run_state()?,
            acting: self.learner.acting_json()?,
        };
        serde_json::to_vec(&state).map_err(|e| LearnError::Cluster(e.to_string()))
    }

    /// Fault injection for tests: the next report carries a NaN reward, as a worker whose
    /// physics went bad would.
    pub fn poison_next_report(&mut self) {
        self.poison_next = true;
    }
}

/// Host rows of the actor's and the critic's hidden state.
type HostHidden = (Option<Vec<f32>>, Option<Vec<f32>>);

/// Host rows of a hidden state.
fn hidden_rows(h: Option<&Hidden>) -> Result<HostHidden> {
    let rows = |t: Option<&candle_core::Tensor>| -> Result<Option<Vec<f32>>> {
        t.map(|t| Ok(t.flatten_all()?.to_vec1::<f32>()?))
            .transpose()
    };
    match h {
        None => Ok((None, None)),
        Some(h) => Ok((rows(h.actor.as_ref())?, rows(h.critic.as_ref())?)),
    }
}
