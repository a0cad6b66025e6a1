//! Chooses which rapier3d this crate is compiled for.
//!
//! By default it is the rapier3d 0.36.1 published on crates.io, and nothing here runs: that is
//! what a crate outside this repository that depends on inhand gets.
//!
//! `scripts/setup.sh` opts a checkout into the patched fast path: it lays out rapier3d with the
//! patches of `patches/rapier3d-0.36.1/` under `third_party/`, and writes an untracked
//! `.cargo/config.toml` whose `[patch.crates-io]` builds against that tree and whose `[env]`
//! sets `INHAND_RAPIER_PATCHES` to the patch series' SHA-256. With that variable set, this script
//! - turns on the cfg `inhand_rapier_patched` (the code paths that call what only the patches
//!   add, such as `Multibody::set_implicit_coriolis`);
//! - checks that the digest, the patches now in `patches/` and the patched tree's stamp agree,
//!   so a checkout whose patches changed since the last setup never builds the old ones;
//! - passes the digest on as `INHAND_RAPIER_PATCH_DIGEST` for [`crate::RAPIER_BUILD`].

use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::{env, fs, process};

const PATCHES_VAR: &str = "INHAND_RAPIER_PATCHES";

fn main() {
    println!("cargo::rustc-check-cfg=cfg(inhand_rapier_patched)");
    println!("cargo::rerun-if-env-changed={PATCHES_VAR}");
    let Some(expected) = env::var(PATCHES_VAR).ok().filter(|v| !v.trim().is_empty()) else {
        return;
    };
    let expected = expected.trim().to_string();
    let manifest_dir = PathBuf::from(env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default());
    let root = manifest_dir.join("../..");
    let patch_dir = root.join("patches/rapier3d-0.36.1");
    let stamp = root.join("third_party/rapier3d-0.36.1/.inhand-patches");
    println!("cargo::rerun-if-changed={}", patch_dir.display());
    println!("cargo::rerun-if-changed={}", stamp.display());
    let fail = |what: String| -> ! {
        eprintln!(
            "error: {PATCHES_VAR} is set (the patched rapier3d of scripts/setup.sh), but {what}.\n\
             Fix: run ./scripts/setup.sh again (it re-applies patches/ and rewrites \
             .cargo/config.toml), or ./scripts/setup.sh --published to build against the \
             published rapier3d."
        );
        process::exit(1);
    };
    match patches_digest(&patch_dir) {
        Some((digest, _)) if digest == expected => {}
        Some((digest, _)) => fail(format!(
            "it names patch series {expected} while {} now holds {digest}",
            patch_dir.display()
        )),
        None => fail(format!("{} holds no readable patches", patch_dir.display())),
    }
    match fs::read_to_string(&stamp) {
        Ok(text) if text.split_whitespace().next() == Some(expected.as_str()) => {}
        Ok(_) => fail(format!(
            "{} was patched with another patch series",
            stamp.parent().unwrap_or(&stamp).display()
        )),
        Err(_) => fail(format!("{} is missing", stamp.display())),
    }
    println!("cargo::rustc-cfg=inhand_rapier_patched");
    let count = patches_digest(&patch_dir).map_or(0, |(_, count)| count);
    println!("cargo::rustc-env=INHAND_RAPIER_PATCH_DIGEST={expected}");
    println!("cargo::rustc-env=INHAND_RAPIER_PATCH_COUNT={count}");
}

/// SHA-256 of the `*.patch` files concatenated in name order, as `fetch_rapier.sh` records it,
/// and how many there are.
fn patches_digest(patch_dir: &Path) -> Option<(String, usize)> {
    let mut patches: Vec<PathBuf> = fs::read_dir(patch_dir)
        .ok()?
        .filter_map(|entry| entry.ok().map(|entry| entry.path()))
        .filter(|path| path.extension().is_some_and(|ext| ext == "patch"))
        .collect();
    if patches.is_empty() {
        return None;
    }
    patches.sort();
    let mut hasher = Sha256::new();
    for patch in &patches {
        hasher.update(fs::read(patch).ok()?);
    }
    let digest = hasher
        .finalize()
        .iter()
        .map(|byte| format!("{byte:02x}"))
        .collect();
    Some((digest, patches.len()))
}
