//! The one way inhand writes a file: into a unique temporary file in the same directory,
//! flushed and fsynced, then renamed over the target. A reader never sees a partial file; on
//! any error (a full disk, a missing permission) the previous file is untouched, the
//! temporary file is removed and the error is returned, never lost in a buffer.
//!
//! Tests can make every write of a process fail: with `INHAND_FAIL_WRITES_AT_BYTE=N` in the
//! environment, the byte at offset `N` of each file fails with "no space left on device"
//! (what a full disk gives), through the same path as a real error.

use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// The environment variable of the injected write failure (see the module docs).
pub const FAIL_WRITES_AT_BYTE_ENV: &str = "INHAND_FAIL_WRITES_AT_BYTE";

/// Writes `bytes` to `path` atomically (see the module docs).
pub fn write(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_with(path, |w| w.write_all(bytes))
}

/// Writes what `fill` writes to `path` atomically (see the module docs); the writer is
/// buffered.
pub fn write_with(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> io::Result<()> {
    let fail_at = std::env::var(FAIL_WRITES_AT_BYTE_ENV)
        .ok()
        .and_then(|v| v.trim().parse::<u64>().ok());
    write_through(path, fill, fail_at)
}

/// [`write_with`] whose file fails at byte `fail_at` (`None`: a real file only).
///
/// A target that exists and is not a regular file (a device such as `/dev/stdout` or
/// `/dev/full`, a pipe) is written in place: renaming over it would replace the device. A
/// symbolic link is followed, so the file it names is replaced, not the link.
fn write_through(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> io::Result<()>,
    fail_at: Option<u64>,
) -> io::Result<()> {
    let resolved;
    let path = match std::fs::metadata(path) {
        Ok(meta) if !meta.is_file() && !meta.is_dir() => {
            let file = std::fs::OpenOptions::new().write(true).open(path)?;
            let mut limited = FailAt {
                inner: file,
                written: 0,
                fail_at,
            };
            let mut buffered = io::BufWriter::new(&mut limited);
            fill(&mut buffered)?;
            return buffered.flush();
        }
        Ok(_) if std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink()) => {
            resolved = std::fs::canonicalize(path)?;
            resolved.as_path()
        }
        _ => path,
    };
    let tmp = temporary_path(path);
    let result = (|| {
        let file = std::fs::File::create(&tmp)?;
        let mut limited = FailAt {
            inner: file,
            written: 0,
            fail_at,
        };
        {
            let mut buffered = io::BufWriter::new(&mut limited);
            fill(&mut buffered)?;
            buffered.flush()?;
        }
        limited.inner.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// A fresh sibling of `path`: `.NAME.tmp.PID.N`, hidden and unique within the process.
pub fn temporary_path(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "file".into());
    let tmp = format!(
        ".{name}.tmp.{}.{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    );
    match path.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(dir) => dir.join(tmp),
        None => PathBuf::from(tmp),
    }
}

/// A writer that fails at byte `fail_at` as a full disk does.
struct FailAt<W> {
    inner: W,
    written: u64,
    fail_at: Option<u64>,
}

impl<W: Write> Write for FailAt<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let room = match self.fail_at {
            Some(at) if self.written >= at => {
                return Err(io::Error::new(
                    io::ErrorKind::StorageFull,
                    format!("no space left on device (injected by {FAIL_WRITES_AT_BYTE_ENV})"),
                ))
            }
            Some(at) => buf.len().min((at - self.written) as usize),
            None => buf.len(),
        };
        let n = self.inner.write(&buf[..room])?;
        self.written += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("inhand-atomic-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn entries(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn a_failure_at_any_byte_keeps_the_old_file_and_leaves_no_temporary() {
        let dir = scratch("fail");
        let path = dir.join("out.bin");
        write(&path, b"old contents").unwrap();
        let new: Vec<u8> = (0..20_000u32).map(|i| i as u8).collect();
        // Small files (under the 8 KiB buffer) fail at the flush, large ones mid-way.
        for at in [0, 1, 100, 8191, 8192, 19_999] {
            let err = write_through(&path, |w| w.write_all(&new), Some(at)).unwrap_err();
            assert_eq!(err.kind(), io::ErrorKind::StorageFull, "at {at}");
            assert_eq!(std::fs::read(&path).unwrap(), b"old contents", "at {at}");
            assert_eq!(entries(&dir), ["out.bin"], "at {at}");
        }
        write_through(&path, |w| w.write_all(&new), Some(20_000)).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), new);
        // An error of the filler itself is returned the same way.
        let err = write_with(&path, |_| Err(io::Error::other("encoder failed"))).unwrap_err();
        assert!(err.to_string().contains("encoder failed"));
        assert_eq!(std::fs::read(&path).unwrap(), new);
        assert_eq!(entries(&dir), ["out.bin"]);
        // A link is followed: the file it names is replaced, the link stays.
        #[cfg(unix)]
        {
            let link = dir.join("link.bin");
            std::os::unix::fs::symlink(&path, &link).unwrap();
            write(&link, b"through the link").unwrap();
            assert!(std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink());
            assert_eq!(std::fs::read(&path).unwrap(), b"through the link");
            std::fs::remove_file(&link).unwrap();
        }
        // A device is written in place, never replaced (every write to /dev/full fails).
        #[cfg(target_os = "linux")]
        if Path::new("/dev/full").exists() {
            let err = write(Path::new("/dev/full"), &new).unwrap_err();
            assert_eq!(err.kind(), io::ErrorKind::StorageFull);
            assert!(!std::fs::metadata("/dev/full").unwrap().is_file());
        }
        // A missing directory is an error too, and nothing is created.
        assert!(write(&dir.join("missing/x"), b"x").is_err());
        assert_eq!(entries(&dir), ["out.bin"]);
        std::fs::remove_dir_all(&dir).ok();
    }
}
