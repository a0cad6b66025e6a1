//! Typed errors shared by every backend.

use thiserror::Error;

/// A scene that cannot be simulated as described.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SceneError {
    /// Two items of one kind share a name.
    #[error("duplicate {kind} name `{name}`")]
    DuplicateName {
        /// Item kind (`"body"`, `"joint"`, `"geom"` …).
        kind: &'static str,
        /// The repeated name.
        name: String,
    },
    /// A body's parent index does not come before it in `Scene::bodies`.
    #[error("body `{body}` names parent index {parent}, which does not come before it")]
    BadParent {
        /// The body's name.
        body: String,
        /// The parent index it gives.
        parent: usize,
    },
    /// An item names another that does not exist (an actuator's joint, a coupling's leader).
    #[error("{kind} `{name}` refers to unknown {target_kind} `{target}`")]
    UnknownReference {
        /// Kind of the referring item.
        kind: &'static str,
        /// Name of the referring item.
        name: String,
        /// Kind of the item referred to.
        target_kind: &'static str,
        /// The unknown name.
        target: String,
    },
    /// A value is out of its domain (negative mass, zero axis, non-finite number …).
    #[error("{what} of `{name}` is invalid: {reason}")]
    InvalidValue {
        /// Which value.
        what: &'static str,
        /// Name of the item holding it.
        name: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The backend cannot express part of the scene.
    #[error("backend `{backend}` cannot build this scene: {reason}")]
    Unsupported {
        /// Backend name.
        backend: &'static str,
        /// What it cannot express.
        reason: String,
    },
}

/// An error while running a simulator.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SimError {
    /// The scene failed validation or compilation.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// A vector has the wrong length for the layout.
    #[error("expected {expected} values for {what}, got {got}")]
    WrongLength {
        /// Which vector.
        what: &'static str,
        /// Length the layout requires.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A value is NaN or infinite.
    #[error("{what}[{index}] (`{name}`) is not finite: {value}")]
    NotFinite {
        /// Which vector.
        what: &'static str,
        /// Index of the value in it.
        index: usize,
        /// Name of the item at that index.
        name: String,
        /// The value.
        value: f64,
    },
    /// A value lies outside its allowed range.
    #[error("{what}[{index}] (`{name}`) = {value} is outside [{min}, {max}]")]
    OutOfRange {
        /// Which vector.
        what: &'static str,
        /// Index of the value in it.
        index: usize,
        /// Name of the item at that index.
        name: String,
        /// The value.
        value: f64,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// No item of this kind has this name.
    #[error("unknown {kind} `{name}`")]
    UnknownName {
        /// Item kind.
        kind: &'static str,
        /// The name looked up.
        name: String,
    },
    /// The physics diverged (NaN state, engine warning such as MuJoCo's automatic reset).
    /// The simulator state is undefined until `set_state` is called.
    #[error("simulation became unstable at t = {time_s:.4} s: {reason}")]
    Unstable {
        /// Simulated time when the failing step began, s.
        time_s: f64,
        /// What was detected.
        reason: String,
    },
    /// The engine itself failed.
    #[error("backend `{backend}` failed: {reason}")]
    Backend {
        /// Backend name.
        backend: &'static str,
        /// The engine's message.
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
