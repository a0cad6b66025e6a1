//! The compiled-in physics backends, selected at run time by name.
//!
//! This is the only place in the facade that names an engine: everything downstream receives a
//! [`SimulatorFactory`].

#[cfg(any(feature = "rapier", feature = "mujoco"))]
use std::sync::Arc;

#[cfg(any(feature = "rapier", feature = "mujoco"))]
use inhand_core::{Scene, Simulator};

/// Builds a simulator for a scene (defined once in core, used by tasks and the CLI).
pub use inhand_core::simulator::SimulatorFactory;

/// Names of the backends compiled into this binary, default first.
pub fn compiled_backends() -> Vec<&'static str> {
    KNOWN_BACKENDS
        .iter()
        .copied()
        .filter(|&name| {
            (name == "rapier" && cfg!(feature = "rapier"))
                || (name == "mujoco" && cfg!(feature = "mujoco"))
        })
        .collect()
}

/// The backend a command uses when none is named: the first compiled in (Rapier in the default
/// build, MuJoCo in a MuJoCo-only one).
pub fn default_backend() -> &'static str {
    compiled_backends().first().copied().unwrap_or("rapier")
}

/// One line naming the engine build behind each compiled backend, for benchmark and comparison
/// reports: e.g. `rapier: rapier3d 0.36.1 (published); mujoco: MuJoCo 3.17.0`.
pub fn backend_builds() -> String {
    let mut builds: Vec<String> = Vec::new();
    #[cfg(feature = "rapier")]
    builds.push(format!("rapier: {}", inhand_rapier::RAPIER_BUILD));
    #[cfg(feature = "mujoco")]
    builds.push("mujoco: MuJoCo 3.17.0 (mujoco-rs 7.0.0)".to_string());
    if builds.is_empty() {
        return "no backend compiled in".to_string();
    }
    builds.join("; ")
}

/// Every backend name inhand knows, compiled in or not.
pub const KNOWN_BACKENDS: [&str; 2] = ["rapier", "mujoco"];

/// Errors choosing a backend.
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    /// A backend inhand knows, left out of this build by its cargo features.
    #[error("backend `{name}` was not compiled into this binary (rebuild with `--features {name}`); compiled: {compiled:?}")]
    NotCompiled {
        /// The backend asked for.
        name: String,
        /// The backends this binary has.
        compiled: Vec<&'static str>,
    },
    /// A name that is no backend.
    #[error("unknown backend `{name}`; known backends: {known:?}")]
    Unknown {
        /// The name asked for.
        name: String,
        /// Every backend inhand knows ([`KNOWN_BACKENDS`]).
        known: [&'static str; 2],
    },
}

/// Checks that `name` is a backend inhand knows ([`KNOWN_BACKENDS`]), compiled in or not: a
/// task without physics ignores the backend but must not accept a misspelt one.
pub fn check_known(name: &str) -> Result<(), BackendError> {
    if KNOWN_BACKENDS.contains(&name) {
        Ok(())
    } else {
        Err(BackendError::Unknown {
            name: name.to_string(),
            known: KNOWN_BACKENDS,
        })
    }
}

/// The factory of a backend by name.
pub fn factory(name: &str) -> Result<SimulatorFactory, BackendError> {
    match name {
        #[cfg(feature = "rapier")]
        "rapier" => Ok(Arc::new(|scene: &Scene| {
            Ok(Box::new(inhand_rapier::RapierSimulator::new(scene)?) as Box<dyn Simulator>)
        })),
        #[cfg(feature = "mujoco")]
        "mujoco" => Ok(Arc::new(|scene: &Scene| {
            Ok(Box::new(inhand_mujoco::MujocoSimulator::new(scene)?) as Box<dyn Simulator>)
        })),
        other if KNOWN_BACKENDS.contains(&other) => Err(BackendError::NotCompiled {
            name: other.to_string(),
            compiled: compiled_backends(),
        }),
        other => Err(BackendError::Unknown {
            name: other.to_string(),
            known: KNOWN_BACKENDS,
        }),
    }
}
