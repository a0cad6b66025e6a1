//! Running the real `inhand` binary from integration tests: a scratch directory per test, the
//! command's output, and assertions on success or a clean failure.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A fresh directory for one test, removed when the test passes (kept after a failure, for a
/// look at what the command wrote).
pub struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// A fresh directory for one test (see [`Scratch`]).
pub fn scratch(name: &str) -> Scratch {
    let dir = std::env::temp_dir().join(format!("inhand-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    Scratch(dir)
}

/// The binary with `args`, run in `dir` on two threads.
pub fn command(dir: &Path, args: &[&str]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_inhand"));
    cmd.args(args)
        .current_dir(dir)
        .env("RAYON_NUM_THREADS", "2");
    cmd
}

pub fn inhand(dir: &Path, args: &[&str]) -> Output {
    command(dir, args).output().expect("the inhand binary runs")
}

fn text_of(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Runs and asserts success; returns stdout and stderr.
pub fn ok(dir: &Path, args: &[&str]) -> String {
    let out = inhand(dir, args);
    let text = text_of(&out);
    assert!(out.status.success(), "inhand {args:?} failed:\n{text}");
    text
}

/// Runs and asserts a clean failure (an error message, no panic); returns stderr.
pub fn fails(dir: &Path, args: &[&str]) -> String {
    let out = inhand(dir, args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        !out.status.success(),
        "inhand {args:?} should fail:\n{}",
        text_of(&out)
    );
    assert!(err.contains("Error"), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    err
}
