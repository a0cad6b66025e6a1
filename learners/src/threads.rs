//! Process settings for training: the thread count shared by candle's matrix products and our
//! kernels, and the allocator's retention of freed memory.
//!
//! candle asks for its thread count on every CPU matmul and binary op and, unless
//! `RAYON_NUM_THREADS` is set, answers by parsing `/proc/cpuinfo` each time — measured at more
//! than half the time of a small recurrent PPO update. Pinning the variable once removes that.
//!
//! A PPO minibatch allocates and frees some 60 MB of activations and gradients. glibc's malloc
//! hands blocks that large back to the kernel when they are freed (mmap threshold, heap
//! trimming), so every minibatch page-faulted its memory in again: a third of the update's wall
//! time. Keeping freed memory in the heap removes that; the process then holds on to its peak
//! working set, which for training is what it needs again at the next minibatch anyway.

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
        keep_freed_memory();
    });
}

/// Tells glibc to serve large blocks from the heap and never trim it (see the module docs).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn keep_freed_memory() {
    const MMAP_THRESHOLD_BYTES: libc::c_int = 1 << 30;
    const TRIM_THRESHOLD_BYTES: libc::c_int = libc::c_int::MAX;
    // SAFETY: mallopt only changes allocator parameters; it is safe to call at any time.
    let ok = unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES) == 1
            && libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES) == 1
    };
    if !ok {
        log::warn!("mallopt refused the allocator settings; updates may page-fault");
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn keep_freed_memory() {}
