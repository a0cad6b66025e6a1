//! What a cluster's learner and workers tell each other. Every message is a
//! [`super::wire`] message; the learner's [`Broadcast`] is encoded once per update and
//! sent to every worker.

use inhand_core::env::EpisodeRecord;
use inhand_core::geometry::cloud::{VoxelCloud, VOXEL_FEATURES};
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
    /// Whether the student is a vision student ([`crate::VisionDagger`]): the worker's
    /// environment renders voxel clouds and its reports carry them.
    #[serde(default)]
    pub vision: bool,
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
    /// A vision student's rollout: the active voxels of each row's cloud (empty for vector
    /// learners); the clouds' coordinates, features and counts are three blobs after the rest.
    #[serde(default)]
    pub cloud_voxels: Vec<usize>,
    /// The clouds' voxel edge, m.
    #[serde(default)]
    pub voxel_m: f64,
    /// Width of a vision student's auxiliary target rows (0: none; else one blob at the end).
    #[serde(default)]
    pub aux_dim: usize,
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
    /// A vision student's voxel cloud of every row (empty for vector learners).
    pub clouds: Vec<VoxelCloud>,
    /// A vision student's auxiliary targets, `rows × header.aux_dim`.
    pub aux_targets: Vec<f32>,
}

/// Largest integer an `f32` blob holds exactly (voxel coordinates and counts travel as
/// floats).
const EXACT_IN_F32: i64 = 1 << 24;

/// The clouds of a report as three blobs (coordinates, features, counts) and their sizes; an
/// error for clouds a blob cannot carry exactly (mixed voxel sizes, coordinates beyond 2²⁴).
fn cloud_blobs(clouds: &[VoxelCloud]) -> Result<(Vec<usize>, f64, [Vec<f32>; 3])> {
    let voxel_m = clouds.first().map_or(0.0, |c| c.voxel_m);
    let total: usize = clouds.iter().map(VoxelCloud::len).sum();
    let (mut coords, mut features, mut counts) = (
        Vec::with_capacity(3 * total),
        Vec::with_capacity(VOXEL_FEATURES * total),
        Vec::with_capacity(total),
    );
    for c in clouds {
        if c.voxel_m != voxel_m && !c.is_empty() {
            return Err(LearnError::Cluster(format!(
                "a rollout's clouds mix voxel sizes ({voxel_m} and {} m)",
                c.voxel_m
            )));
        }
        for &x in c.coords.iter().flatten() {
            if i64::from(x).abs() > EXACT_IN_F32 {
                return Err(LearnError::Cluster(format!(
                    "voxel coordinate {x} is beyond what a report carries exactly (±2²⁴)"
                )));
            }
            coords.push(x as f32);
        }
        features.extend_from_slice(&c.features);
        counts.extend(c.counts.iter().map(|&n| n.min(EXACT_IN_F32 as u32) as f32));
    }
    let voxels = clouds.iter().map(VoxelCloud::len).collect();
    Ok((voxels, voxel_m, [coords, features, counts]))
}

