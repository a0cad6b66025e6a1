//! What the cluster needs of a learner, on both sides: the PPO teacher ([`Ppo`]) and the
//! DAgger student ([`Dagger`]) collect on the workers and update on the learner alike.

use std::path::{Path, PathBuf};

use inhand_core::env::{EpisodeRecord, VecEnv};
use rand_chacha::ChaCha8Rng;

use crate::agent::{Agent, SavedActState};
use crate::dagger::Dagger;
use crate::error::{LearnError, Result};
use crate::normalizer::RunningNorm;
use crate::ppo::Ppo;
use crate::rollout::RolloutBuffer;
use crate::runner::{acting_json, save_dagger, save_ppo, Learner, SaveContext};
use inhand_nn::nets::Hidden;

/// A learner a cluster runs: its acting network goes to the workers, their rollouts come back.
pub trait Collector: Learner + Send {
    /// The network that acts and learns (PPO's actor-critic, DAgger's student).
    fn acting_agent(&self) -> &Agent;
    /// See [`acting_agent`](Self::acting_agent).
    fn acting_agent_mut(&mut self) -> &mut Agent;
    /// The value normalizer, for learners with a critic.
    fn value_norm(&self) -> Option<&RunningNorm>;
    /// Sets the value normalizer (ignored without a critic).
    fn set_value_norm(&mut self, norm: Option<RunningNorm>);
    /// The sampling stream.
    fn sampling_rng(&self) -> &ChaCha8Rng;
    /// Replaces the sampling stream.
    fn set_sampling_rng(&mut self, rng: ChaCha8Rng);
    /// One rollout in this process (a worker's).
    fn collect_here(&mut self, env: &mut dyn VecEnv) -> Result<Vec<EpisodeRecord>>;
    /// The last rollout and the hidden state it began from.
    fn last_rollout(&self) -> (&RolloutBuffer, Option<&Hidden>);
    /// Installs a rollout collected elsewhere for the next update.
    fn install_rollout(&mut self, buffer: RolloutBuffer, h0: Option<Hidden>) -> Result<()>;
    /// The acting state of the episodes in flight, as the JSON a checkpoint keeps.
    fn acting_json(&self) -> Result<serde_json::Value>;
    /// Continues the episodes in flight from [`acting_json`](Self::acting_json) (`null`: fresh).
    fn restore_acting_json(&mut self, saved: &serde_json::Value, envs: usize) -> Result<()>;
    /// Forgets the acting state (after an environment reset).
    fn restart_episodes(&mut self);
    /// Writes a checkpoint with the given acting state (a worker's).
    fn save_with_acting(
        &self,
        dir: &Path,
        ctx: &SaveContext,
        acting: serde_json::Value,
    ) -> Result<PathBuf>;
}

fn parse<T: serde::de::DeserializeOwned>(saved: &serde_json::Value) -> Result<Option<T>> {
    serde_json::from_value(saved.clone())
        .map_err(|e| LearnError::Cluster(format!("an acting state that does not fit: {e}")))
}

impl Collector for Ppo {
    fn acting_agent(&self) -> &Agent {
        &self.agent
    }
    fn acting_agent_mut(&mut self) -> &mut Agent {
        &mut self.agent
    }
    fn value_norm(&self) -> Option<&RunningNorm> {
        self.value_norm.as_ref()
    }
    fn set_value_norm(&mut self, norm: Option<RunningNorm>) {
        self.value_norm = norm;
    }
    fn sampling_rng(&self) -> &ChaCha8Rng {
        self.rng()
    }
    fn set_sampling_rng(&mut self, rng: ChaCha8Rng) {
        self.set_rng(rng);
    }
    fn collect_here(&mut self, env: &mut dyn VecEnv) -> Result<Vec<EpisodeRecord>> {
        self.collect(env)
    }
    fn last_rollout(&self) -> (&RolloutBuffer, Option<&Hidden>) {
        Ppo::last_rollout(self)
    }
    fn install_rollout(&mut self, buffer: RolloutBuffer, h0: Option<Hidden>) -> Result<()> {
        Ppo::install_rollout(self, buffer, h0)
    }
    fn acting_json(&self) -> Result<serde_json::Value> {
        acting_json(self.acting_state()?)
    }
    fn restore_acting_json(&mut self, saved: &serde_json::Value, envs: usize) -> Result<()> {
        match parse::<SavedActState>(saved)? {
            Some(state) => self.restore_acting_state(&state, envs),
            None => {
                Ppo::restart_episodes(self);
                Ok(())
            }
        }
    }
    fn restart_episodes(&mut self) {
        Ppo::restart_episodes(self);
    }
    fn save_with_acting(
        &self,
        dir: &Path,
        ctx: &SaveContext,
        acting: serde_json::Value,
    ) -> Result<PathBuf> {
        save_ppo(self, dir, ctx, acting)
    }
}

impl Collector for Dagger {
    fn acting_agent(&self) -> &Agent {
        &self.student
    }
    fn acting_agent_mut(&mut self) -> &mut Agent {
        &mut self.student
    }
    fn value_norm(&self) -> Option<&RunningNorm> {
        None
    }
    fn set_value_norm(&mut self, _norm: Option<RunningNorm>) {}
    fn sampling_rng(&self) -> &ChaCha8Rng {
        self.rng()
    }
    fn set_sampling_rng(&mut self, rng: ChaCha8Rng) {
        self.set_rng(rng);
    }
    fn collect_here(&mut self, env: &mut dyn VecEnv) -> Result<Vec<EpisodeRecord>> {
        self.collect(env)
    }
    fn last_rollout(&self) -> (&RolloutBuffer, Option<&Hidden>) {
        Dagger::last_rollout(self)
    }
    fn install_rollout(&mut self, buffer: RolloutBuffer, h0: Option<Hidden>) -> Result<()> {
        Dagger::install_rollout(self, buffer, h0)
    }
    fn acting_json(&self) -> Result<serde_json::Value> {
        acting_json(self.acting_state()?)
    }
    fn restore_acting_json(&mut self, saved: &serde_json::Value, envs: usize) -> Result<()> {
        match parse::<[SavedActState; 2]>(saved)? {
            Some(states) => self.restore_acting_state(&states, envs),
            None => {
                Dagger::restart_episodes(self);
                Ok(())
            }
        }
    }
    fn restart_episodes(&mut self) {
        Dagger::restart_episodes(self);
    }
    fn save_with_acting(
        &self,
        dir: &Path,
        ctx: &SaveContext,
        acting: serde_json::Value,
    ) -> Result<PathBuf> {
        save_dagger(self, dir, ctx, acting)
    }
}
