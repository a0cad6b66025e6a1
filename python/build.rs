//! With the `mujoco` feature, embeds an rpath to `libmujoco.so` in the extension module
//! (mujoco-rs links the library but emits no rpath; the facade's build script only reaches the
//! `inhand` binary). `MUJOCO_DYNAMIC_LINK_DIR` comes from the repository's `.cargo/config.toml`.

use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if std::env::var_os("CARGO_FEATURE_MUJOCO").is_none() {
        return;
    }
    if let Some(dir) = std::env::var_os("MUJOCO_DYNAMIC_LINK_DIR") {
        let dir = PathBuf::from(dir);
        let dir = dir.canonicalize().unwrap_or(dir);
        println!("cargo:rustc-link-arg=-Wl,-rpath,{}", dir.display());
    }
}
