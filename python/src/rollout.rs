//! `inhand._native.rust_rollout`: a rollout that stays in Rust from start to end, for checking
//! that the Python environment hands out the same numbers as the Rust side for the same seed.
//!
//! The environment is built by the same [`crate::env_build::build`] (i.e. `inhand::envs`, the
//! CLI's path) and stepped directly through `VecEnv`; a policy, when given, acts exactly like
//! `inhand eval`'s loop (`inhand_learners::eval::evaluate`: mean actions clipped to [−1, 1],
//! recurrent state advanced with the episode ends).

use std::path::{Path, PathBuf};

use candle_core::Device;
use inhand_core::env::{EnvSpec, VecEnv};
use inhand_learners::agent::{ActState, Agent};
use inhand_learners::checkpoint;
use inhand_learners::rollout::to_env_actions;
use inhand_learners::vision_student::{VisionActState, VisionStudent};
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::env_build::{build, EnvArgs};
use crate::{guard, runtime_error, value_error};

/// A checkpoint's actor with its acting state, as `inhand eval` runs it.
enum Actor {
    Dense(Agent, ActState, Vec<f32>),
    Vision(VisionStudent, VisionActState),
}

impl Actor {
    fn load(path: &Path, spec: &EnvSpec, n: usize) -> anyhow::Result<Self> {
        let dir = checkpoint::resolve(path)?;
        if checkpoint::read_meta(&dir)?.vision.is_some() {
            let (student, _) = VisionStudent::load(&dir, spec)?;
            let state = student.start(n)?;
            return Ok(Self::Vision(student, state));
        }
        let agent = checkpoint::load_agent(&dir, spec, &Device::Cpu)?.0;
        let state = agent.start(n)?;
        Ok(Self::Dense(agent, state, Vec::new()))
    }

    /// Mean actions clipped to [−1, 1] for the environment's current observations.
    fn mean_actions(&mut self, env: &mut dyn VecEnv) -> anyhow::Result<Vec<f32>> {
        let mean = match self {
            Self::Dense(agent, state, inputs) => {
                agent.env_inputs(env, state, inputs);
                agent.act(inputs, state)?.mean
            }
            Self::Vision(student, state) => student.act(env, state)?.mean,
        };
        Ok(mean.iter().map(|a| a.clamp(-1.0, 1.0)).collect())
    }

    fn advance(&mut self, applied: &[f32], dones: &[bool]) {
        match self {
            Self::Dense(_, state, _) => state.advance(applied, dones),
            Self::Vision(_, state) => state.advance(dones),
        }
    }
}

/// Everything a rollout records, step-major.
struct Trace {
    obs: Vec<f32>,
    final_obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
}

