//! `inhand._native.HandEnv`: a batched environment built by [`inhand::envs`] (hand tasks) or
//! the pendulum, stepped with the GIL released, handing out copies of its buffers as numpy
//! arrays.

use std::sync::Mutex;

use inhand_core::env::EnvSpec;
use inhand_core::geometry::cloud::VOXEL_FEATURE_NAMES;
use inhand_tasks::POINTS_SPACE;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::env_build::{build, EnvArgs, Inner};
use crate::{guard, runtime_error, value_error};

/// One instance's voxel cloud as flat rows: coordinates (3 per voxel), features, voxel edge.
type CloudRows = (Vec<i32>, Vec<f32>, f64);

/// Copies the rows of a flat `[rows × dim]` buffer into a 2-d numpy array.
pub(crate) fn array2<'py>(
    py: Python<'py>,
    data: Vec<f32>,
    rows: usize,
    dim: usize,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let arr = Array2::from_shape_vec((rows, dim), data).map_err(runtime_error)?;
    Ok(arr.into_pyarray(py))
}

/// Reads an `[rows × dim]` float32 array (any memory layout) into a row-major buffer, checking
/// its shape.
pub(crate) fn read_rows(
    what: &str,
    array: &PyReadonlyArray2<'_, f32>,
    rows: usize,
    dim: usize,
) -> PyResult<Vec<f32>> {
    let shape = array.shape();
    if shape != [rows, dim] {
        return Err(value_error(anyhow::anyhow!(
            "{what} has shape {shape:?}, expected [{rows}, {dim}]"
        )));
    }
    Ok(array.as_array().iter().copied().collect())
}

/// Per-instance outcome flags of a hand task's step.
struct Outcomes {
    success: Vec<bool>,
    fell: Vec<bool>,
    unstable: Vec<bool>,
    /// Rotation distance to the goal (rad) or height gap (m) at the end of the step (float32,
    /// as Gymnasium infos carry it).
    error: Vec<f32>,
}

/// What one step hands back, copied out while the GIL is released.
struct StepOut {
    obs: Vec<f32>,
    /// Empty when no episode ended this step (nothing to hand out).
    final_obs: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    /// Hand tasks only.
    outcomes: Option<Outcomes>,
    episodes: Vec<inhand_core::env::EpisodeRecord>,
}

/// A batched inhand environment (`num_envs` instances, same-step autoreset). Used through
/// `inhand.make_vec`, which wraps it as a `gymnasium.vector.VectorEnv`.
#[pyclass(module = "inhand._native", frozen)]
pub struct HandEnv {
    inner: Mutex<Inner>,
    spec: EnvSpec,
    space: usize,
    task: String,
    backend: String,
    config_json: String,
    object_labels: Vec<String>,
    object_ids: Vec<i64>,
    reorientation: Option<bool>,
}

impl HandEnv {
    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, Inner>> {
        self.inner.lock().map_err(|_| {
            runtime_error(anyhow::anyhow!(
                "this environment is unusable after an internal error; build a new one"
            ))
        })
    }

    fn dim(&self) -> usize {
        self.spec.observation_spaces[self.space].dim
    }
}

