//! With the `mujoco` feature, embeds where the extension module finds `libmujoco.so.3.17.0`
//! (mujoco-rs links the library but emits no rpath; the facade's build script only reaches the
//! `inhand` binary), in this order:
//! 1. `$ORIGIN/../mujoco`: an installed wheel (`pip install "./python[mujoco]"`) sits in
//!    `site-packages/inhand/`, beside the `mujoco` package of PyPI, whose wheel ships this very
//!    library (the one `scripts/fetch_mujoco.sh` extracts to link against). So the wheel is
//!    relocatable: it needs no checkout, no `LD_LIBRARY_PATH`.
//! 2. the checkout's `third_party/mujoco/lib` (`MUJOCO_DYNAMIC_LINK_DIR`, from the repository's
//!    `.cargo/config.toml`): a development build (`maturin develop`) whose module stays in the
//!    source tree.

use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if std::env::var_os("CARGO_FEATURE_MUJOCO").is_none() {
        return;
    }
    // `$ORIGIN` reaches the linker verbatim (no shell between): the dynamic loader expands it
    // to the directory of the module.
    println!("cargo:rustc-link-arg=-Wl,-rpath,$ORIGIN/../mujoco");
    if let Some(dir) = std::env::var_os("MUJOCO_DYNAMIC_LINK_DIR") {
        let dir = PathBuf::from(dir);
        let dir = dir.canonicalize().unwrap_or(dir);
        println!("cargo:rustc-link-arg=-Wl,-rpath,{}", dir.display());
    }
}
