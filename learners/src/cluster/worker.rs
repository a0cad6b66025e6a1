//! A cluster's rollout worker: one vector environment and a copy of the learner that acts with
//! the weights of every [`Broadcast`] and returns its rollout, collected by `Ppo::collect`,
//! the code `inhand train` collects with.

use candle_core::Device;
use inhand_core::env::VecEnv;

use super::messages::{
    Broadcast, Hello, Report, ReportHeader, WorkerRunState, WorkerSpec, VERSION,
};
use crate::agent::SavedActState;
use crate::error::{LearnError, Result};
use crate::nets::Hidden;
use crate::ppo::Ppo;
use inhand_core::rng::RngState;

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
    ppo: Ppo,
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
        let ppo = Ppo::new(spec.config.clone(), env.spec(), device).map_err(|e| {
            LearnError::Cluster(format!(
                "worker {} cannot act on the environment it built: {e}",
                spec.worker
            ))
        })?;
        Ok(Self {
            env,
            ppo,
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
        self.ppo.agent.set_weights(&weights)?;
        self.ppo.agent.obs_norm = b.obs_norm.clone();
        self.ppo.value_norm = b.value_norm.clone();
        if let (true, Some(rng)) = (first, &b.rng) {
            self.ppo.set_rng(rng.restore());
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
            self.ppo.restart_episodes();
        }
        if let (true, Some(restore)) = (first, &b.restore) {
            self.env.restore_run_state(&restore.env)?;
            let acting: Option<SavedActState> = serde_json::from_value(restore.learner.clone())
                .map_err(|e| LearnError::Cluster(format!("the run state's acting state: {e}")))?;
            match acting {
                Some(saved) => self
                    .ppo
                    .restore_acting_state(&saved, self.env.spec().num_envs)?,
                None => self.ppo.restart_episodes(),
            }
        }
        self.collected = true;
        let before = self.ppo.agent.obs_norm.clone();
        let episodes = self.ppo.collect(self.env.as_mut())?;
        let iteration_metrics = self.env.end_iteration()?;
        let (buffer, h0) = self.ppo.last_rollout();
        let (h0_actor, h0_critic) = hidden_rows(h0)?;
        let obs_norm = self.ppo.agent.obs_norm.clone();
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
                episodes,
                obs_norm,
                obs_norm_added,
                rng: RngState::of(self.ppo.rng()),
                training_state: self.env.training_state(),
                iteration_metrics,
                hidden: (false, false),
            },
            buffer: buffer.clone(),
            h0_actor,
            h0_critic,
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
            acting: self.ppo.acting_state()?,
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
