//! Training on a cluster: rollout workers that each host a vector environment and a copy of
//! the policy, and one learner that runs the PPO update on their merged rollouts and sends the
//! new weights back every update.
//!
//! The engine that moves the messages is not here: a [`Transport`] does (Ray actors in the
//! Python package's `inhand.cluster`; threads of this process in [`LocalTransport`]). What is
//! here is everything that decides what is learned, so that it is the code `inhand train`
//! runs:
//! - workers collect with `Ppo::collect` (`Dagger::collect`, `VisionDagger::collect` for
//!   students: a vision student's reports carry its voxel clouds) ([`RolloutWorker`]);
//! - the learner merges their rollouts as rows of one environment (worker 0's rows first),
//!   folds their observation statistics, and updates with `Ppo::update` ([`ClusterPpo`]);
//! - the training loop is [`crate::runner::run`] on a [`ClusterEnv`], so a cluster run writes
//!   the run directory `inhand train` writes (metrics, checkpoints, curve).
//!
//! With one worker, a run is `inhand train`'s bit for bit: worker 0 draws from the learner's
//! sampling stream (sent with the weights and returned with the rollout), its environment is
//! seeded with the run's seed and decides the curricula as `inhand train`'s does, and its
//! checkpoints keep its run state. With several workers, the learner's host environment
//! decides the curricula on every worker's episode outcomes at each update, and broadcasts
//! them.

mod collector;
mod env;
mod learner;
mod local;
pub mod messages;
pub mod wire;
mod worker;

pub use collector::{Collector, RolloutParts};
pub use env::{ClusterEnv, ClusterPlan, ClusterStats, Transport, WorkerReply};
pub use learner::{merge_buffers, ClusterLearner, ClusterPpo};
pub use local::{EnvFactory, Fault, LocalTransport};
pub use messages::{Broadcast, Hello, Report, WorkerRunState, WorkerSpec};
pub use worker::{worker_seed, RolloutWorker};
