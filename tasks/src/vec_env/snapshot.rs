//! The batched environment's exact state ([`VecEnv::run_state`]): every instance's
//! [`InstanceSnapshot`] with the buffers a learner reads before the next step and the counters
//! that become metrics. Curricula travel separately, in `training_state`.
//!
//! [`VecEnv::run_state`]: inhand_core::env::VecEnv::run_state

use inhand_core::env::EpisodeRecord;
use serde::{Deserialize, Serialize};

use super::{EnvStats, HandVecEnv};
use crate::error::TaskError;
use crate::instance::{InstanceSnapshot, StepOutcome};

/// Version of [`EnvSnapshot`]'s layout; a snapshot of another version is refused.
pub const ENV_SNAPSHOT_FORMAT: u32 = 1;

/// What [`HandVecEnv::snapshot`] saves.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnvSnapshot {
    /// `ENV_SNAPSHOT_FORMAT` when written.
    pub format: u32,
    /// One per instance, in batch order.
    pub instances: Vec<InstanceSnapshot>,
    /// Current observations, per space.
    pub observations: [Vec<f32>; 3],
    /// Final observations of the episodes the last step ended, per space.
    pub final_observations: [Vec<f32>; 3],
    /// Rewards of the last step.
    pub rewards: Vec<f32>,
    /// Termination flags of the last step.
    pub terminated: Vec<bool>,
    /// Truncation flags of the last step.
    pub truncated: Vec<bool>,
    /// Episodes finished and not yet taken.
    pub finished: Vec<EpisodeRecord>,
    /// Counters since construction.
    pub stats: EnvStats,
    /// `(successful, all)` episodes since the gravity curriculum's last evaluation.
    pub gravity_window: (u64, u64),
}

fn mismatch(reason: String) -> TaskError {
    TaskError::InvalidConfig {
        field: "run_state",
        reason,
    }
}

impl HandVecEnv {
    /// The environment's exact state (see [`EnvSnapshot`]).
    pub fn snapshot(&self) -> EnvSnapshot {
        EnvSnapshot {
            format: ENV_SNAPSHOT_FORMAT,
            instances: self.instances.iter().map(|i| i.snapshot()).collect(),
            observations: self.obs.clone(),
            final_observations: self.final_obs.clone(),
            rewards: self.rewards.clone(),
            terminated: self.terminated.clone(),
            truncated: self.truncated.clone(),
            finished: self.finished.clone(),
            stats: self.stats,
            gravity_window: self.gravity_window,
        }
    }

    /// Continues from `snapshot`, taken on an environment of the same task, objects and
    /// instance count. Shapes are checked before anything changes. The last step's outcome
    /// flags ([`outcomes`](Self::outcomes)) are not part of a snapshot and read as default.
    pub fn restore_snapshot(&mut self, snapshot: &EnvSnapshot) -> Result<(), TaskError> {
        if snapshot.format != ENV_SNAPSHOT_FORMAT {
            return Err(mismatch(format!(
                "format {} (this version reads {ENV_SNAPSHOT_FORMAT})",
                snapshot.format
            )));
        }
        let n = self.instances.len();
        let lengths = [
            ("instances", snapshot.instances.len(), n),
            ("rewards", snapshot.rewards.len(), n),
            ("terminated", snapshot.terminated.len(), n),
            ("truncated", snapshot.truncated.len(), n),
        ];
        for (what, got, want) in lengths {
            if got != want {
                return Err(mismatch(format!(
                    "{what} has {got} entries, the environment {want} instances"
                )));
            }
        }
        for (k, buf) in snapshot
            .observations
            .iter()
            .chain(&snapshot.final_observations)
            .enumerate()
        {
            if buf.len() != self.obs[k % 3].len() {
                return Err(mismatch(format!(
                    "observation buffer {k} has {} values, want {}",
                    buf.len(),
                    self.obs[k % 3].len()
                )));
            }
        }
        if let Some(e) = snapshot.finished.iter().find(|e| e.env_index >= n) {
            return Err(mismatch(format!(
                "a finished episode names instance {} of {n}",
                e.env_index
            )));
        }
        for (inst, saved) in self.instances.iter_mut().zip(&snapshot.instances) {
            inst.restore(saved)?;
        }
        self.obs.clone_from(&snapshot.observations);
        self.final_obs.clone_from(&snapshot.final_observations);
        self.rewards.clone_from(&snapshot.rewards);
        self.terminated.clone_from(&snapshot.terminated);
        self.truncated.clone_from(&snapshot.truncated);
        self.outcomes.fill(StepOutcome::default());
        self.finished.clone_from(&snapshot.finished);
        self.stats = snapshot.stats;
        self.gravity_window = snapshot.gravity_window;
        Ok(())
    }
}
