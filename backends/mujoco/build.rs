//! Embeds an rpath to `libmujoco.so` in this crate's tests, examples and benches, so they run
//! without `LD_LIBRARY_PATH`. mujoco-rs links the library but emits no rpath.

use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Some(dir) = std::env::var_os("MUJOCO_DYNAMIC_LINK_DIR") {
        let dir = PathBuf::from(dir);
        // An absolute path: the binaries run from other working directories.
        let dir = dir.canonicalize().unwrap_or(dir);
        println!("cargo:rustc-link-arg=-Wl,-rpath,{}", dir.display());
    } else {
        println!(
            "cargo:warning=MUJOCO_DYNAMIC_LINK_DIR is not set; run scripts/fetch_mujoco.sh \
             (the workspace's .cargo/config.toml then sets it)"
        );
    }
}
