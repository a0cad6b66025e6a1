//! What the cluster needs of a learner, on both sides: the PPO teacher ([`Ppo`]), the
//! DAgger student ([`Dagger`]) and the vision student ([`VisionDagger`]) collect on the
//! workers and update on the learner alike.

use std::path::{Path, PathBuf};

use candle_core::Device;
use inhand_core::env::{EpisodeRecord, VecEnv};
use inhand_core::geometry::cloud::VoxelCloud;
use rand_chacha::ChaCha8Rng;

use crate::agent::{NamedWeights, SavedActState};
use crate::dagger::Dagger;
use crate::error::{LearnError, Result};
use crate::normalizer::RunningNorm;
use crate::ppo::Ppo;
use crate::rollout::RolloutBuffer;
use crate::runner::{acting_json, save_dagger, save_ppo, Learner, SaveContext};
use crate::vision_dagger::VisionDagger;
use inhand_nn::nets::Hidden;

/// One rollout as it crosses between a worker and the learner.
#[derive(Clone, Debug, Default)]
pub struct RolloutParts {
    /// The vector part, `steps × envs` rows, step-major: PPO's whole rollout; a student's
    /// inputs, episode-start masks and teacher labels.
    pub buffer: RolloutBuffer,
    /// The hidden state the rollout began from (recurrent networks).
    pub h0: Option<Hidden>,
    /// A vision student's voxel cloud of every row, in the buffer's row order (empty for
    /// vector learners).
    pub clouds: Vec<VoxelCloud>,
    /// A vision student's auxiliary targets, `rows × width` (empty when its loss is off).
    pub aux_targets: Vec<f32>,
}

