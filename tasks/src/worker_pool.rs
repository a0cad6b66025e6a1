//! The env's fork-join pool: one control step fans the instances out over a few long-lived
//! workers and joins them again, hundreds of times per second.
//!
//! Why not rayon's pool: `install` from the training loop hands each step to a pool thread and
//! parks the caller, and an idle rayon worker sleeps after about 32 polling rounds (tens of µs).
//! The next step then waits for a futex wake-up of an idle core, which on a virtual machine
//! costs a VM exit; measured on the 2-core CI machine at 16 envs that was about 10 % of every
//! step (1 → 2 threads 1.62–1.75×). Here the caller works on the items itself, the workers
//! poll for the next step (yielding the core on every round, so a runnable thread on it still
//! gets its turn) for [`WorkerPool::DEFAULT_POLL`] before they park, and items are claimed one
//! at a time from a shared counter so uneven instances balance out.

use std::cell::UnsafeCell;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::error::TaskError;

/// A job as the workers see it: its lifetime is erased, see the safety argument in
/// [`WorkerPool::for_each_index`].
type JobRef = *const (dyn Fn(usize) + Sync + 'static);

struct Shared {
    /// Bumped once per job; a worker runs a job when it sees a generation it has not run.
    generation: AtomicU64,
    /// The current job and its item count. Written by the caller only while every worker is
    /// between jobs (all acknowledged the previous one), read by workers after they see the
    /// new generation.
    job: UnsafeCell<Option<(JobRef, usize)>>,
    /// Next unclaimed item of the current job.
    next_item: AtomicUsize,
    /// Workers done with the current job.
    acks: AtomicUsize,
    /// Workers parked on `wake`.
    sleepers: AtomicUsize,
    lock: Mutex<()>,
    wake: Condvar,
    shutdown: AtomicBool,
    /// A worker's item panicked during the current job.
    worker_panicked: AtomicBool,
    poll: Duration,
}

// SAFETY: `job` is the only non-Sync field. The caller writes it only while no worker reads it
// (before the Release bump of `generation`, after every worker's Release `acks`), and workers
// read it only after an Acquire load that saw the bump, so the accesses never overlap. The
// closure it points to is `Sync`.
unsafe impl Sync for Shared {}
unsafe impl Send for Shared {}

impl Shared {
    /// Claims and runs items of the current job until none is left.
    fn run_items(&self, job: &(dyn Fn(usize) + Sync), len: usize) {
        loop {
            let item = self.next_item.fetch_add(1, Ordering::Relaxed);
            if item >= len {
                return;
            }
            job(item);
        }
    }
}

/// A fixed set of worker threads plus the calling thread (`threads − 1` spawned).
pub struct WorkerPool {
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
}

impl WorkerPool {
    /// How long an idle worker polls for the next job before it parks: longer than the gap
    /// between two control steps of a training loop (observation → policy → action), short
    /// enough that a worker does not hold a core through a learner update.
    pub const DEFAULT_POLL: Duration = Duration::from_micros(500);

    /// A pool that runs jobs on `threads` threads in all (the caller and `threads − 1` workers).
    pub fn new(threads: usize) -> Result<Self, TaskError> {
        Self::with_poll(threads, Self::DEFAULT_POLL)
    }

    /// Like [`new`](Self::new) with the idle workers' polling time.
    pub fn with_poll(threads: usize, poll: Duration) -> Result<Self, TaskError> {
        if threads == 0 {
            return Err(TaskError::Empty {
                what: "worker thread",
            });
        }
        let shared = Arc::new(Shared {
            generation: AtomicU64::new(0),
            job: UnsafeCell::new(None),
            next_item: AtomicUsize::new(0),
            acks: AtomicUsize::new(0),
            sleepers: AtomicUsize::new(0),
            lock: Mutex::new(()),
            wake: Condvar::new(),
            shutdown: AtomicBool::new(false),
            worker_panicked: AtomicBool::new(false),
            poll,
        });
        let mut pool = Self {
            shared: shared.clone(),
            workers: Vec::with_capacity(threads - 1),
        };
        for index in 1..threads {
            let shared = shared.clone();
            let handle = std::thread::Builder::new()
                .name(format!("inhand-env-{index}"))
                .spawn(move || worker_loop(&shared))
                .map_err(|e| TaskError::ThreadPool(e.to_string()))?;
            pool.workers.push(handle);
        }
        Ok(pool)
    }

    /// Runs `job(i)` for every `i < len`, each exactly once, on the caller and the workers;
    /// returns when all are done. A panic in any item is raised again here once every thread
    /// has let go of the job.
    pub fn for_each_index(&mut self, len: usize, job: &(dyn Fn(usize) + Sync)) {
        if self.workers.is_empty() || len <= 1 {
            (0..len).for_each(job);
            return;
        }
        let shared = &*self.shared;
        // SAFETY: the erased lifetime never outlives `job`: this function returns (or unwinds)
        // only after every worker acknowledged this generation, and a worker touches the
        // pointer only between seeing the generation and acknowledging it.
        let erased: JobRef = unsafe {
            std::mem::transmute::<&(dyn Fn(usize) + Sync), &'static (dyn Fn(usize) + Sync)>(job)
        };
        // SAFETY: every worker acknowledged the previous job (or none ran yet), so none reads
        // `job` now (see `Shared`'s Sync argument); `&mut self` excludes a second caller.
        unsafe { *shared.job.get() = Some((erased, len)) };
        shared.next_item.store(0, Ordering::Relaxed);
        shared.acks.store(0, Ordering::Relaxed);
        shared.worker_panicked.store(false, Ordering::Relaxed);
        shared.generation.fetch_add(1, Ordering::SeqCst);
        if shared.sleepers.load(Ordering::SeqCst) > 0 {
            let _guard = shared.lock.lock().unwrap_or_else(PoisonError::into_inner);
            shared.wake.notify_all();
        }
        let caller = catch_unwind(AssertUnwindSafe(|| shared.run_items(job, len)));
        let workers = self.workers.len();
        let mut rounds = 0u32;
        while shared.acks.load(Ordering::Acquire) < workers {
            // The workers are on their last items: spin briefly, then give the core away in
            // case one of them shares it with us.
            if rounds < 64 {
                std::hint::spin_loop();
                rounds += 1;
            } else {
                std::thread::yield_now();
            }
        }
        // SAFETY: all workers acknowledged; nobody reads `job` until the next bump.
        unsafe { *shared.job.get() = None };
        if let Err(payload) = caller {
            resume_unwind(payload);
        }
        if shared.worker_panicked.load(Ordering::Relaxed) {
            panic!("an env worker thread panicked while stepping an instance");
        }
    }

    /// `f` applied to every item on the pool's threads, results in item order.
    pub fn map<T: Send, R: Send>(&mut self, items: Vec<T>, f: impl Fn(T) -> R + Sync) -> Vec<R> {
        if self.workers.is_empty() {
            // One thread (the common training setting here): no slots to hand items across.
            return items.into_iter().map(f).collect();
        }
        let len = items.len();
        let inputs: Vec<Mutex<Option<T>>> =
            items.into_iter().map(|t| Mutex::new(Some(t))).collect();
        let outputs: Vec<Mutex<Option<R>>> = (0..len).map(|_| Mutex::new(None)).collect();
        self.for_each_index(len, &|i| {
            let item = inputs[i]
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .take();
            if let Some(item) = item {
                let result = f(item);
                *outputs[i].lock().unwrap_or_else(PoisonError::into_inner) = Some(result);
            }
        });
        outputs
            .into_iter()
            .map(|slot| {
                slot.into_inner()
                    .unwrap_or_else(PoisonError::into_inner)
                    .expect("for_each_index runs every item exactly once")
            })
            .collect()
    }
}

impl Drop for WorkerPool {
    fn drop(&mut self) {
        self.shared.shutdown.store(true, Ordering::SeqCst);
        {
            let _guard = self
                .shared
                .lock
                .lock()
                .unwrap_or_else(PoisonError::into_inner);
            self.shared.wake.notify_all();
        }
        for handle in self.workers.drain(..) {
            // A worker catches its items' panics, so joining cannot fail on them.
            let _ = handle.join();
        }
    }
}

fn worker_loop(shared: &Shared) {
    let mut seen = 0u64;
    loop {
        let polling_since = Instant::now();
        let mut rounds = 0u32;
        loop {
            let generation = shared.generation.load(Ordering::Acquire);
            if generation != seen {
                seen = generation;
                break;
            }
            if shared.shutdown.load(Ordering::Acquire) {
                return;
            }
            rounds += 1;
            // The clock is read every 16 rounds only: a round is a yield (≈ 1 µs).
            if rounds % 16 == 0 && polling_since.elapsed() >= shared.poll {
                park_until_next_job(shared, seen);
                rounds = 0;
                continue;
            }
            std::thread::yield_now();
        }
        // SAFETY: the Acquire load above saw the caller's bump, which happened after it wrote
        // the job; the caller will not write it again before our acknowledgement below.
        let current = unsafe { *shared.job.get() };
        if let Some((job, len)) = current {
            // SAFETY: the job outlives this generation (see `for_each_index`).
            let job = unsafe { &*job };
            if catch_unwind(AssertUnwindSafe(|| shared.run_items(job, len))).is_err() {
                shared.worker_panicked.store(true, Ordering::Relaxed);
            }
        }
        shared.acks.fetch_add(1, Ordering::Release);
    }
}

/// Sleeps until the generation moves past `seen` or the pool shuts down.
fn park_until_next_job(shared: &Shared, seen: u64) {
    shared.sleepers.fetch_add(1, Ordering::SeqCst);
    let mut guard = shared.lock.lock().unwrap_or_else(PoisonError::into_inner);
    while shared.generation.load(Ordering::SeqCst) == seen
        && !shared.shutdown.load(Ordering::SeqCst)
    {
        guard = shared
            .wake
            .wait(guard)
            .unwrap_or_else(PoisonError::into_inner);
    }
    drop(guard);
    shared.sleepers.fetch_sub(1, Ordering::SeqCst);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_item_runs_once_in_order_of_results() {
        for threads in [1, 2, 3] {
            let mut pool = WorkerPool::new(threads).unwrap();
            for len in [0, 1, 2, 7, 64] {
                let out = pool.map((0..len).collect(), |i: usize| i * i);
                assert_eq!(out, (0..len).map(|i| i * i).collect::<Vec<_>>());
            }
        }
    }

    #[test]
    fn parked_workers_wake_for_the_next_job() {
        // A zero poll parks the worker after every job: each job must still wake it.
        let mut pool = WorkerPool::with_poll(2, Duration::ZERO).unwrap();
        for round in 0..200usize {
            let hits: Vec<AtomicUsize> = (0..8).map(|_| AtomicUsize::new(0)).collect();
            pool.for_each_index(8, &|i| {
                hits[i].fetch_add(round + 1, Ordering::Relaxed);
            });
            assert!(hits.iter().all(|h| h.load(Ordering::Relaxed) == round + 1));
        }
    }

    #[test]
    fn a_panicking_item_is_raised_in_the_caller_and_the_pool_survives() {
        let mut pool = WorkerPool::new(2).unwrap();
        let result = catch_unwind(AssertUnwindSafe(|| {
            pool.for_each_index(16, &|i| {
                assert!(i != 11, "item 11 fails");
            })
        }));
        assert!(result.is_err());
        let out = pool.map((0..16).collect(), |i: usize| i + 1);
        assert_eq!(out[15], 16);
    }

    #[test]
    fn zero_threads_is_an_error() {
        assert!(matches!(WorkerPool::new(0), Err(TaskError::Empty { .. })));
    }
}
