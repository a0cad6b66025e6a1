//! Run directories: one writer at a time, no run overwritten by accident.
//!
//! A training or distillation run owns its directory (`metrics.csv`, `run_config.json`,
//! `checkpoints/`) through [`RunDir::acquire`]: an exclusive advisory lock on `RUN/.lock`
//! (released by the OS when the process ends, also on kill -9), a refusal to start a fresh run
//! in a directory that already holds one, and the removal of what failed saves left behind.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

use crate::error::{LearnError, Result};

/// Name of the lock file inside a run directory.
pub const LOCK_FILE: &str = ".lock";

/// How a run uses its directory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunMode {
    /// A new run: the directory must not hold one yet.
    Fresh,
    /// `--resume`: continue the run the directory holds.
    Resume,
}

/// An exclusively held run directory; the lock is released on drop (or process exit).
#[derive(Debug)]
pub struct RunDir {
    path: PathBuf,
    _lock: File,
}

impl RunDir {
    /// Locks `path` (created if missing) for this process, checks it fits `mode`, and removes
    /// temporary files of saves that never finished (no other writer can be using them: the
    /// lock proves it). A second writer gets [`LearnError::RunDir`] naming the holder.
    pub fn acquire(path: &Path, mode: RunMode) -> Result<Self> {
        std::fs::create_dir_all(path).map_err(|e| LearnError::io(path, e))?;
        let lock_path = path.join(LOCK_FILE);
        let mut lock = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&lock_path)
            .map_err(|e| LearnError::io(&lock_path, e))?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = lock.read_to_string(&mut holder);
                return Err(LearnError::RunDir {
                    path: path.to_path_buf(),
                    reason: format!(
                        "another process is writing this run ({}); wait for it or choose another --out",
                        holder.trim().replace('\n', ", ")
                    ),
                });
            }
            Err(TryLockError::Error(e)) => return Err(LearnError::io(&lock_path, e)),
        }
        let removed = remove_stale_temporaries(path)?;
        if removed > 0 {
            log::warn!(
                "removed {removed} temporary file(s) of interrupted saves in {}",
                path.display()
            );
        }
        if mode == RunMode::Fresh && holds_run(path) && crate::checkpoint::resolve(path).is_err() {
            return Err(LearnError::RunDir {
                path: path.to_path_buf(),
                reason: interrupted_before_first_checkpoint(path),
            });
        }
        if mode == RunMode::Fresh && holds_run(path) {
            return Err(LearnError::RunDir {
                path: path.to_path_buf(),
                reason: "it already holds a run (metrics.csv or checkpoints); continue it with \
                         --resume, or choose another --out"
                    .into(),
            });
        }
        let holder = format!(
            "pid {}\ncommand {}\n",
            std::process::id(),
            std::env::args().collect::<Vec<_>>().join(" ")
        );
        lock.set_len(0)
            .and_then(|()| lock.rewind())
            .and_then(|()| lock.write_all(holder.as_bytes()))
            .map_err(|e| LearnError::io(&lock_path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            _lock: lock,
        })
    }

    /// The run directory.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// What to say of a run directory that holds metrics but no finished checkpoint (a run
/// stopped before its first save): nothing can be resumed, and the exact command that clears
/// it.
pub fn interrupted_before_first_checkpoint(path: &Path) -> String {
    format!(
        "it holds a run that stopped before its first finished checkpoint, so there is nothing to resume; clear it with `rm -r -- '{}'` and start again, or choose another --out",
        path.display()
    )
}

/// Whether a directory holds a run: metrics or at least one checkpoint entry. A directory with
/// only `run_config.json` (a start that failed before its first update) holds none.
pub fn holds_run(path: &Path) -> bool {
    if path.join("metrics.csv").exists() {
        return true;
    }
    std::fs::read_dir(path.join("checkpoints"))
        .map(|mut entries| entries.next().is_some())
        .unwrap_or(false)
}

/// Whether `name` is a temporary entry of an atomic write (`.NAME.tmp-PID`, `.NAME.old-PID`,
/// `.NAME.tmp.PID.N` of [`inhand_core::atomic_file`], `NAME.tmp`).
fn is_temporary(name: &str) -> bool {
    (name.starts_with('.')
        && (name.contains(".tmp-") || name.contains(".tmp.") || name.contains(".old-")))
        || name.ends_with(".tmp")
}

/// Removes the temporaries of interrupted atomic writes in a run directory and its
/// `checkpoints/`; returns how many entries went.
fn remove_stale_temporaries(run: &Path) -> Result<usize> {
    let mut removed = 0;
    for dir in [run.to_path_buf(), run.join("checkpoints")] {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let name = entry.file_name();
            let Some(name) = name.to_str() else { continue };
            if !is_temporary(name) {
                continue;
            }
            let path = entry.path();
            let result = match entry.file_type() {
                Ok(t) if t.is_dir() => std::fs::remove_dir_all(&path),
                _ => std::fs::remove_file(&path),
            };
            result.map_err(|e| LearnError::io(&path, e))?;
            removed += 1;
        }
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("inhand-rundir-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn a_second_writer_is_refused_while_the_first_holds_the_lock() {
        let dir = scratch("lock");
        let first = RunDir::acquire(&dir, RunMode::Fresh).unwrap();
        let err = RunDir::acquire(&dir, RunMode::Resume)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("another process") && err.contains("pid"),
            "{err}"
        );
        drop(first);
        RunDir::acquire(&dir, RunMode::Fresh).unwrap();
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_fresh_run_is_refused_where_a_run_exists_and_temporaries_are_cleaned() {
        let dir = scratch("fresh");
        std::fs::create_dir_all(dir.join("checkpoints/.update_00000004.tmp-123")).unwrap();
        std::fs::write(dir.join("checkpoints/.latest.tmp-123"), "x").unwrap();
        std::fs::write(dir.join("run_config.json"), "{}").unwrap();
        // Only temporaries and a run config: no run yet, and the leftovers go.
        drop(RunDir::acquire(&dir, RunMode::Fresh).unwrap());
        assert_eq!(
            std::fs::read_dir(dir.join("checkpoints")).unwrap().count(),
            0
        );
        std::fs::write(dir.join("metrics.csv"), "update\n").unwrap();
        let err = RunDir::acquire(&dir, RunMode::Fresh)
            .unwrap_err()
            .to_string();
        // Metrics without a finished checkpoint: nothing to resume, and the command that
        // clears the directory.
        assert!(
            err.contains("before its first finished checkpoint"),
            "{err}"
        );
        assert!(
            err.contains(&format!("rm -r -- '{}'", dir.display())),
            "{err}"
        );
        RunDir::acquire(&dir, RunMode::Resume).unwrap();
        std::fs::remove_dir_all(&dir).ok();
    }
}