#[pymethods]
impl HandEnv {
    /// Builds `num_envs` instances of `task` on `backend` (see `inhand.make_vec`).
    #[new]
    #[pyo3(signature = (task, backend = "rapier", num_envs = 1, seed = 0, config_json = "{}", observation_space = None, num_threads = None, preset = "default"))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        task: &str,
        backend: &str,
        num_envs: usize,
        seed: u64,
        config_json: &str,
        observation_space: Option<&str>,
        num_threads: Option<usize>,
        preset: &str,
    ) -> PyResult<Self> {
        guard("HandEnv()", || {
            let args = EnvArgs {
                task,
                backend,
                num_envs,
                seed,
                config_json,
                observation_space,
                num_threads,
                preset,
            };
            let built = py.detach(|| build(&args)).map_err(value_error)?;
            let spec = built.inner.env().spec().clone();
            Ok(Self {
                inner: Mutex::new(built.inner),
                spec,
                space: built.space,
                task: task.to_string(),
                backend: backend.to_string(),
                config_json: built.config.to_string(),
                object_labels: built.object_labels,
                object_ids: built.object_ids,
                reorientation: built.reorientation,
            })
        })
    }

    /// Number of instances.
    #[getter]
    fn num_envs(&self) -> usize {
        self.spec.num_envs
    }

    /// Action dimension of one instance.
    #[getter]
    fn action_dim(&self) -> usize {
        self.spec.action_dim
    }

    /// Lower action bounds (actions are clipped to them).
    #[getter]
    fn action_low(&self) -> Vec<f32> {
        self.spec.action_low.clone()
    }

    /// Upper action bounds.
    #[getter]
    fn action_high(&self) -> Vec<f32> {
        self.spec.action_high.clone()
    }

    /// Dimension of the selected observation space.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.dim()
    }

    /// Name of the selected observation space.
    #[getter]
    fn observation_space(&self) -> String {
        self.spec.observation_spaces[self.space].name.clone()
    }

    /// Every observation space of the environment as `(name, dim)`.
    #[getter]
    fn observation_spaces(&self) -> Vec<(String, usize)> {
        self.spec
            .observation_spaces
            .iter()
            .map(|s| (s.name.clone(), s.dim))
            .collect()
    }

    /// Control steps after which an episode is truncated.
    #[getter]
    fn max_episode_steps(&self) -> usize {
        self.spec.max_episode_steps
    }

    /// The task name the environment was built from.
    #[getter]
    fn task(&self) -> String {
        self.task.clone()
    }

    /// The physics backend.
    #[getter]
    fn backend(&self) -> String {
        self.backend.clone()
    }

    /// The resolved task configuration as JSON (`null` for the pendulum).
    #[getter]
    fn config_json(&self) -> String {
        self.config_json.clone()
    }

    /// Label of every object (index = object id).
    #[getter]
    fn object_labels(&self) -> Vec<String> {
        self.object_labels.clone()
    }

    /// Object id of every instance.
    #[getter]
    fn object_ids(&self) -> Vec<i64> {
        self.object_ids.clone()
    }

    /// Name of the task's error measure in infos: `rotation_error` (rad) for reorientation,
    /// `height_error` (m) for lifting, `None` for the pendulum.
    #[getter]
    fn error_name(&self) -> Option<&'static str> {
        self.reorientation
            .map(|r| if r { "rotation_error" } else { "height_error" })
    }

    /// Resets every instance (instance `i` draws from stream `i` of `seed`); returns the first
    /// observations `[num_envs × obs_dim]`.
    fn reset<'py>(&self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyArray2<f32>>> {
        guard("HandEnv.reset", || {
            let space = self.space;
            let obs = py.detach(|| -> PyResult<Vec<f32>> {
                let mut inner = self.lock()?;
                inner.env_mut().reset(seed).map_err(runtime_error)?;
                Ok(inner.env().observations(space).to_vec())
            })?;
            array2(py, obs, self.spec.num_envs, self.dim())
        })
    }

    /// Resets the instances where `mask` (`bool [num_envs]`) is true, each from stream `i` of
    /// `seed` as a full reset would; the others keep their episodes. Returns all observations.
    fn reset_masked<'py>(
        &self,
        py: Python<'py>,
        seed: u64,
        mask: Vec<bool>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        guard("HandEnv.reset_masked", || {
            if mask.len() != self.spec.num_envs {
                return Err(value_error(anyhow::anyhow!(
                    "reset_mask has {} entries, expected one per env ({})",
                    mask.len(),
                    self.spec.num_envs
                )));
            }
            let space = self.space;
            let obs = py.detach(|| -> PyResult<Vec<f32>> {
                let mut inner = self.lock()?;
                inner
                    .env_mut()
                    .reset_masked(seed, &mask)
                    .map_err(runtime_error)?;
                Ok(inner.env().observations(space).to_vec())
            })?;
            array2(py, obs, self.spec.num_envs, self.dim())
        })
    }

    /// One control step of every instance with `actions` (`float32 [num_envs × action_dim]`).
    /// Returns `(obs, rewards, terminated, truncated, final_obs, extras)`: `obs` after the
    /// same-step autoreset, `final_obs` the observation each finished episode ended on (other
    /// rows unspecified), `extras` a dict of per-instance outcome arrays (`success`, `fell`,
    /// `unstable`, `error`; hand tasks) and `episodes`, the episodes that ended this step.
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        guard("HandEnv.step", || {
            let (n, a, d) = (self.spec.num_envs, self.spec.action_dim, self.dim());
            let actions = read_rows("actions", &actions, n, a)?;
            let space = self.space;
            let out = py.detach(|| -> PyResult<StepOut> {
                let mut inner = self.lock()?;
                inner.env_mut().step(&actions).map_err(runtime_error)?;
                let outcomes = match inner.hand() {
                    Some(env) => {
                        let o = env.outcomes();
                        Some(Outcomes {
                            success: o.iter().map(|o| o.success).collect(),
                            fell: o.iter().map(|o| o.fell).collect(),
                            unstable: o.iter().map(|o| o.unstable).collect(),
                            error: o.iter().map(|o| o.error as f32).collect(),
                        })
                    }
                    None => None,
                };
                let env = inner.env_mut();
                let episodes = env.take_finished_episodes();
                let any_done = env
                    .terminated()
                    .iter()
                    .zip(env.truncated())
                    .any(|(t, u)| *t || *u);
                Ok(StepOut {
                    obs: env.observations(space).to_vec(),
                    final_obs: if any_done {
                        env.final_observations(space).to_vec()
                    } else {
                        Vec::new()
                    },
                    rewards: env.rewards().to_vec(),
                    terminated: env.terminated().to_vec(),
                    truncated: env.truncated().to_vec(),
                    outcomes,
                    episodes,
                })
            })?;
            let extras = PyDict::new(py);
            if let Some(o) = out.outcomes {
                extras.set_item("success", PyArray1::from_vec(py, o.success))?;
                extras.set_item("fell", PyArray1::from_vec(py, o.fell))?;
                extras.set_item("unstable", PyArray1::from_vec(py, o.unstable))?;
                extras.set_item("error", PyArray1::from_vec(py, o.error))?;
            }
            // The per-step hot path builds only what a step with no finished episode needs.
            if out.episodes.is_empty() {
                extras.set_item("episodes", py.None())?;
            } else {
                extras.set_item("episodes", episodes_dict(py, &out.episodes)?)?;
            }
            let items: Vec<Bound<'py, PyAny>> = vec![
                array2(py, out.obs, n, d)?.into_any(),
                PyArray1::from_vec(py, out.rewards).into_any(),
                PyArray1::from_vec(py, out.terminated).into_any(),
                PyArray1::from_vec(py, out.truncated).into_any(),
                if out.final_obs.is_empty() {
                    py.None().into_bound(py)
                } else {
                    array2(py, out.final_obs, n, d)?.into_any()
                },
                extras.into_any(),
            ];
            pyo3::types::PyTuple::new(py, items)
        })
    }

    /// What the cameras see now, per instance (`observation_space="points"` only): a list of
    /// `num_envs` dicts with `coords` (`int32 [voxels × 3]`, integer voxel coordinates),
    /// `features` (`float32 [voxels × 5]`: `r, g, b, occupancy, goal`) and `voxel_m` (the
    /// voxel edge, m). The scene cloud and the goal cloud are one set, told apart by `goal`.
    /// Rendered lazily after each step or reset, on the environment's threads.
    fn voxel_clouds<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyList>> {
        guard("HandEnv.voxel_clouds", || {
            let clouds = py.detach(|| -> PyResult<Vec<CloudRows>> {
                let mut inner = self.lock()?;
                let clouds = inner
                    .env_mut()
                    .voxel_clouds()
                    .map_err(runtime_error)?
                    .ok_or_else(|| {
                        value_error(anyhow::anyhow!(
                            "voxel clouds need observation_space=\"{POINTS_SPACE}\" (this \
                             environment was built with `{}`)",
                            self.spec.observation_spaces[self.space].name
                        ))
                    })?;
                Ok(clouds
                    .iter()
                    .map(|c| {
                        let coords = c.coords.iter().flatten().copied().collect();
                        (coords, c.features.clone(), c.voxel_m)
                    })
                    .collect())
            })?;
            let features = VOXEL_FEATURE_NAMES.len();
            let list = pyo3::types::PyList::empty(py);
            for (coords, values, voxel_m) in clouds {
                let voxels = coords.len() / 3;
                let d = PyDict::new(py);
                let coords = Array2::from_shape_vec((voxels, 3), coords)
                    .map_err(|e| runtime_error(anyhow::anyhow!(e)))?;
                let values = Array2::from_shape_vec((voxels, features), values)
                    .map_err(|e| runtime_error(anyhow::anyhow!(e)))?;
                d.set_item("coords", coords.into_pyarray(py))?;
                d.set_item("features", values.into_pyarray(py))?;
                d.set_item("voxel_m", voxel_m)?;
                list.append(d)?;
            }
            Ok(list)
        })
    }

    /// Counters over the life of the environment (hand tasks; empty for the pendulum).
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        guard("HandEnv.stats", || {
            let d = PyDict::new(py);
            if let Some(env) = self.lock()?.hand() {
                let s = env.stats();
                d.set_item("steps", s.steps)?;
                d.set_item("episodes", s.episodes)?;
                d.set_item("successes", s.successes)?;
                d.set_item("falls", s.falls)?;
                d.set_item("timeouts", s.timeouts)?;
                d.set_item("instabilities", s.instabilities)?;
                d.set_item("nan_actions", s.nan_actions)?;
            }
            Ok(d)
        })
    }
}

