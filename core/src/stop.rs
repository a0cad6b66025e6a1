//! A process-wide stop request: set from a signal handler (SIGTERM, SIGINT) by the CLI and
//! read by long loops at their safe points — training between updates
//! (`inhand_learners::runner::run`), evaluation between steps. Setting an atomic flag is all
//! a signal handler may safely do.

use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);

/// Asks running loops to stop at their next safe point (async-signal-safe).
pub fn request_stop() {
    STOP.store(true, Ordering::SeqCst);
}

/// Whether a stop was requested.
pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}
