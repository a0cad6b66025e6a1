//! `inhand._native.bench_rust_env`: the Rust side of `python/benches/bench_env.py`, measured in
//! the same process as the Python side, exactly as `inhand bench-env` measures it
//! ([`inhand_tasks::throughput::measure_throughput`]: the paper preset, the cube, sinusoidal
//! actions, best of 3 timed blocks after a seeded reset and warm-up).

use inhand_tasks::throughput::measure_throughput;
use inhand_tasks::{TaskConfig, TaskKind};
use pyo3::prelude::*;

use crate::{guard, value_error};

/// Env steps per second of `num_envs` instances of `task@cube` on `backend` with
/// `num_threads` workers, stepped from Rust. `down-air` needs a state bank and is refused.
#[pyfunction]
#[pyo3(signature = (task = "up", backend = "rapier", num_envs = 8, num_threads = 1, steps = 200, warmup = 20))]
pub fn bench_rust_env(
    py: Python<'_>,
    task: &str,
    backend: &str,
    num_envs: usize,
    num_threads: usize,
    steps: usize,
    warmup: usize,
) -> PyResult<f64> {
    guard("bench_rust_env", || {
        let kind: TaskKind = task.parse().map_err(value_error)?;
        if kind == TaskKind::DownAir {
            return Err(value_error(anyhow::anyhow!(
                "bench_rust_env: `down-air` needs a state bank; use `inhand bench-env --task down-air`"
            )));
        }
        if num_envs == 0 || num_envs > crate::env_build::MAX_NUM_ENVS || steps == 0 {
            return Err(value_error(anyhow::anyhow!(
                "num_envs = {num_envs} and steps = {steps} must be ≥ 1 (num_envs ≤ {})",
                crate::env_build::MAX_NUM_ENVS
            )));
        }
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        if num_threads == 0 || num_threads > 4 * cores {
            return Err(value_error(anyhow::anyhow!(
                "num_threads = {num_threads} must lie in [1, {}]",
                4 * cores
            )));
        }
        let factory = inhand::backends::factory(backend).map_err(value_error)?;
        py.detach(|| -> anyhow::Result<f64> {
            let (_, source, _) = inhand::envs::parse_hand_task(&format!("{task}@cube"))?;
            let report = measure_throughput(
                &TaskConfig::new(kind),
                factory,
                &source.specs()?,
                None,
                num_envs,
                num_threads,
                steps,
                warmup,
            )?;
            Ok(report.env_steps_per_s)
        })
        .map_err(value_error)
    })
}
