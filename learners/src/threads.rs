//! Thread count shared by candle's matrix products and our kernels.
//!
//! candle asks for its thread count on every CPU matmul and binary op and, unless
//! `RAYON_NUM_THREADS` is set, answers by parsing `/proc/cpuinfo` each time — measured at more
//! than half the time of a small recurrent PPO update. Pinning the variable once removes that.

use std::sync::Once;

/// Sets `RAYON_NUM_THREADS` (when unset) to `threads`, or to rayon's pool size when 0.
/// Called by the learners' constructors; idempotent.
pub fn configure(threads: usize) {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        if std::env::var_os("RAYON_NUM_THREADS").is_none() {
            let n = if threads > 0 {
                threads
            } else {
                rayon::current_num_threads()
            };
            // Rust's environment accessors take a lock, and candle reads the variable through
            // `std::env::var`, so this write does not race with its reads.
            std::env::set_var("RAYON_NUM_THREADS", n.to_string());
        }
    });
}
