//! Checks that the patched rapier3d this crate builds against (`third_party/rapier3d-0.36.1`,
//! laid out by `scripts/fetch_rapier.sh`) carries the patches now in `patches/rapier3d-0.36.1/`:
//! a checkout whose patches changed since the last fetch would otherwise build the old ones.
//! Outside this repository's layout (or before any fetch) there is nothing to check.

use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::{env, fs, process};

fn main() {
    let manifest_dir = PathBuf::from(env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default());
    let root = manifest_dir.join("../..");
    let patch_dir = root.join("patches/rapier3d-0.36.1");
    let stamp = root.join("third_party/rapier3d-0.36.1/.inhand-patches");
    println!("cargo:rerun-if-changed={}", patch_dir.display());
    println!("cargo:rerun-if-changed={}", stamp.display());
    let Ok(stamp_text) = fs::read_to_string(&stamp) else {
        return;
    };
    let Some(digest) = patches_digest(&patch_dir) else {
        return;
    };
    let recorded = stamp_text.split_whitespace().next().unwrap_or_default();
    if recorded != digest {
        eprintln!(
            "{} was patched with other patches than those in {}: run ./scripts/fetch_rapier.sh",
            stamp.parent().unwrap_or(&stamp).display(),
            patch_dir.display()
        );
        process::exit(1);
    }
}

/// SHA-256 of the `*.patch` files concatenated in name order, as `fetch_rapier.sh` records it.
fn patches_digest(patch_dir: &Path) -> Option<String> {
    let mut patches: Vec<PathBuf> = fs::read_dir(patch_dir)
        .ok()?
        .filter_map(|entry| entry.ok().map(|entry| entry.path()))
        .filter(|path| path.extension().is_some_and(|ext| ext == "patch"))
        .collect();
    patches.sort();
    let mut hasher = Sha256::new();
    for patch in &patches {
        hasher.update(fs::read(patch).ok()?);
    }
    Some(
        hasher
            .finalize()
            .iter()
            .map(|byte| format!("{byte:02x}"))
            .collect(),
    )
}
