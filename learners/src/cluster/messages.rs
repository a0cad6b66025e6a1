//! What a cluster's learner and workers tell each other. Every message is a
//! [`super::wire`] message; the learner's [`Broadcast`] is encoded once per update and
//! sent to every worker.

use inhand_core::env::EpisodeRecord;
use inhand_core::rng::RngState;
use serde::{Deserialize, Serialize};

use super::wire;
use crate::agent::NamedWeights;
use crate::checkpoint::RunState;
use crate::config::Config;
use crate::error::{LearnError, Result};
use crate::normalizer::RunningNorm;
use crate::rollout::RolloutBuffer;

/// The version every node must run (the package version: a handshake compares it).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// What a worker is asked to build: its environment and its copy of the learner.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct WorkerSpec {
    /// The learner's inhand version.
    pub version: String,
    /// This worker's index (0-based; worker 0 shares the learner's sampling stream).
    pub worker: usize,
    /// Workers of the run.
    pub workers: usize,
    /// Times this worker slot has been started before (a replacement after a failure): its
    /// environment starts from another seed, so it does not replay episodes already learned.
    pub restarts: u32,
    /// The run's seed (`config.seed` is this worker's, [`super::worker_seed`]).
    pub run_seed: u64,
    /// Task name, as `inhand train --task`.
    pub task: String,
    /// Physics backend (`None` for tasks without one).
    pub backend: Option<String>,
    /// The resolved task configuration (`null` for tasks without one).
    pub task_config: serde_json::Value,
    /// The learner's settings with this worker's `num_envs` and `seed`.
    pub config: Config,
    /// A DAgger run's teacher checkpoint (every node must read it at this path: the same
    /// checkout, or a shared file system); `None` for PPO.
    #[serde(default)]
    pub teacher: Option<std::path::PathBuf>,
    /// Whether the learner leads the curricula ([`inhand_core::env::VecEnv::follow_curricula`]);
    /// with one worker, that worker's environment decides them, as in `inhand train`.
    pub followed: bool,
}

/// A worker's answer to its spec: who it is, checked by the learner against what it asked for.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    /// The worker's inhand version.
    pub version: String,
    /// Its index.
    pub worker: usize,
    /// Its task.
    pub task: String,
    /// Its backend.
    pub backend: Option<String>,
    /// Instances in its environment.
    pub num_envs: usize,
    /// Its action width.
    pub action_dim: usize,
    /// Its observation spaces: name and width.
    pub spaces: Vec<(String, usize)>,
}

/// The learner's state that workers act with, sent before every rollout.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Broadcast {
    /// Updates done (the rollout about to be collected is for update `update + 1`).
    pub update: u64,
    /// Names and shapes of the weights; their values are the message's blobs, in order.
    pub weights: Vec<(String, Vec<usize>)>,
    /// Observation normalizer to act with.
    pub obs_norm: Option<RunningNorm>,
    /// Value normalizer (critic outputs → returns).
    pub value_norm: Option<RunningNorm>,
    /// The learner's sampling stream, for worker 0 (the others keep their own).
    pub rng: Option<RngState>,
    /// The curricula's state, for workers that follow them.
    pub training_state: Option<serde_json::Value>,
    /// Reset every environment first with this seed (worker `k` adds its offset): a resumed
    /// run that cannot continue its episodes exactly.
    pub reset_seed: Option<u64>,
    /// Continue exactly from this run state (worker 0 of a one-worker run, on resume).
    pub restore: Option<RunState>,
}

impl Broadcast {
    /// The message: this header, the weights' values as blobs.
    pub fn encode(&self, weights: &[NamedWeights]) -> Result<Vec<u8>> {
        let header = Broadcast {
            weights: weights
                .iter()
                .map(|w| (w.name.clone(), w.shape.clone()))
                .collect(),
            ..self.clone()
        };
        let blobs: Vec<&[f32]> = weights.iter().map(|w| w.values.as_slice()).collect();
        wire::encode(&header, &blobs)
    }

    /// Reads a message of [`encode`](Self::encode).
    pub fn decode(bytes: &[u8]) -> Result<(Broadcast, Vec<NamedWeights>)> {
        let (header, blobs): (Broadcast, _) = wire::decode(bytes)?;
        if blobs.len() != header.weights.len() {
            return Err(LearnError::Cluster(format!(
                "a broadcast names {} weight tensors and carries {}",
                header.weights.len(),
                blobs.len()
            )));
        }
        let weights = header
            .weights
            .iter()
            .zip(blobs)
            .map(|((name, shape), values)| NamedWeights {
                name: name.clone(),
                shape: shape.clone(),
                values,
            })
            .collect();
        Ok((header, weights))
    }
}