/// Builds an environment like `inhand.make_vec` and steps it `steps` times entirely in Rust,
/// with the given `actions` (`float32 [steps × num_envs × action_dim]`) or a checkpoint's mean
/// actions (`policy`). Returns a dict of arrays: `obs` `[steps+1 × num_envs × obs_dim]` (the
/// reset observation first, then after every step's autoreset), `final_obs`
/// `[steps × num_envs × obs_dim]`, `actions`, `reward`, `terminated`, `truncated`.
#[pyfunction]
#[pyo3(signature = (task, backend = "rapier", num_envs = 1, seed = 0, config_json = "{}", observation_space = None, num_threads = None, preset = "default", actions = None, policy = None, steps = 0))]
#[allow(clippy::too_many_arguments)]
pub fn rust_rollout<'py>(
    py: Python<'py>,
    task: &str,
    backend: &str,
    num_envs: usize,
    seed: u64,
    config_json: &str,
    observation_space: Option<&str>,
    num_threads: Option<usize>,
    preset: &str,
    actions: Option<PyReadonlyArray3<'py, f32>>,
    policy: Option<PathBuf>,
    steps: usize,
) -> PyResult<Bound<'py, PyDict>> {
    guard("rust_rollout", || {
        let given = match (&actions, &policy) {
            (Some(a), None) => {
                let shape = a.shape().to_vec();
                Some((a.as_array().iter().copied().collect::<Vec<f32>>(), shape))
            }
            (None, Some(_)) => None,
            _ => {
                return Err(value_error(anyhow::anyhow!(
                    "give exactly one of `actions` and `policy`"
                )))
            }
        };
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
        let mut built = py.detach(|| build(&args)).map_err(value_error)?;
        let spec = built.inner.env().spec().clone();
        let (n, a_dim) = (spec.num_envs, spec.action_dim);
        let d = spec.observation_spaces[built.space].dim;
        let steps = match &given {
            Some((_, shape)) => {
                if shape.len() != 3 || shape[1] != n || shape[2] != a_dim {
                    return Err(value_error(anyhow::anyhow!(
                        "actions has shape {shape:?}, expected [steps, {n}, {a_dim}]"
                    )));
                }
                shape[0]
            }
            None => steps,
        };
        let space = built.space;
        let trace = py
            .detach(|| -> anyhow::Result<Trace> {
                let env = built.inner.env_mut();
                let mut actor = match &policy {
                    Some(path) => Some(Actor::load(path, &spec, n)?),
                    None => None,
                };
                let mut t = Trace {
                    obs: env.observations(space).to_vec(),
                    final_obs: Vec::with_capacity(steps * n * d),
                    actions: Vec::with_capacity(steps * n * a_dim),
                    rewards: Vec::with_capacity(steps * n),
                    terminated: Vec::with_capacity(steps * n),
                    truncated: Vec::with_capacity(steps * n),
                };
                let mut env_actions = Vec::new();
                for s in 0..steps {
                    let applied: Vec<f32> = match (&given, actor.as_mut()) {
                        (Some((all, _)), _) => all[s * n * a_dim..(s + 1) * n * a_dim].to_vec(),
                        (None, Some(actor)) => actor.mean_actions(env)?,
                        _ => unreachable!("actions or a policy, checked above"),
                    };
                    if actor.is_some() {
                        to_env_actions(
                            &applied,
                            &spec.action_low,
                            &spec.action_high,
                            &mut env_actions,
                        );
                    } else {
                        env_actions.clone_from(&applied);
                    }
                    env.step(&env_actions)?;
                    let dones = env.dones();
                    if let Some(actor) = actor.as_mut() {
                        actor.advance(&applied, &dones);
                    }
                    t.actions.extend_from_slice(&env_actions);
                    t.obs.extend_from_slice(env.observations(space));
                    t.final_obs.extend_from_slice(env.final_observations(space));
                    t.rewards.extend_from_slice(env.rewards());
                    t.terminated.extend_from_slice(env.terminated());
                    t.truncated.extend_from_slice(env.truncated());
                    env.take_finished_episodes();
                }
                Ok(t)
            })
            .map_err(runtime_error)?;
        let out = PyDict::new(py);
        let arr3 = |v: Vec<f32>, rows: usize, cols: usize| {
            Array3::from_shape_vec((rows, n, cols), v).map_err(runtime_error)
        };
        let arr2 = |v: Vec<bool>| Array2::from_shape_vec((steps, n), v).map_err(runtime_error);
        out.set_item("obs", arr3(trace.obs, steps + 1, d)?.into_pyarray(py))?;
        out.set_item(
            "final_obs",
            arr3(trace.final_obs, steps, d)?.into_pyarray(py),
        )?;
        out.set_item(
            "actions",
            arr3(trace.actions, steps, a_dim)?.into_pyarray(py),
        )?;
        out.set_item(
            "reward",
            Array2::from_shape_vec((steps, n), trace.rewards)
                .map_err(runtime_error)?
                .into_pyarray(py),
        )?;
        out.set_item("terminated", arr2(trace.terminated)?.into_pyarray(py))?;
        out.set_item("truncated", arr2(trace.truncated)?.into_pyarray(py))?;
        Ok(out)
    })
}
