//! A [`Transport`] inside this process: the workers run one after another on the caller's
//! thread. It is what the cluster tests run on (the one-worker identity with `inhand train`,
//! refused batches, worker replacement) without an engine, and a reference for transports.

use candle_core::Device;
use inhand_core::env::VecEnv;

use super::env::{Transport, WorkerReply};
use super::messages::{Hello, WorkerSpec};
use super::worker::{worker_seed, RolloutWorker};
use crate::error::{LearnError, Result};

/// Builds a worker's environment from its spec (task, backend, task configuration,
/// `config.num_envs`, `config.seed`).
pub type EnvFactory = Box<dyn FnMut(&WorkerSpec) -> Result<Box<dyn VecEnv>> + Send>;

/// A failure to inject ([`LocalTransport::inject`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// The worker dies before answering; a fresh one replaces it, as a crashed Ray actor is.
    Fail,
    /// The worker's rollout carries a NaN reward.
    Poison,
}

/// Workers in this process.
pub struct LocalTransport {
    make_env: EnvFactory,
    workers: Vec<(WorkerSpec, RolloutWorker)>,
    faults: Vec<(u64, usize, Fault)>,
    broadcasts: u64,
}

impl LocalTransport {
    /// A transport whose workers build their environments with `make_env`.
    pub fn new(make_env: EnvFactory) -> Self {
        Self {
            make_env,
            workers: Vec::new(),
            faults: Vec::new(),
            broadcasts: 0,
        }
    }

    /// Fault injection: `fault` hits worker `worker` at broadcast `at` (0 = the first).
    pub fn inject(&mut self, at: u64, worker: usize, fault: Fault) {
        self.faults.push((at, worker, fault));
    }

    fn take_fault(&mut self, worker: usize) -> Option<Fault> {
        let now = self.broadcasts;
        let at = self
            .faults
            .iter()
            .position(|&(b, w, _)| b == now && w == worker)?;
        Some(self.faults.remove(at).2)
    }

    fn worker_mut(&mut self, worker: usize) -> Result<&mut RolloutWorker> {
        self.workers
            .iter_mut()
            .find(|(spec, _)| spec.worker == worker)
            .map(|(_, w)| w)
            .ok_or_else(|| LearnError::Cluster(format!("no worker {worker}")))
    }

    fn build(&mut self, spec: &WorkerSpec) -> Result<RolloutWorker> {
        let env = (self.make_env)(spec)?;
        RolloutWorker::new(spec.clone(), env, &Device::Cpu)
    }
}

impl Transport for LocalTransport {
    fn start(&mut self, specs: &[WorkerSpec]) -> Result<Vec<Hello>> {
        self.workers.clear();
        for spec in specs {
            let worker = self.build(spec)?;
            self.workers.push((spec.clone(), worker));
        }
        Ok(self.workers.iter().map(|(_, w)| w.hello()).collect())
    }

    fn collect(&mut self, broadcast: &[u8]) -> Result<Vec<WorkerReply>> {
        let mut replies = Vec::with_capacity(self.workers.len());
        for k in 0..self.workers.len() {
            let index = self.workers[k].0.worker;
            match self.take_fault(index) {
                Some(Fault::Fail) => {
                    let mut spec = self.workers[k].0.clone();
                    spec.restarts += 1;
                    spec.config.seed = worker_seed(spec.run_seed, index, spec.restarts);
                    let fresh = self.build(&spec)?;
                    self.workers[k] = (spec, fresh);
                    replies.push(WorkerReply::Failed {
                        worker: index,
                        reason: "injected failure; replaced".into(),
                    });
                    continue;
                }
                Some(Fault::Poison) => self.workers[k].1.poison_next_report(),
                None => {}
            }
            replies.push(match self.workers[k].1.collect(broadcast) {
                Ok(bytes) => WorkerReply::Report(bytes),
                Err(e) => WorkerReply::Failed {
                    worker: index,
                    reason: e.to_string(),
                },
            });
        }
        self.broadcasts += 1;
        Ok(replies)
    }

    fn run_state(&mut self) -> Result<Vec<u8>> {
        self.worker_mut(0)?.run_state()
    }
}