/// The episodes that ended this step, as a dict of columns (`env_index`, `length`,
/// `goals_reached`, `return`, `success`, `final_error`).
fn episodes_dict<'py>(
    py: Python<'py>,
    eps: &[inhand_core::env::EpisodeRecord],
) -> PyResult<Bound<'py, PyDict>> {
    let episodes = PyDict::new(py);
    let col_i64 = |f: &dyn Fn(&inhand_core::env::EpisodeRecord) -> i64| {
        PyArray1::from_vec(py, eps.iter().map(f).collect())
    };
    episodes.set_item("env_index", col_i64(&|e| e.env_index as i64))?;
    episodes.set_item("length", col_i64(&|e| e.length as i64))?;
    episodes.set_item("goals_reached", col_i64(&|e| i64::from(e.goals_reached)))?;
    episodes.set_item(
        "return",
        PyArray1::from_vec(py, eps.iter().map(|e| e.episode_return).collect()),
    )?;
    episodes.set_item(
        "success",
        PyArray1::from_vec(py, eps.iter().map(|e| e.success).collect()),
    )?;
    episodes.set_item(
        "final_error",
        PyArray1::from_vec(
            py,
            eps.iter()
                .map(|e| e.final_error.unwrap_or(f64::NAN))
                .collect(),
        ),
    )?;
    Ok(episodes)
}
