//! With the `mujoco` feature, embeds an rpath to `libmujoco.so` in this crate's test binaries
//! (see `inhand-build`).

fn main() {
    inhand_build::mujoco_rpath(&[]);
}
