//! Errors of the learners.

use thiserror::Error;

/// Errors of training, evaluation and checkpoints.
#[derive(Debug, Error)]
pub enum LearnError {
    /// A tensor operation failed.
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
    /// The environment failed.
    #[error(transparent)]
    Env(#[from] inhand_core::env::EnvError),
    /// A file could not be read or written.
    #[error("I/O error on {path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A configuration value is out of its domain.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// A checkpoint cannot be read, written or used.
    #[error("checkpoint {path}: {reason}")]
    Checkpoint {
        /// The checkpoint directory or file.
        path: std::path::PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// A run directory cannot be created or used.
    #[error("run directory {path}: {reason}")]
    RunDir {
        /// The directory.
        path: std::path::PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// The environment's sizes or spaces do not fit the network or config.
    #[error("the environment does not match the network: {0}")]
    Mismatch(String),
    /// A loss or parameter became NaN or infinite.
    #[error("training diverged: {0}")]
    NonFinite(String),
    /// A stop request ([`inhand_core::stop`]: SIGTERM, SIGINT) abandoned work in progress.
    #[error("stopped on request (a signal) before {what} finished")]
    Stopped {
        /// What was abandoned.
        what: &'static str,
    },
    /// A cluster's worker, message or transport failed ([`crate::cluster`]).
    #[error("cluster: {0}")]
    Cluster(String),
    /// Sparse3D-IMPALA-Net could not be built or run.
    #[error(transparent)]
    Vision(#[from] inhand_nn::nets::sparse_impala::SparseImpalaError),
}

impl LearnError {
    pub(crate) fn io(path: impl Into<std::path::PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}

/// `Result` with a [`LearnError`].
pub type Result<T> = std::result::Result<T, LearnError>;
