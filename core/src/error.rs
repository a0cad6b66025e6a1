//! Typed errors shared by every backend.

use thiserror::Error;

/// A scene that cannot be simulated as described.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SceneError {
    #[error("duplicate {kind} name `{name}`")]
    DuplicateName { kind: &'static str, name: String },
    #[error("body `{body}` names parent index {parent}, which does not come before it")]
    BadParent { body: String, parent: usize },
    #[error("{kind} `{name}` refers to unknown {target_kind} `{target}`")]
    UnknownReference {
        kind: &'static str,
        name: String,
        target_kind: &'static str,
        target: String,
    },
    #[error("{what} of `{name}` is invalid: {reason}")]
    InvalidValue {
        what: &'static str,
        name: String,
        reason: String,
    },
    #[error("backend `{backend}` cannot build this scene: {reason}")]
    Unsupported {
        backend: &'static str,
        reason: String,
    },
}

/// An error while running a simulator.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SimError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error("expected {expected} values for {what}, got {got}")]
    WrongLength {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("{what}[{index}] (`{name}`) is not finite: {value}")]
    NotFinite {
        what: &'static str,
        index: usize,
        name: String,
        value: f64,
    },
    #[error("{what}[{index}] (`{name}`) = {value} is outside [{min}, {max}]")]
    OutOfRange {
        what: &'static str,
        index: usize,
        name: String,
        value: f64,
        min: f64,
        max: f64,
    },
    #[error("unknown {kind} `{name}`")]
    UnknownName { kind: &'static str, name: String },
    /// The physics diverged (NaN state, engine warning such as MuJoCo's automatic reset).
    /// The simulator state is undefined until `set_state` is called.
    #[error("simulation became unstable at t = {time_s:.4} s: {reason}")]
    Unstable { time_s: f64, reason: String },
    #[error("backend `{backend}` failed: {reason}")]
    Backend {
        backend: &'static str,
        reason: String,
    },
}

impl SimError {
    /// `Ok` when `got == expected`, else [`SimError::WrongLength`] naming `what`.
    pub fn check_length(what: &'static str, expected: usize, got: usize) -> Result<(), SimError> {
        if expected == got {
            Ok(())
        } else {
            Err(SimError::WrongLength {
                what,
                expected,
                got,
            })
        }
    }
}
