//! Routes MuJoCo's messages to the `log` crate, so that MuJoCo never writes `MUJOCO_LOG.TXT`
//! into the working directory and warnings reach the application's logger.

use std::sync::Once;

static ROUTING: Once = Once::new();

/// Installs mujoco-rs's MuJoCo → `log` hook, once per process. Every [`crate::MujocoSimulator`]
/// calls this before touching MuJoCo; call it yourself only if you use mujoco-rs directly
/// before building a simulator. An application that wants structured messages can afterwards
/// replace the routing with `mujoco_rs::prelude::set_log_handler` (same hook, no file either).
pub fn install_log_routing() {
    ROUTING.call_once(|| {
        // SAFETY: `install_logging_hook` requires that no other thread uses MuJoCo while it
        // runs. In this crate every use of MuJoCo starts with a model, and every model is built
        // by `MujocoSimulator::new`, which calls this function first; `Once::call_once` blocks
        // every other caller until the hook is installed, so no thread of ours can be inside
        // MuJoCo meanwhile. (A program using mujoco-rs directly on another thread before its
        // first simulator must call this function first, as documented above.)
        unsafe { mujoco_rs::prelude::install_logging_hook() };
    });
}
