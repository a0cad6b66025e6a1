//! Graceful stops of `train`, `distill` and `eval` on SIGTERM and SIGINT (what `timeout`, a
//! scheduler's pre-emption and Ctrl-C send).
//!
//! The first signal asks the run to stop ([`inhand_core::stop`]): training finishes the
//! update in progress, writes its final checkpoint, metrics and curve, releases the run
//! directory's lock and the process exits with [`STOPPED_EXIT_CODE`]; `eval` abandons the
//! threshold in progress (the files of the thresholds before it are written). A second signal exits at once with the
//! usual 128 + signal number (130 for SIGINT, 143 for SIGTERM), as without a handler.

/// Exit status of a command stopped by a signal after saving what it had (`EX_TEMPFAIL`:
/// "try again later", e.g. with `--resume`).
pub const STOPPED_EXIT_CODE: i32 = 75;

#[cfg(target_os = "linux")]
mod imp {
    use std::sync::atomic::{AtomicUsize, Ordering};

    static SIGNALS: AtomicUsize = AtomicUsize::new(0);

    extern "C" fn on_signal(signal: libc::c_int) {
        if SIGNALS.fetch_add(1, Ordering::SeqCst) > 0 {
            // SAFETY: `_exit` is async-signal-safe.
            unsafe { libc::_exit(128 + signal) }
        }
        inhand_core::stop::request_stop();
        let note = b"\ninhand: stopping after the current step and saving (a second signal exits at once)\n";
        // SAFETY: `write` is async-signal-safe; the buffer is a static byte string.
        unsafe {
            libc::write(2, note.as_ptr().cast(), note.len());
        }
    }

    pub fn install() {
        let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
        // SAFETY: the handler only touches atomics and async-signal-safe calls.
        unsafe {
            libc::signal(libc::SIGTERM, handler);
            libc::signal(libc::SIGINT, handler);
        }
    }
}

#[cfg(not(target_os = "linux"))]
mod imp {
    pub fn install() {}
}

/// Installs the handlers (Linux; elsewhere the default actions stay).
pub fn install() {
    imp::install();
}

/// Whether a signal asked the command to stop.
pub fn stopped() -> bool {
    inhand_core::stop::stop_requested()
}
