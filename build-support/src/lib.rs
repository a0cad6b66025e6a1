//! What inhand's build scripts share: embedding where the dynamic loader finds `libmujoco.so`.
//!
//! mujoco-rs links the library but emits no rpath, and a `rustc-link-arg` from a dependency's
//! build script does not reach the dependent's binaries. So every crate whose binaries (the
//! `inhand` CLI, test binaries, the Python extension module) load MuJoCo calls
//! [`mujoco_rpath`] from its own `build.rs`.

#![warn(missing_docs)]

use std::path::{Path, PathBuf};

/// The variable mujoco-rs links against (`scripts/setup.sh` writes it into the checkout's
/// `.cargo/config.toml`; a crate elsewhere sets it itself).
pub const MUJOCO_DIR_VAR: &str = "MUJOCO_DYNAMIC_LINK_DIR";

/// When the calling crate's `mujoco` feature is on: an rpath to each of `extra` (verbatim, e.g.
/// `$ORIGIN/../mujoco`, which the loader expands), then to `$MUJOCO_DYNAMIC_LINK_DIR` (made
/// absolute, since the binaries run from other working directories). Without the feature it
/// emits nothing but the rerun condition.
pub fn mujoco_rpath(extra: &[&str]) {
    println!("cargo:rerun-if-env-changed={MUJOCO_DIR_VAR}");
    if std::env::var_os("CARGO_FEATURE_MUJOCO").is_none() {
        return;
    }
    for dir in extra {
        link_rpath(Path::new(dir));
    }
    if let Some(dir) = std::env::var_os(MUJOCO_DIR_VAR) {
        link_rpath(&absolute(PathBuf::from(dir)));
    }
}

/// An rpath to `$MUJOCO_DYNAMIC_LINK_DIR` whatever the features: for a crate whose tests
/// always load MuJoCo (a dev-dependency on the backend). A library links nothing, so only its
/// test, example and bench binaries get it.
pub fn test_rpath() {
    println!("cargo:rerun-if-env-changed={MUJOCO_DIR_VAR}");
    if let Some(dir) = std::env::var_os(MUJOCO_DIR_VAR) {
        link_rpath(&absolute(PathBuf::from(dir)));
    }
}

/// Embeds `dir` as an rpath of the calling crate's binaries.
pub fn link_rpath(dir: &Path) {
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", dir.display());
}

/// `dir` canonicalized where it exists, else as given.
pub fn absolute(dir: PathBuf) -> PathBuf {
    dir.canonicalize().unwrap_or(dir)
}