/// The clouds a report's three cloud blobs hold, checked against the header's sizes.
fn clouds_from_blobs(
    voxels: &[usize],
    voxel_m: f64,
    [coords, features, counts]: [Vec<f32>; 3],
) -> Result<Vec<VoxelCloud>> {
    let total: usize = voxels.iter().sum();
    if coords.len() != 3 * total
        || features.len() != VOXEL_FEATURES * total
        || counts.len() != total
    {
        return Err(LearnError::Cluster(format!(
            "a report's clouds hold {} coordinates, {} features and {} counts for {total} voxels",
            coords.len(),
            features.len(),
            counts.len()
        )));
    }
    let mut at = 0;
    Ok(voxels
        .iter()
        .map(|&len| {
            let range = at..at + len;
            at += len;
            VoxelCloud {
                voxel_m,
                coords: coords[3 * range.start..3 * range.end]
                    .chunks_exact(3)
                    .map(|c| [c[0] as i32, c[1] as i32, c[2] as i32])
                    .collect(),
                features: features[VOXEL_FEATURES * range.start..VOXEL_FEATURES * range.end]
                    .to_vec(),
                counts: counts[range].iter().map(|&n| n as u32).collect(),
            }
        })
        .collect())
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
        let (cloud_voxels, voxel_m, cloud_parts) = cloud_blobs(&self.clouds)?;
        if !self.clouds.is_empty() {
            blobs.extend(cloud_parts.iter().map(Vec::as_slice));
        }
        let rows = b.steps * b.envs;
        let aux_dim = if self.aux_targets.is_empty() {
            0
        } else {
            blobs.push(&self.aux_targets);
            self.aux_targets.len() / rows.max(1)
        };
        let header = ReportHeader {
            hidden: (self.h0_actor.is_some(), self.h0_critic.is_some()),
            cloud_voxels,
            voxel_m,
            aux_dim,
            ..self.header.clone()
        };
        wire::encode(&header, &blobs)
    }

    /// Reads a message of [`encode`](Self::encode), checking every array's size.
    pub fn decode(bytes: &[u8]) -> Result<Report> {
        let (header, blobs): (ReportHeader, Vec<Vec<f32>>) = wire::decode(bytes)?;
        let with_clouds = !header.cloud_voxels.is_empty();
        let want = 10
            + usize::from(header.hidden.0)
            + usize::from(header.hidden.1)
            + 3 * usize::from(with_clouds)
            + usize::from(header.aux_dim > 0);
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
        let clouds = if with_clouds {
            if header.cloud_voxels.len() != rows {
                return Err(LearnError::Cluster(format!(
                    "a report names {} clouds for {rows} rows",
                    header.cloud_voxels.len()
                )));
            }
            let mut next = || it.next().unwrap_or_default();
            let parts = [next(), next(), next()];
            clouds_from_blobs(&header.cloud_voxels, header.voxel_m, parts)?
        } else {
            Vec::new()
        };
        let aux_targets = if header.aux_dim > 0 {
            let v = it.next().unwrap_or_default();
            if v.len() != rows * header.aux_dim {
                return Err(LearnError::Cluster(format!(
                    "a report's auxiliary targets hold {} values, want {rows} × {}",
                    v.len(),
                    header.aux_dim
                )));
            }
            v
        } else {
            Vec::new()
        };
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
            clouds,
            aux_targets,
        })
    }

    /// The first non-finite value in the rollout's arrays, by name (a worker whose physics or
    /// policy went bad: its batch must not be learned from).
    pub fn non_finite(&self) -> Option<&'static str> {
        let b = &self.buffer;
        let arrays: [(&'static str, &[f32]); 10] = [
            ("inputs", &b.inputs),
            ("actions", &b.actions),
            ("log_probs", &b.log_probs),
            ("values", &b.values),
            ("rewards", &b.rewards),
            ("keep", &b.keep),
            ("advantages", &b.advantages),
            ("returns", &b.returns),
            ("targets", &b.targets),
            ("auxiliary targets", &self.aux_targets),
        ];
        arrays
            .into_iter()
            .find(|(_, v)| v.iter().any(|x| !x.is_finite()))
            .map(|(name, _)| name)
            .or_else(|| {
                self.clouds
                    .iter()
                    .any(|c| c.features.iter().any(|x| !x.is_finite()))
                    .then_some("cloud features")
            })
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
                cloud_voxels: Vec::new(),
                voxel_m: 0.0,
                aux_dim: 0,
            },
            buffer,
            h0_actor: Some(vec![0.25; 6]),
            h0_critic: None,
            clouds: Vec::new(),
            aux_targets: Vec::new(),
        }
    }

    fn cloud(voxels: usize, shift: i32) -> VoxelCloud {
        VoxelCloud {
            voxel_m: 0.003,
            coords: (0..voxels as i32).map(|i| [i + shift, -i, 7]).collect(),
            features: (0..voxels * VOXEL_FEATURES)
                .map(|i| i as f32 * 0.5)
                .collect(),
            counts: (0..voxels as u32).map(|i| i + 1).collect(),
        }
    }

    #[test]
    fn a_vision_report_round_trips_its_clouds_and_auxiliary_targets() {
        let mut r = report();
        r.clouds = (0..6).map(|k| cloud(k, -40_000 * k as i32)).collect();
        r.aux_targets = (0..12).map(|i| i as f32).collect();
        let back = Report::decode(&r.encode().unwrap()).unwrap();
        assert_eq!(back.clouds, r.clouds);
        assert_eq!(back.aux_targets, r.aux_targets);
        assert_eq!(back.header.aux_dim, 2);
        assert_eq!(back.non_finite(), None);
        let mut bad = back;
        bad.clouds[3].features[1] = f32::NAN;
        assert_eq!(bad.non_finite(), Some("cloud features"));
    }

    #[test]
    fn clouds_a_report_cannot_carry_exactly_are_refused() {
        let mut r = report();
        r.clouds = (0..6).map(|_| cloud(2, 0)).collect();
        r.clouds[2].coords[0][1] = (1 << 24) + 1;
        let err = r.encode().unwrap_err().to_string();
        assert!(err.contains("beyond what a report carries"), "{err}");
        r.clouds[2].coords[0][1] = 0;
        r.clouds[4].voxel_m = 0.006;
        let err = r.encode().unwrap_err().to_string();
        assert!(err.contains("mix voxel sizes"), "{err}");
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
