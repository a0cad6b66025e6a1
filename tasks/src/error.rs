//! Typed errors of the task crate.

use std::path::PathBuf;

use inhand_core::env::EnvError;
use inhand_core::{SceneError, SimError};
use thiserror::Error;

/// Errors of task construction and stepping.
#[derive(Debug, Error)]
pub enum TaskError {
    /// A stop was requested ([`inhand_core::stop`], e.g. by SIGTERM): the work in progress
    /// was abandoned.
    #[error("stopped on request (a signal) before {what} finished")]
    Stopped {
        /// What was abandoned.
        what: &'static str,
    },
    /// No task has this name.
    #[error("unknown task `{name}`; known tasks: {known:?}")]
    UnknownTask {
        /// The name given.
        name: String,
        /// The task names.
        known: Vec<&'static str>,
    },
    /// A configuration value is out of its domain.
    #[error("invalid task configuration `{field}`: {reason}")]
    InvalidConfig {
        /// The dotted config key.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// Something the environment needs none of was given (objects, instances …).
    #[error("a task environment needs at least one {what}")]
    Empty {
        /// What is missing.
        what: &'static str,
    },
    /// The scene lacks a body or site the task needs.
    #[error("the scene has no {what} `{name}` that the task needs")]
    MissingInScene {
        /// Kind of the item (`"body"`, `"site"` …).
        what: &'static str,
        /// Its expected name.
        name: String,
    },
    /// The state bank has no states for an object of the task.
    #[error("the state bank has no initial states for object `{object}` (seed it with `inhand bank seed` or a lifting policy)")]
    EmptyBank {
        /// The object's label.
        object: String,
    },
    /// A bank state does not fit the scene (joint count, names, ranges).
    #[error("state bank entry for `{object}` does not fit the scene: {reason}")]
    BankMismatch {
        /// The object's label.
        object: String,
        /// What does not fit.
        reason: String,
    },
    /// A state bank file cannot be read or parsed.
    #[error("state bank file {path}: {reason}")]
    BankFile {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// The cameras of the `points` space cannot be set up for the task's objects.
    #[error("the `points` space's cameras: {0}")]
    Cameras(String),
    /// The rayon worker pool could not be built.
    #[error("could not build the worker thread pool: {0}")]
    ThreadPool(String),
    /// A buffer has the wrong length.
    #[error("{what} has {got} values, expected {expected}")]
    WrongLength {
        /// Which buffer.
        what: &'static str,
        /// Length required.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// An instance kept failing to reset (the simulator rejected every attempt).
    #[error("instance {instance} could not be reset after {attempts} attempts: {source}")]
    ResetFailed {
        /// The instance index.
        instance: usize,
        /// Attempts made.
        attempts: usize,
        /// The last attempt's error.
        source: SimError,
    },
    /// A file could not be read or written.
    #[error("I/O error on {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The task scene is invalid.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// A simulator call failed.
    #[error(transparent)]
    Sim(#[from] SimError),
}

impl From<TaskError> for EnvError {
    fn from(e: TaskError) -> Self {
        match e {
            TaskError::Sim(s) => EnvError::Sim(s),
            TaskError::WrongLength { got, expected, .. } => {
                EnvError::Setup(format!("buffer has {got} values, expected {expected}"))
            }
            other => EnvError::Setup(other.to_string()),
        }
    }
}
