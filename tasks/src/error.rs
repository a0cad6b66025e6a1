//! Typed errors of the task crate.

use std::path::PathBuf;

use inhand_core::env::EnvError;
use inhand_core::{SceneError, SimError};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum TaskError {
    #[error("unknown task `{name}`; known tasks: {known:?}")]
    UnknownTask {
        name: String,
        known: Vec<&'static str>,
    },
    #[error("invalid task configuration `{field}`: {reason}")]
    InvalidConfig { field: &'static str, reason: String },
    #[error("a task environment needs at least one {what}")]
    Empty { what: &'static str },
    #[error("the scene has no {what} `{name}` that the task needs")]
    MissingInScene { what: &'static str, name: String },
    #[error("the state bank has no initial states for object `{object}` (seed it with `inhand bank seed` or a lifting policy)")]
    EmptyBank { object: String },
    #[error("state bank entry for `{object}` does not fit the scene: {reason}")]
    BankMismatch { object: String, reason: String },
    #[error("state bank file {path}: {reason}")]
    BankFile { path: PathBuf, reason: String },
    #[error("could not build the worker thread pool: {0}")]
    ThreadPool(String),
    #[error("{what} has {got} values, expected {expected}")]
    WrongLength {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("instance {instance} could not be reset after {attempts} attempts: {source}")]
    ResetFailed {
        instance: usize,
        attempts: usize,
        source: SimError,
    },
    #[error("I/O error on {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Scene(#[from] SceneError),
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
