//! The Rust half of `inhand.cluster`: a rollout worker a Ray actor hosts (`ClusterWorker`),
//! and `train_cluster`, which runs `inhand train` itself (same options, learner, run
//! directory) on workers reached through a Python driver object (Ray in `inhand/cluster.py`).
//!
//! Messages cross as `bytes` in the learners' wire format
//! (`inhand_learners::cluster::wire`): Ray moves them without unpickling numpy arrays.

use std::sync::Mutex;

use clap::Parser;
use inhand::cli::distill::{distill_with, DistillArgs};
use inhand::cli::learn::{train_with, ClusterLaunch, TrainArgs};
use inhand_learners::cluster::{
    worker_seed as derived_seed, Hello, RolloutWorker, Transport, WorkerReply, WorkerSpec,
};
use inhand_learners::{LearnError, Result as LearnResult};
use inhand_tasks::TaskConfig;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyList, PyTuple};

use crate::{guard, runtime_error, value_error};

/// One rollout worker: the environment and learner copy a cluster worker holds. Built from a
/// `WorkerSpec` (JSON) by the learner's handshake; each `collect` takes a broadcast and
/// returns the rollout report (both `bytes`).
#[pyclass(module = "inhand._native", frozen)]
pub struct ClusterWorker {
    inner: Mutex<RolloutWorker>,
}

impl ClusterWorker {
    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, RolloutWorker>> {
        self.inner.lock().map_err(|_| {
            runtime_error(anyhow::anyhow!(
                "this worker is unusable after an internal error; start a new one"
            ))
        })
    }
}

fn build_worker(spec_json: &str, threads: Option<usize>) -> anyhow::Result<RolloutWorker> {
    let mut spec: WorkerSpec = serde_json::from_str(spec_json)
        .map_err(|e| anyhow::anyhow!("worker spec: {e} (a learner of another inhand version?)"))?;
    let threads = threads
        .filter(|&t| t > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if spec.config.threads == 0 {
        // "All cores" on a worker means the cores its actor was given.
        spec.config.threads = threads;
    }
    let task_config: Option<TaskConfig> = match &spec.task_config {
        serde_json::Value::Null => None,
        v => Some(serde_json::from_value(v.clone()).map_err(|e| {
            anyhow::anyhow!(
                "worker {}: the learner's task configuration: {e}",
                spec.worker
            )
        })?),
    };
    let backend = spec
        .backend
        .clone()
        .unwrap_or_else(|| inhand::backends::default_backend().to_string());
    if spec.backend.is_some() && !inhand::backends::compiled_backends().contains(&backend.as_str())
    {
        anyhow::bail!(
            "worker {}: this node's inhand has no `{backend}` backend (compiled: {:?}); install the same build on every node",
            spec.worker,
            inhand::backends::compiled_backends()
        );
    }
    let env: Box<dyn inhand::core::env::VecEnv> = match task_config {
        // A vision student's worker renders the cameras' voxel clouds, as `inhand distill` does.
        Some(config) if spec.vision => Box::new(inhand::envs::make_points_env(
            &spec.task,
            &backend,
            spec.config.num_envs,
            spec.config.seed,
            config,
            threads,
        )?),
        None if spec.vision => anyhow::bail!(
            "worker {}: task `{}` has no cameras for a vision student",
            spec.worker,
            spec.task
        ),
        Some(config) => Box::new(inhand::envs::make_hand_env_threads(
            &spec.task,
            &backend,
            spec.config.num_envs,
            spec.config.seed,
            config,
            threads,
        )?),
        None => inhand::cli::envs::make_env(
            &spec.task,
            &backend,
            spec.config.num_envs,
            spec.config.seed,
            None,
        )?,
    };
    Ok(RolloutWorker::new(spec, env, &candle_core::Device::Cpu)?)
}

#[pymethods]
impl ClusterWorker {
    /// Builds the worker a `WorkerSpec` (JSON text) describes; its environment steps on
    /// `threads` threads (default: every core of the machine), and so does its learner copy
    /// when the run's `threads` is 0.
    #[new]
    #[pyo3(signature = (spec_json, threads = None))]
    fn new(py: Python<'_>, spec_json: &str, threads: Option<usize>) -> PyResult<Self> {
        guard("ClusterWorker", || {
            let worker = py
                .detach(|| build_worker(spec_json, threads))
                .map_err(value_error)?;
            Ok(Self {
                inner: Mutex::new(worker),
            })
        })
    }

    /// The handshake (`Hello` as JSON text).
    fn hello(&self) -> PyResult<String> {
        guard("ClusterWorker.hello", || {
            serde_json::to_string(&self.lock()?.hello()).map_err(runtime_error)
        })
    }

    /// One rollout on a broadcast (`bytes`); returns the report (`bytes`).
    fn collect<'py>(&self, py: Python<'py>, broadcast: &[u8]) -> PyResult<Bound<'py, PyBytes>> {
        guard("ClusterWorker.collect", || {
            let report = py.detach(|| self.lock()?.collect(broadcast).map_err(runtime_error))?;
            Ok(PyBytes::new(py, &report))
        })
    }

    /// The environment's run state and the acting state of its episodes (JSON `bytes`).
    fn run_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        guard("ClusterWorker.run_state", || {
            let state = py.detach(|| self.lock()?.run_state().map_err(runtime_error))?;
            Ok(PyBytes::new(py, &state))
        })
    }

    /// Fault injection for tests: the next report carries a NaN reward.
    fn poison_next_report(&self) -> PyResult<()> {
        guard("ClusterWorker.poison_next_report", || {
            self.lock()?.poison_next_report();
            Ok(())
        })
    }
}