/// The small part of a worker's rollout report.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ReportHeader {
    /// The worker.
    pub worker: usize,
    /// The [`Broadcast::update`] it acted on.
    pub update: u64,
    /// Steps per environment.
    pub steps: usize,
    /// Environments.
    pub envs: usize,
    /// Network input width.
    pub input_dim: usize,
    /// Action width.
    pub action_dim: usize,
    /// Width of a label row (DAgger: the teacher's mean and log-std; 0 for PPO).
    #[serde(default)]
    pub target_dim: usize,
    /// Episodes that ended during the rollout (`env_index` is the worker's own row).
    pub episodes: Vec<EpisodeRecord>,
    /// The observation normalizer after the rollout.
    pub obs_norm: Option<RunningNorm>,
    /// Statistics of the rollout's observations alone ([`RunningNorm::since`]).
    pub obs_norm_added: Option<RunningNorm>,
    /// The worker's sampling stream after the rollout.
    pub rng: RngState,
    /// Its environment's training state after the rollout (the curricula it decided, with one
    /// worker).
    pub training_state: serde_json::Value,
    /// Its environment's [`inhand_core::env::VecEnv::end_iteration`] values (NaN where a
    /// value does not apply: `null` in the JSON).
    #[serde(with = "nan_as_null")]
    pub iteration_metrics: Vec<f64>,
    /// Whether the blobs include the actor's and the critic's starting hidden state.
    pub hidden: (bool, bool),
}

/// One worker's rollout: the buffer `Ppo::collect` filled, with what the learner merges.
#[derive(Clone, Debug)]
pub struct Report {
    /// Everything but the arrays.
    pub header: ReportHeader,
    /// The rollout (`steps × envs` rows, step-major).
    pub buffer: RolloutBuffer,
    /// Actor hidden state the rollout began from, `[envs × gru_hidden]`.
    pub h0_actor: Option<Vec<f32>>,
    /// Critic hidden state the rollout began from.
    pub h0_critic: Option<Vec<f32>>,
}

impl Report {
    /// The message.
    pub fn encode(&self) -> Result<Vec<u8>> {
        let b = &self.buffer;
        let dones: Vec<f32> = b.dones.iter().map(|&d| f32::from(u8::from(d))).collect();
        let mut blobs: Vec<&[f32]> = vec![
            &b.inputs,
            &b.actions,
            &b.log_probs,
            &b.values,
            &b.rewards,
            &dones,
            &b.keep,
            &b.advantages,
            &b.returns,
            &b.targets,
        ];
        blobs.extend(self.h0_actor.as_deref());
        blobs.extend(self.h0_critic.as_deref());
        let header = ReportHeader {
            hidden: (self.h0_actor.is_some(), self.h0_critic.is_some()),
            ..self.header.clone()
        };
        wire::encode(&header, &blobs)
    }

    /// Reads a message of [`encode`](Self::encode), checking every array's size.
    pub fn decode(bytes: &[u8]) -> Result<Report> {
        let (header, blobs): (ReportHeader, Vec<Vec<f32>>) = wire::decode(bytes)?;
        let want = 10 + usize::from(header.hidden.0) + usize::from(header.hidden.1);
        if blobs.len() != want {
            return Err(LearnError::Cluster(format!(
                "a report carries {} arrays, its header says {want}",
                blobs.len()
            )));
        }
        let rows = header.steps * header.envs;
        let widths = [
            header.input_dim,
            header.action_dim,
            1,
            1,
            1,
            1,
            1,
            1,
            1,
            header.target_dim,
        ];
        let mut it = blobs.into_iter();
        let mut parts = Vec::with_capacity(widths.len());
        for (k, width) in widths.into_iter().enumerate() {
            let v = it.next().unwrap_or_default();
            if v.len() != rows * width {
                return Err(LearnError::Cluster(format!(
                    "report array {k} holds {} values, want {rows} × {width}",
                    v.len()
                )));
            }
            parts.push(v);
        }
        let h0_actor = header.hidden.0.then(|| it.next().unwrap_or_default());
        let h0_critic = header.hidden.1.then(|| it.next().unwrap_or_default());
        let mut parts = parts.into_iter();
        let mut next = || parts.next().unwrap_or_default();
        let buffer = RolloutBuffer {
            steps: header.steps,
            envs: header.envs,
            input_dim: header.input_dim,
            action_dim: header.action_dim,
            inputs: next(),
            actions: next(),
            log_probs: next(),
            values: next(),
            rewards: next(),
            dones: next().into_iter().map(|d| d != 0.0).collect(),
            keep: next(),
            advantages: next(),
            returns: next(),
            targets: next(),
            target_dim: header.target_dim,
        };
        Ok(Report {
            header,
            buffer,
            h0_actor,
            h0_critic,
        })
    }

