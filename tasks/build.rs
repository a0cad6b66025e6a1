//! Embeds an rpath to `libmujoco.so` in this crate's test binaries, which run on both backends
//! (see `inhand-build`).

fn main() {
    inhand_build::test_rpath();
}
