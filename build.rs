//! With the `mujoco` feature, embeds an rpath to `libmujoco.so` in the `inhand` binary, its
//! tests and benches (see `inhand-build`).

fn main() {
    inhand_build::mujoco_rpath(&[]);
}
