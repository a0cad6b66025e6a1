//! `inhand._native`: the Rust half of the `inhand` Python package.
//!
//! Thin bindings over the facade: environments are built by [`inhand::envs`] (the CLI's own
//! path), policies are the learners' [`inhand_learners::agent::Agent`] loaded from a
//! checkpoint. Everything the Python side sees is a contiguous `float32`/`bool`/`int64` numpy
//! array or a plain value; Gymnasium's conventions (spaces, infos, autoreset) are assembled in
//! `inhand/vector.py`.
//!
//! Errors: bad arguments raise `ValueError` naming the bad value; failures while stepping raise
//! `RuntimeError`. No Rust panic crosses into Python: every entry point runs under
//! [`guard`], which turns a panic into a `RuntimeError`.

use std::panic::{catch_unwind, AssertUnwindSafe};

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

mod bank;
mod bench;
mod clouds;
mod cluster;
mod env;
mod env_build;
mod policy;
mod rollout;
mod scene;

/// Runs `f`, turning a panic into an `Err` with the panic's message (the caller converts it to
/// a Python `RuntimeError`).
pub(crate) fn guard<T>(what: &str, f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(result) => result,
        Err(payload) => {
            let message = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic payload".into());
            Err(PyRuntimeError::new_err(format!(
                "internal error in {what} (a Rust panic, caught): {message}"
            )))
        }
    }
}

/// A `ValueError` with the whole cause chain of an error (`outer: inner: …`).
pub(crate) fn value_error(e: impl Into<anyhow::Error>) -> PyErr {
    PyValueError::new_err(format!("{:#}", e.into()))
}

/// A `RuntimeError` with the whole cause chain of an error.
pub(crate) fn runtime_error(e: impl Into<anyhow::Error>) -> PyErr {
    PyRuntimeError::new_err(format!("{:#}", e.into()))
}

/// Names of the physics backends compiled into this module, default first.
#[pyfunction]
fn compiled_backends() -> Vec<&'static str> {
    inhand::backends::compiled_backends()
}

/// Test hook: panics inside Rust with `message`, to check that the panic reaches Python as a
/// `RuntimeError` (what every entry point's [`guard`] does) instead of aborting.
#[pyfunction]
fn _panic_for_tests(message: &str) -> PyResult<()> {
    guard("_panic_for_tests", || panic!("{message}"))
}

/// The Python module `inhand._native`.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("KNOWN_BACKENDS", inhand::backends::KNOWN_BACKENDS.to_vec())?;
    m.add("TASKS", inhand::envs::TASKS.to_vec())?;
    m.add_function(wrap_pyfunction!(compiled_backends, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_tests, m)?)?;
    m.add_class::<env::HandEnv>()?;
    m.add_class::<policy::Policy>()?;
    m.add_function(wrap_pyfunction!(rollout::rust_rollout, m)?)?;
    m.add_function(wrap_pyfunction!(bank::seed_state_bank, m)?)?;
    m.add_function(wrap_pyfunction!(bench::bench_rust_env, m)?)?;
    m.add_function(wrap_pyfunction!(scene::export_scene, m)?)?;
    m.add_function(wrap_pyfunction!(scene::compare_engines, m)?)?;
    m.add_function(wrap_pyfunction!(policy::write_untrained_checkpoint, m)?)?;
    m.add_class::<cluster::ClusterWorker>()?;
    m.add_function(wrap_pyfunction!(cluster::train_cluster, m)?)?;
    m.add_function(wrap_pyfunction!(cluster::distill_cluster, m)?)?;
    m.add_function(wrap_pyfunction!(cluster::worker_seed, m)?)?;
    m.add_function(wrap_pyfunction!(cluster::request_stop, m)?)?;
    Ok(())
}