/// The environment seed of a worker slot (see `inhand_learners::cluster::worker_seed`).
#[pyfunction]
pub fn worker_seed(seed: u64, worker: usize, restarts: u32) -> u64 {
    derived_seed(seed, worker, restarts)
}

/// Asks a running `train_cluster` to stop after the update in progress, writing its final
/// checkpoint (what SIGTERM does to `inhand train`).
#[pyfunction]
pub fn request_stop() {
    inhand::core::stop::request_stop();
}

/// The transport the learner sees: calls into the Python driver object.
struct PyTransport {
    driver: Py<PyAny>,
}

fn driver_error(what: &str, e: PyErr) -> LearnError {
    LearnError::Cluster(format!("the driver's {what} failed: {e}"))
}

impl Transport for PyTransport {
    fn start(&mut self, specs: &[WorkerSpec]) -> LearnResult<Vec<Hello>> {
        let specs: Vec<String> = specs
            .iter()
            .map(serde_json::to_string)
            .collect::<Result<_, _>>()
            .map_err(|e| LearnError::Cluster(e.to_string()))?;
        let hellos: Vec<String> = Python::attach(|py| {
            self.driver
                .call_method1(py, "start", (specs,))
                .and_then(|r| r.extract(py))
        })
        .map_err(|e| driver_error("start", e))?;
        hellos
            .iter()
            .map(|h| {
                serde_json::from_str(h)
                    .map_err(|e| LearnError::Cluster(format!("a worker's handshake: {e}")))
            })
            .collect()
    }

    fn collect(&mut self, broadcast: &[u8]) -> LearnResult<Vec<WorkerReply>> {
        Python::attach(|py| -> PyResult<Vec<WorkerReply>> {
            let replies =
                self.driver
                    .call_method1(py, "collect", (PyBytes::new(py, broadcast),))?;
            let replies = replies.bind(py).cast::<PyList>()?.clone();
            let mut out = Vec::with_capacity(replies.len());
            for reply in replies.iter() {
                if let Ok(bytes) = reply.cast::<PyBytes>() {
                    out.push(WorkerReply::Report(bytes.as_bytes().to_vec()));
                } else {
                    let pair = reply.cast::<PyTuple>()?;
                    out.push(WorkerReply::Failed {
                        worker: pair.get_item(0)?.extract()?,
                        reason: pair.get_item(1)?.extract()?,
                    });
                }
            }
            Ok(out)
        })
        .map_err(|e| driver_error("collect", e))
    }

    fn run_state(&mut self) -> LearnResult<Vec<u8>> {
        Python::attach(|py| -> PyResult<Vec<u8>> {
            let state = self.driver.call_method0(py, "run_state")?;
            Ok(state.bind(py).cast::<PyBytes>()?.as_bytes().to_vec())
        })
        .map_err(|e| driver_error("run_state", e))
    }
}

/// `inhand train`'s options, parsed as the CLI parses them.
#[derive(Parser)]
#[command(name = "python -m inhand.train", no_binary_name = true)]
struct TrainCommand {
    #[command(flatten)]
    args: TrainArgs,
}

/// `inhand distill`'s options, parsed as the CLI parses them.
#[derive(Parser)]
#[command(name = "python -m inhand.distill", no_binary_name = true)]
struct DistillCommand {
    #[command(flatten)]
    args: DistillArgs,
}

/// Runs `run` (a CLI command on a cluster) with the GIL released and Rust's log on stderr.
fn on_cluster(
    py: Python<'_>,
    what: &str,
    driver: Py<PyAny>,
    workers: usize,
    envs_per_worker: usize,
    run: impl FnOnce(ClusterLaunch) -> anyhow::Result<()> + Send,
) -> PyResult<()> {
    let _ = env_logger::Builder::from_env(
        env_logger::Env::default().default_filter_or("info,mujoco=warn"),
    )
    .try_init();
    guard(what, || {
        let launch = ClusterLaunch {
            workers,
            envs_per_worker,
            transport: Box::new(PyTransport { driver }),
        };
        py.detach(|| run(launch)).map_err(runtime_error)
    })
}

/// Runs `inhand train ARGV` with its rollouts collected by `workers` workers of
/// `envs_per_worker` environments each, reached through `driver` (an object with `start`,
/// `collect` and `run_state`, see `inhand/cluster.py`). Returns when the run ends; its run
/// directory is the one `inhand train` writes.
#[pyfunction]
pub fn train_cluster(
    py: Python<'_>,
    argv: Vec<String>,
    driver: Py<PyAny>,
    workers: usize,
    envs_per_worker: usize,
) -> PyResult<()> {
    let command =
        TrainCommand::try_parse_from(&argv).map_err(|e| value_error(anyhow::anyhow!("{e}")))?;
    on_cluster(
        py,
        "train_cluster",
        driver,
        workers,
        envs_per_worker,
        |launch| train_with(command.args, Some(launch)),
    )
}

/// [`train_cluster`] for `inhand distill ARGV`: a DAgger student (reduced state; every node
/// loads the teacher from the `--teacher` path).
#[pyfunction]
pub fn distill_cluster(
    py: Python<'_>,
    argv: Vec<String>,
    driver: Py<PyAny>,
    workers: usize,
    envs_per_worker: usize,
) -> PyResult<()> {
    let command =
        DistillCommand::try_parse_from(&argv).map_err(|e| value_error(anyhow::anyhow!("{e}")))?;
    on_cluster(
        py,
        "distill_cluster",
        driver,
        workers,
        envs_per_worker,
        |launch| distill_with(command.args, Some(launch)),
    )
}
