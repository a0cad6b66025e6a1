//! `inhand._native.Policy`: a checkpoint's actor on numpy observations.
//!
//! The checkpoint is loaded by the learners' own code (`checkpoint::resolve`, `load_agent`:
//! SHA-256 checked, network rebuilt from `config.json`, the observation normalizer's frozen
//! statistics applied to every input), and acting goes through `Agent::act`, the function
//! training and `inhand eval` use. A vision student (a checkpoint with a `vision` network) is
//! loaded by `VisionStudent::load` and acts through `VisionStudent::act_on` on the vector part
//! of the `points` space and the voxel clouds `voxel_clouds()` gives. Per-environment acting
//! state (GRU hidden state, previous action) lives here and is reset row by row with an
//! `episode_start` mask.

use std::path::PathBuf;
use std::sync::Mutex;

use candle_core::Device;
use inhand_core::env::{EnvSpec, ObservationSpace, VecEnv};
use inhand_learners::agent::{ActState, Agent};
use inhand_learners::checkpoint::{self, CheckpointMeta};
use inhand_learners::rollout::to_env_actions;
use inhand_learners::runner::{Learner, SaveContext};
use inhand_learners::vision_student::{VisionActState, VisionStudent};
use inhand_learners::{Config, NetworkConfig, NetworkKind, Ppo};
use numpy::{PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyList;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::clouds::read_clouds;
use crate::env::{array2, read_rows};
use crate::env_build::MAX_NUM_ENVS;
use crate::{guard, runtime_error, value_error};

/// The network and its acting state (`None` until the first `act`, or after `reset_state`).
enum Model {
    /// An MLP or GRU actor on a vector space.
    Dense {
        agent: Agent,
        state: Option<ActState>,
    },
    /// A vision student on the `points` space: vector part and voxel clouds.
    Vision {
        student: VisionStudent,
        state: Option<VisionActState>,
        /// The voxel edge it was trained at (from its task config), m.
        voxel_m: Option<f64>,
    },
}

/// The model and the stream of the sampled actions' noise.
struct Acting {
    model: Model,
    rng: ChaCha8Rng,
}

/// A policy loaded from an inhand checkpoint (`Policy.load(path)`), acting on batches of raw
/// observations of the space it was trained on (`observation_space`, `obs_dim`). Returns
/// normalized actions in [−1, 1] (the hand tasks' action space).
#[pyclass(module = "inhand._native", frozen)]
pub struct Policy {
    inner: Mutex<Acting>,
    meta: CheckpointMeta,
    path: PathBuf,
    obs_dim: usize,
    action_dim: usize,
    recurrent: bool,
}

impl Policy {
    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, Acting>> {
        self.inner.lock().map_err(|_| {
            runtime_error(anyhow::anyhow!(
                "this policy is unusable after an internal error; load it again"
            ))
        })
    }
}

/// The environment description a checkpoint's network needs (one space, the one it was
/// trained on; hand-task action bounds).
fn spec_of(meta: &CheckpointMeta) -> anyhow::Result<EnvSpec> {
    let a = meta.net.action_dim;
    let extra = if meta.prev_action_input { a } else { 0 };
    let obs_dim = meta.net.input_dim.checked_sub(extra).ok_or_else(|| {
        anyhow::anyhow!(
            "checkpoint network input {} is smaller than its previous-action input {extra}",
            meta.net.input_dim
        )
    })?;
    Ok(EnvSpec {
        num_envs: 1,
        action_dim: a,
        action_low: vec![-1.0; a],
        action_high: vec![1.0; a],
        observation_spaces: vec![ObservationSpace {
            name: meta.space_name.clone(),
            dim: obs_dim,
        }],
        max_episode_steps: 1,
    })
}

#[pymethods]
impl Policy {
    /// Loads a checkpoint directory, or a run directory / `checkpoints/` folder with a
    /// `latest` pointer. `seed` seeds the noise of sampled (non-deterministic) actions.
    #[staticmethod]
    #[pyo3(signature = (path, seed = 0))]
    fn load(py: Python<'_>, path: PathBuf, seed: u64) -> PyResult<Self> {
        guard("Policy.load", || {
            py.detach(|| -> anyhow::Result<Self> {
                let dir = checkpoint::resolve(&path)?;
                let meta = checkpoint::read_meta(&dir)?;
                let spec = spec_of(&meta)?;
                let (model, meta, obs_dim, action_dim, recurrent) = if meta.vision.is_some() {
                    let (student, meta) = VisionStudent::load(&dir, &spec)?;
                    let voxel_m = meta.task_config["points"]["cloud"]["voxel_m"].as_f64();
                    let (obs_dim, action_dim) = (student.config().vector_dim, student.action_dim());
                    let model = Model::Vision {
                        student,
                        state: None,
                        voxel_m,
                    };
                    (model, meta, obs_dim, action_dim, true)
                } else {
                    let (agent, meta) = checkpoint::load_agent(&dir, &spec, &Device::Cpu)?;
                    let (obs_dim, action_dim) = (agent.obs_dim, agent.action_dim());
                    let recurrent = agent.net.is_recurrent();
                    let model = Model::Dense { agent, state: None };
                    (model, meta, obs_dim, action_dim, recurrent)
                };
                Ok(Self {
                    inner: Mutex::new(Acting {
                        model,
                        rng: ChaCha8Rng::seed_from_u64(seed),
                    }),
                    meta,
                    path: dir,
                    obs_dim,
                    action_dim,
                    recurrent,
                })
            })
            .map_err(value_error)
        })
    }

    /// Actions for a batch of observations (`float32 [batch × obs_dim]`): the mean
    /// (`deterministic=True`, what `inhand eval` runs) or a sample of the policy's Gaussian,
    /// clipped to [−1, 1]. `episode_start` (`bool [batch]`) marks rows whose observation starts
    /// an episode: their recurrent state and previous action are reset first (with
    /// `SAME_STEP` autoreset: `terminated | truncated` of the previous step). The first call,
    /// a call after `reset_state()` and a call with a new batch size start every row.
    /// With `low` and `high` (an environment's action bounds, `float32 [action_dim]`) the
    /// actions are mapped from [−1, 1] to them exactly as `inhand eval` does (for the hand
    /// tasks' [−1, 1] bounds this only rounds; the pendulum's torque needs it).
    /// A vision student (`vision`) also takes `clouds`, one per row, as `voxel_clouds()` of a
    /// `points` environment returns them; `obs` is then that space's vector part.
    #[pyo3(signature = (obs, episode_start = None, deterministic = true, low = None, high = None, clouds = None))]
    #[allow(clippy::too_many_arguments)]
    fn act<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f32>,
        episode_start: Option<PyReadonlyArray1<'py, bool>>,
        deterministic: bool,
        low: Option<Vec<f32>>,
        high: Option<Vec<f32>>,
        clouds: Option<Bound<'py, PyList>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        guard("Policy.act", || {
            let bounds = match (low, high) {
                (None, None) => None,
                (Some(l), Some(h)) if l.len() == self.action_dim && h.len() == self.action_dim => {
                    Some((l, h))
                }
                (l, h) => {
                    return Err(value_error(anyhow::anyhow!(
                        "low and high must both be given, with {} values each (got {:?} and {:?})",
                        self.action_dim,
                        l.map(|v| v.len()),
                        h.map(|v| v.len())
                    )))
                }
            };
            let rows = obs.shape()[0];
            if rows == 0 || rows > MAX_NUM_ENVS {
                return Err(value_error(anyhow::anyhow!(
                    "obs has {rows} rows, expected 1 to {MAX_NUM_ENVS}"
                )));
            }
            let obs = read_rows("obs", &obs, rows, self.obs_dim)?;
            if let Some(k) = obs.iter().position(|v| !v.is_finite()) {
                return Err(value_error(anyhow::anyhow!(
                    "obs has a non-finite value ({}) in row {}, column {}",
                    obs[k],
                    k / self.obs_dim,
                    k % self.obs_dim
                )));
            }
            let starts: Option<Vec<bool>> = match episode_start {
                Some(mask) => {
                    let mask: Vec<bool> = mask.as_array().iter().copied().collect();
                    if mask.len() != rows {
                        return Err(value_error(anyhow::anyhow!(
                            "episode_start has {} entries, obs has {rows} rows",
                            mask.len()
                        )));
                    }
                    Some(mask)
                }
                None => None,
            };
            let a = self.action_dim;
            let trained_voxel_m = match &self.lock()?.model {
                Model::Vision { voxel_m, .. } => Some(*voxel_m),
                Model::Dense { .. } => None,
            };
            let clouds = match (trained_voxel_m, clouds) {
                (Some(voxel_m), Some(list)) => Some(read_clouds(&list, rows, voxel_m)?),
                (Some(_), None) => {
                    return Err(value_error(anyhow::anyhow!(
                        "this policy is a vision student: act needs `clouds` (voxel_clouds() of \
                         a `points` environment), one per row"
                    )))
                }
                (None, Some(_)) => {
                    return Err(value_error(anyhow::anyhow!(
                        "this policy acts on `{}` vectors only; `clouds` is for vision students",
                        self.meta.space_name
                    )))
                }
                (None, None) => None,
            };
            let actions = py.detach(|| -> PyResult<Vec<f32>> {
                let mut guard = self.lock()?;
                let acting = &mut *guard;
                let starts = starts.iter().flatten().enumerate();
                let (mean, log_std) = match &mut acting.model {
                    Model::Dense { agent, state } => {
                        let state = match state.take() {
                            Some(s) if s.keep.len() == rows => state.insert(s),
                            _ => state.insert(agent.start(rows).map_err(runtime_error)?),
                        };
                        for (i, &start) in starts {
                            if start {
                                state.keep[i] = 0.0;
                                state.prev_action[i * a..(i + 1) * a].fill(0.0);
                            }
                        }
                        let mut inputs = Vec::new();
                        agent.inputs(&obs, state, &mut inputs);
                        let out = agent.act(&inputs, state).map_err(value_error)?;
                        (out.mean, out.log_std)
                    }
                    Model::Vision { student, state, .. } => {
                        let state = match state.take() {
                            Some(s) if s.keep.len() == rows => state.insert(s),
                            _ => state.insert(student.start(rows).map_err(runtime_error)?),
                        };
                        for (i, &start) in starts {
                            if start {
                                state.keep[i] = 0.0;
                            }
                        }
                        let clouds = clouds.as_deref().unwrap_or_default();
                        let out = student.act_on(&obs, clouds, state).map_err(value_error)?;
                        state.keep.fill(1.0);
                        (out.mean, out.log_std)
                    }
                };
                let applied: Vec<f32> = if deterministic {
                    mean.iter().map(|m| m.clamp(-1.0, 1.0)).collect()
                } else {
                    mean.iter()
                        .zip(&log_std)
                        .map(|(m, s)| {
                            let eps: f32 = StandardNormal.sample(&mut acting.rng);
                            (m + s.exp() * eps).clamp(-1.0, 1.0)
                        })
                        .collect()
                };
                if let Model::Dense {
                    state: Some(state), ..
                } = &mut acting.model
                {
                    state.prev_action.copy_from_slice(&applied);
                    state.keep.fill(1.0);
                }
                Ok(match &bounds {
                    Some((low, high)) => {
                        let mut env_actions = Vec::with_capacity(applied.len());
                        to_env_actions(&applied, low, high, &mut env_actions);
                        env_actions
                    }
                    None => applied,
                })
            })?;
            array2(py, actions, rows, a)
        })
    }

    /// Forgets the acting state: the next `act` starts every row.
    fn reset_state(&self) -> PyResult<()> {
        guard("Policy.reset_state", || {
            match &mut self.lock()?.model {
                Model::Dense { state, .. } => *state = None,
                Model::Vision { state, .. } => *state = None,
            }
            Ok(())
        })
    }

    /// Dimension of the observations `act` takes.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Dimension of the actions `act` returns.
    #[getter]
    fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// The observation space the policy was trained on (`full`, `reduced`, …).
    #[getter]
    fn observation_space(&self) -> String {
        self.meta.space_name.clone()
    }

    /// Whether the network is recurrent (GRU).
    #[getter]
    fn recurrent(&self) -> bool {
        self.recurrent
    }

    /// Whether the policy is a vision student (`act` then needs `clouds`).
    #[getter]
    fn vision(&self) -> bool {
        self.meta.vision.is_some()
    }

    /// Whether the previous action is part of the network's input.
    #[getter]
    fn prev_action_input(&self) -> bool {
        self.meta.prev_action_input
    }

    /// Whether inputs are normalized with the checkpoint's observation statistics.
    #[getter]
    fn normalizes_observations(&self) -> bool {
        self.meta.obs_norm.is_some()
    }

    /// The task the policy was trained on (e.g. `up@cube`).
    #[getter]
    fn task(&self) -> String {
        self.meta.task.clone()
    }

    /// The physics backend it was trained on (`None` when the checkpoint does not record it).
    #[getter]
    fn backend(&self) -> Option<String> {
        self.meta.backend.clone()
    }

    /// `teacher` (PPO) or `student` (DAgger).
    #[getter]
    fn role(&self) -> String {
        self.meta.role.to_string()
    }

    /// The checkpoint directory that was loaded.
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    /// The full task configuration the policy was trained with, as JSON (`null` if none).
    #[getter]
    fn task_config_json(&self) -> String {
        self.meta.task_config.to_string()
    }

    /// The environment's training state (curricula) at the save, as JSON.
    #[getter]
    fn env_state_json(&self) -> String {
        self.meta.env_state.to_string()
    }
}

