//! With the `mujoco` feature, embeds where the extension module finds `libmujoco.so.3.17.0`
//! (see `inhand-build`), in this order:
//! 1. `$ORIGIN/../mujoco`: an installed wheel (`pip install "./python[mujoco]"`) sits in
//!    `site-packages/inhand/`, beside the `mujoco` package of PyPI, whose wheel ships this very
//!    library (the one `scripts/fetch_mujoco.sh` extracts to link against). So the wheel is
//!    relocatable: it needs no checkout, no `LD_LIBRARY_PATH`. `$ORIGIN` reaches the linker
//!    verbatim (no shell between); the dynamic loader expands it to the module's directory.
//! 2. the checkout's `third_party/mujoco/lib` (`MUJOCO_DYNAMIC_LINK_DIR`, from the repository's
//!    `.cargo/config.toml`): a development build (`maturin develop`) whose module stays in the
//!    source tree.

fn main() {
    inhand_build::mujoco_rpath(&["$ORIGIN/../mujoco"]);
}
