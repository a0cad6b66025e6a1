//! Process settings for training: the thread count shared by candle's matrix products and our
//! kernels, the allocator's retention of freed memory, and the flush of subnormal floats
//! during updates ([`FlushSubnormals`]).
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

use std::sync::{Mutex, Once, PoisonError};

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

/// MXCSR's flush-to-zero (FTZ) and denormals-are-zero (DAZ) bits.
#[cfg(target_arch = "x86_64")]
const FTZ_DAZ: u32 = 0x8040;

/// Sets or clears the flush on the calling thread; returns whether it was set before.
#[cfg(target_arch = "x86_64")]
#[allow(deprecated)] // std's replacement is inline assembly; these intrinsics are exact.
fn set_flush_subnormals(on: bool) -> bool {
    use std::arch::x86_64::{_mm_getcsr, _mm_setcsr};
    // SAFETY: only the FTZ and DAZ bits change; every other control bit is written back as read.
    unsafe {
        let csr = _mm_getcsr();
        _mm_setcsr(if on { csr | FTZ_DAZ } else { csr & !FTZ_DAZ });
        csr & FTZ_DAZ == FTZ_DAZ
    }
}

#[cfg(not(target_arch = "x86_64"))]
fn set_flush_subnormals(_on: bool) -> bool {
    false
}

/// While alive, subnormal floats read or produced on this thread and on every thread of
/// rayon's global pool are taken as zero.
///
/// Gradients deep in a network shrink to subnormal magnitudes (below 1.2·10⁻³⁸) as it trains,
/// and x86 cores compute with subnormal operands through a microcode assist that costs about a
/// hundred times a normal multiply-add: the vision student's update slowed from 2.5 s to 19 s
/// within its first five updates (one thread, 5 mm voxels), and stays at 2.3–3.2 s with the
/// flush, at the same KL to four digits. Flushing changes only values far below anything Adam
/// resolves (its ε is 10⁻⁸) and is itself deterministic. The learners hold it for their updates
/// only, so acting and the physics compute exactly as without it.
pub struct FlushSubnormals {
    /// Whether this thread flushed before the guard (nested guards restore it).
    was_set: bool,
}

/// Guards alive in the process: the pool's flags are set by the first and cleared by the last,
/// so concurrent guards (tests, several learners) never switch each other off.
static FLUSH_GUARDS: Mutex<usize> = Mutex::new(0);

impl FlushSubnormals {
    /// Sets the flush on this thread and on rayon's pool; for the thread that drives a
    /// learner, not for rayon tasks (the broadcast runs while the guard count is locked).
    pub fn enter() -> Self {
        let mut guards = FLUSH_GUARDS.lock().unwrap_or_else(PoisonError::into_inner);
        if *guards == 0 {
            rayon::broadcast(|_| set_flush_subnormals(true));
        }
        *guards += 1;
        Self {
            was_set: set_flush_subnormals(true),
        }
    }
}

impl Drop for FlushSubnormals {
    fn drop(&mut self) {
        let mut guards = FLUSH_GUARDS.lock().unwrap_or_else(PoisonError::into_inner);
        *guards -= 1;
        if *guards == 0 {
            rayon::broadcast(|_| set_flush_subnormals(false));
        }
        set_flush_subnormals(self.was_set);
    }
}

#[cfg(test)]
mod tests {
    use std::hint::black_box;

    use super::FlushSubnormals;

    fn subnormal_product() -> f32 {
        black_box(f32::MIN_POSITIVE / 4.0) * black_box(1.5)
    }

    /// Other tests' guards may hold the pool's flags at any time, so only this thread is
    /// checked outside the guard; inside it, the pool cannot be cleared by anyone else.
    #[test]
    fn subnormals_flush_inside_the_guard_only() {
        let expected = f32::MIN_POSITIVE / 4.0 * 1.5;
        assert!(expected > 0.0);
        assert_eq!(subnormal_product(), expected);
        {
            let _flush = FlushSubnormals::enter();
            let mut inside = rayon::broadcast(|_| subnormal_product());
            inside.push(subnormal_product());
            drop(FlushSubnormals::enter());
            inside.push(subnormal_product());
            if cfg!(target_arch = "x86_64") {
                assert!(inside.iter().all(|&x| x == 0.0), "{inside:?}");
            }
        }
        assert_eq!(subnormal_product(), expected);
    }
}
