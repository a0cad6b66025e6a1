//! Errors of the learners.

use thiserror::Error;

#[derive(Debug, Error)]
pub enum LearnError {
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
    #[error(transparent)]
    Env(#[from] inhand_core::env::EnvError),
    #[error("I/O error on {path}: {source}")]
    Io {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("invalid configuration: {0}")]
    Config(String),
    #[error("checkpoint {path}: {reason}")]
    Checkpoint {
        path: std::path::PathBuf,
        reason: String,
    },
    #[error("run directory {path}: {reason}")]
    RunDir {
        path: std::path::PathBuf,
        reason: String,
    },
    #[error("the environment does not match the network: {0}")]
    Mismatch(String),
    #[error("training diverged: {0}")]
    NonFinite(String),
    #[error(transparent)]
    Vision(#[from] crate::nets::sparse_impala::SparseImpalaError),
}

impl LearnError {
    pub(crate) fn io(path: impl Into<std::path::PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}

pub type Result<T> = std::result::Result<T, LearnError>;