/// Test helper: writes an untrained PPO checkpoint for the pendulum (`network` `mlp` or `gru`,
/// small widths, observation normalization on, previous action as input) under `dir`, and
/// returns the checkpoint directory. Used by the Python tests to exercise recurrent policies;
/// no shipped checkpoint is recurrent.
#[pyfunction]
#[pyo3(signature = (dir, network = "gru", num_envs = 2, seed = 0))]
pub fn write_untrained_checkpoint(
    py: Python<'_>,
    dir: PathBuf,
    network: &str,
    num_envs: usize,
    seed: u64,
) -> PyResult<PathBuf> {
    guard("write_untrained_checkpoint", || {
        let kind = match network {
            "mlp" => NetworkKind::Mlp,
            "gru" => NetworkKind::Gru,
            other => {
                return Err(value_error(anyhow::anyhow!(
                    "unknown network `{other}`; known: mlp, gru"
                )))
            }
        };
        py.detach(|| -> anyhow::Result<PathBuf> {
            let env = inhand_tasks::pendulum::PendulumVecEnv::new(num_envs, seed)?;
            let cfg = Config {
                seed,
                num_envs,
                network: NetworkConfig {
                    kind,
                    hidden: vec![16],
                    gru_hidden: 8,
                    post_gru: vec![8],
                    prev_action_input: true,
                    normalize_observations: true,
                    ..Default::default()
                },
                ..Config::default()
            };
            let ppo = Ppo::new(cfg, env.spec(), &Device::Cpu)?;
            let ctx = SaveContext {
                task: "pendulum".into(),
                ..SaveContext::default()
            };
            Ok(Learner::save(&ppo, &dir, &ctx)?)
        })
        .map_err(value_error)
    })
}