    /// The first non-finite value in the rollout's arrays, by name (a worker whose physics or
    /// policy went bad: its batch must not be learned from).
    pub fn non_finite(&self) -> Option<&'static str> {
        let b = &self.buffer;
        let arrays: [(&'static str, &[f32]); 9] = [
            ("inputs", &b.inputs),
            ("actions", &b.actions),
            ("log_probs", &b.log_probs),
            ("values", &b.values),
            ("rewards", &b.rewards),
            ("keep", &b.keep),
            ("advantages", &b.advantages),
            ("returns", &b.returns),
            ("targets", &b.targets),
        ];
        arrays
            .into_iter()
            .find(|(_, v)| v.iter().any(|x| !x.is_finite()))
            .map(|(name, _)| name)
            .or_else(|| {
                let hidden = self.h0_actor.iter().chain(&self.h0_critic);
                hidden
                    .flatten()
                    .any(|x| !x.is_finite())
                    .then_some("hidden state")
            })
    }
}

/// A worker's run state with its acting state: what a one-worker run's checkpoint keeps.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct WorkerRunState {
    /// Its environment's [`inhand_core::env::VecEnv::run_state`].
    pub env: Option<serde_json::Value>,
    /// Its learner copy's acting state (JSON; `null` before the first rollout).
    pub acting: serde_json::Value,
}

/// `f64`s whose NaNs travel as JSON `null` (JSON has no NaN).
mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(values: &[f64], s: S) -> Result<S::Ok, S::Error> {
        let values: Vec<Option<f64>> = values.iter().map(|v| v.is_finite().then_some(*v)).collect();
        values.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        let values = Vec::<Option<f64>>::deserialize(d)?;
        Ok(values.into_iter().map(|v| v.unwrap_or(f64::NAN)).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report() -> Report {
        let buffer = RolloutBuffer::new(2, 3, 4, 1, 0).expect("small buffer");
        Report {
            header: ReportHeader {
                worker: 1,
                update: 7,
                steps: 2,
                envs: 3,
                input_dim: 4,
                action_dim: 1,
                target_dim: 0,
                episodes: Vec::new(),
                obs_norm: None,
                obs_norm_added: None,
                rng: RngState {
                    seed: [3; 32],
                    stream: 1,
                    word_pos: 99,
                },
                training_state: serde_json::Value::Null,
                iteration_metrics: vec![1.5, f64::NAN],
                hidden: (false, false),
            },
            buffer,
            h0_actor: Some(vec![0.25; 6]),
            h0_critic: None,
        }
    }

    #[test]
    fn a_report_round_trips_with_its_nans_and_hidden_state() {
        let mut r = report();
        r.buffer.dones[4] = true;
        r.buffer.rewards[2] = -3.0;
        let back = Report::decode(&r.encode().unwrap()).unwrap();
        assert_eq!(back.buffer.dones, r.buffer.dones);
        assert_eq!(back.buffer.rewards, r.buffer.rewards);
        assert_eq!(back.h0_actor, r.h0_actor);
        assert_eq!(back.h0_critic, None);
        assert_eq!(back.header.iteration_metrics[0], 1.5);
        assert!(back.header.iteration_metrics[1].is_nan());
        assert_eq!(back.header.rng, r.header.rng);
        assert_eq!(back.non_finite(), None);
        let mut bad = back;
        bad.buffer.values[5] = f32::INFINITY;
        assert_eq!(bad.non_finite(), Some("values"));
    }

    #[test]
    fn a_report_whose_arrays_do_not_fit_its_header_is_refused() {
        let mut r = report();
        r.buffer.inputs.pop();
        let err = Report::decode(&r.encode().unwrap())
            .unwrap_err()
            .to_string();
        assert!(err.contains("array 0 holds 23 values"), "{err}");
    }
}