/// A learner a cluster runs: its acting network goes to the workers, their rollouts come back.
pub trait Collector: Learner + Send {
    /// The acting network's weights (PPO's actor-critic, a student's network), by name.
    fn acting_weights(&self) -> Result<Vec<NamedWeights>>;
    /// Sets the acting network's weights from [`acting_weights`](Self::acting_weights).
    fn set_acting_weights(&mut self, weights: &[NamedWeights]) -> Result<()>;
    /// The acting network's observation normalizer.
    fn obs_norm(&self) -> Option<&RunningNorm>;
    /// Sets the acting network's observation normalizer.
    fn set_obs_norm(&mut self, norm: Option<RunningNorm>);
    /// The acting network's vector input width and action width.
    fn widths(&self) -> (usize, usize);
    /// Where the acting network's tensors live.
    fn device(&self) -> Device;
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
    /// The last rollout, with the hidden state it began from.
    fn last_rollout(&self) -> Result<RolloutParts>;
    /// Installs a rollout collected elsewhere (merged over the workers) for the next update.
    fn install_rollout(&mut self, parts: RolloutParts) -> Result<()>;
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

/// A vector learner's rollout as parts.
fn vector_parts((buffer, h0): (&RolloutBuffer, Option<&Hidden>)) -> Result<RolloutParts> {
    Ok(RolloutParts {
        buffer: buffer.clone(),
        h0: h0.cloned(),
        ..RolloutParts::default()
    })
}

/// A vector learner takes no clouds: a worker that sends them was built for a vision student.
fn check_vector_parts(parts: &RolloutParts) -> Result<()> {
    if parts.clouds.is_empty() && parts.aux_targets.is_empty() {
        Ok(())
    } else {
        Err(LearnError::Cluster(
            "a worker sent voxel clouds to a learner of vector observations".into(),
        ))
    }
}

fn parse<T: serde::de::DeserializeOwned>(saved: &serde_json::Value) -> Result<Option<T>> {
    serde_json::from_value(saved.clone())
        .map_err(|e| LearnError::Cluster(format!("an acting state that does not fit: {e}")))
}

/// The sampling stream and the local collect, which every learner names alike.
macro_rules! shared_collector_methods {
    () => {
        fn sampling_rng(&self) -> &ChaCha8Rng {
            self.rng()
        }
        fn set_sampling_rng(&mut self, rng: ChaCha8Rng) {
            self.set_rng(rng);
        }
        fn collect_here(&mut self, env: &mut dyn VecEnv) -> Result<Vec<EpisodeRecord>> {
            self.collect(env)
        }
    };
}

/// The acting state of the episodes in flight as JSON, for a learner whose saved acting state
/// is `$saved` (PPO: its own; students: the student's and the teacher's).
macro_rules! acting_state_methods {
    ($learner:ident, $saved:ty) => {
        fn acting_json(&self) -> Result<serde_json::Value> {
            acting_json(self.acting_state()?)
        }
        fn restore_acting_json(&mut self, saved: &serde_json::Value, envs: usize) -> Result<()> {
            match parse::<$saved>(saved)? {
                Some(state) => self.restore_acting_state(&state, envs),
                None => {
                    $learner::restart_episodes(self);
                    Ok(())
                }
            }
        }
        fn restart_episodes(&mut self) {
            $learner::restart_episodes(self);
        }
    };
}

/// The acting network of a vector learner: its [`crate::agent::Agent`] field `$agent`.
macro_rules! agent_methods {
    ($agent:ident) => {
        fn acting_weights(&self) -> Result<Vec<NamedWeights>> {
            self.$agent.weights()
        }
        fn set_acting_weights(&mut self, weights: &[NamedWeights]) -> Result<()> {
            self.$agent.set_weights(weights)
        }
        fn obs_norm(&self) -> Option<&RunningNorm> {
            self.$agent.obs_norm.as_ref()
        }
        fn set_obs_norm(&mut self, norm: Option<RunningNorm>) {
            self.$agent.obs_norm = norm;
        }
        fn widths(&self) -> (usize, usize) {
            (self.$agent.input_dim(), self.$agent.action_dim())
        }
        fn device(&self) -> Device {
            self.$agent.device.clone()
        }
    };
}

impl Collector for Ppo {
    agent_methods!(agent);
    fn value_norm(&self) -> Option<&RunningNorm> {
        self.value_norm.as_ref()
    }
    fn set_value_norm(&mut self, norm: Option<RunningNorm>) {
        self.value_norm = norm;
    }
    shared_collector_methods!();
    fn last_rollout(&self) -> Result<RolloutParts> {
        vector_parts(Ppo::last_rollout(self))
    }
    fn install_rollout(&mut self, parts: RolloutParts) -> Result<()> {
        check_vector_parts(&parts)?;
        Ppo::install_rollout(self, parts.buffer, parts.h0)
    }
    acting_state_methods!(Ppo, SavedActState);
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
    agent_methods!(student);
    fn value_norm(&self) -> Option<&RunningNorm> {
        None
    }
    fn set_value_norm(&mut self, _norm: Option<RunningNorm>) {}
    shared_collector_methods!();
    fn last_rollout(&self) -> Result<RolloutParts> {
        vector_parts(Dagger::last_rollout(self))
    }
    fn install_rollout(&mut self, parts: RolloutParts) -> Result<()> {
        check_vector_parts(&parts)?;
        Dagger::install_rollout(self, parts.buffer, parts.h0)
    }
    acting_state_methods!(Dagger, [SavedActState; 2]);
    fn save_with_acting(
        &self,
        dir: &Path,
        ctx: &SaveContext,
        acting: serde_json::Value,
    ) -> Result<PathBuf> {
        save_dagger(self, dir, ctx, acting)
    }
}

impl Collector for VisionDagger {
    fn acting_weights(&self) -> Result<Vec<NamedWeights>> {
        crate::agent::varmap_weights(&self.student.varmap)
    }
    fn set_acting_weights(&mut self, weights: &[NamedWeights]) -> Result<()> {
        crate::agent::set_varmap_weights(&self.student.varmap, weights, &Device::Cpu)
    }
    /// The vision student reads raw vectors (its clouds are in metres, its vector part is
    /// unnormalized, as in `inhand distill`).
    fn obs_norm(&self) -> Option<&RunningNorm> {
        None
    }
    fn set_obs_norm(&mut self, _norm: Option<RunningNorm>) {}
    fn widths(&self) -> (usize, usize) {
        (self.student.config().vector_dim, self.student.action_dim())
    }
    fn device(&self) -> Device {
        Device::Cpu
    }
    fn value_norm(&self) -> Option<&RunningNorm> {
        None
    }
    fn set_value_norm(&mut self, _norm: Option<RunningNorm>) {}
    shared_collector_methods!();
    fn last_rollout(&self) -> Result<RolloutParts> {
        VisionDagger::last_rollout(self)
    }
    fn install_rollout(&mut self, parts: RolloutParts) -> Result<()> {
        VisionDagger::install_rollout(self, parts)
    }
    acting_state_methods!(VisionDagger, [SavedActState; 2]);
    fn save_with_acting(
        &self,
        dir: &Path,
        ctx: &SaveContext,
        acting: serde_json::Value,
    ) -> Result<PathBuf> {
        self.save_acting(dir, ctx, acting)
    }
}
