//! Finds libmujoco 3.17.0 for mujoco-rs, or says exactly how to provide it.
//!
//! mujoco-rs links against `$MUJOCO_DYNAMIC_LINK_DIR/libmujoco.so`. Inside this repository
//! `scripts/setup.sh` (or `scripts/fetch_mujoco.sh`) lays the library out under
//! `third_party/mujoco/lib` and its `.cargo/config.toml` sets the variable. A crate elsewhere
//! that depends on inhand with the `mujoco` feature sets it itself; when it is missing or wrong,
//! this script looks for the library where it can be (this checkout's fetched copy, the
//! `mujoco` wheel of the active Python) and fails with the exact command to run.
//!
//! It also embeds an rpath to the library in this crate's tests, examples and benches, so they
//! run without `LD_LIBRARY_PATH` (mujoco-rs links the library but emits no rpath).

use std::path::{Path, PathBuf};
use std::process::{self, Command};

const VAR: &str = inhand_build::MUJOCO_DIR_VAR;
const VERSION: &str = "3.17.0";

fn main() {
    println!("cargo::rerun-if-env-changed={VAR}");
    let given = std::env::var_os(VAR).map(PathBuf::from);
    if let Some(dir) = given
        .as_deref()
        .filter(|dir| dir.join("libmujoco.so").is_file())
    {
        inhand_build::link_rpath(&inhand_build::absolute(dir.to_path_buf()));
        return;
    }
    let what = match &given {
        Some(dir) => format!("{VAR}={} holds no libmujoco.so", dir.display()),
        None => format!("{VAR} is not set"),
    };
    eprintln!("error: the `mujoco` feature needs libmujoco {VERSION}, and {what}.");
    eprintln!("{}", how_to_provide());
    process::exit(1);
}

/// The exact commands that give mujoco-rs the library, best first.
fn how_to_provide() -> String {
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default());
    let checkout = manifest.join("../..");
    let checkout = checkout.canonicalize().unwrap_or(checkout);
    let fetched = checkout.join("third_party/mujoco/lib");
    if fetched.join("libmujoco.so").is_file() {
        return format!(
            "This inhand checkout has fetched it. Run:\n    export {VAR}={}\n(inside the \
             checkout, ./scripts/setup.sh writes this into .cargo/config.toml).",
            fetched.display()
        );
    }
    if let Some(wheel_lib) = python_wheel_library() {
        let dir = std::env::temp_dir().join("inhand-mujoco-lib");
        return format!(
            "The active Python has the mujoco {VERSION} wheel. Run:\n    mkdir -p {dir} && ln -sf \
             {lib} {dir}/libmujoco.so && export {VAR}={dir}\n(or ./scripts/fetch_mujoco.sh in the \
             inhand checkout {checkout}).",
            dir = dir.display(),
            lib = wheel_lib.display(),
            checkout = checkout.display(),
        );
    }
    let fetch = checkout.join("scripts/fetch_mujoco.sh");
    if fetch.is_file() {
        return format!(
            "Fetch it from the PyPI wheel (sha256-pinned) and point mujoco-rs at it:\n    {} && \
             export {VAR}={}",
            fetch.display(),
            fetched.display()
        );
    }
    format!(
        "Install the wheel (`python3 -m pip install mujoco=={VERSION}`), link its \
         mujoco/libmujoco.so.{VERSION} as libmujoco.so into a directory, and export {VAR}=<that \
         absolute directory>."
    )
}

/// `libmujoco.so.3.17.0` of the `mujoco` package of the first Python on the PATH, if that
/// package is version 3.17.0.
fn python_wheel_library() -> Option<PathBuf> {
    let script =
        "import mujoco, os; print(mujoco.__version__); print(os.path.dirname(mujoco.__file__))";
    let output = ["python3", "python"]
        .iter()
        .find_map(|python| Command::new(python).args(["-c", script]).output().ok())?;
    let text = String::from_utf8(output.stdout).ok()?;
    let mut lines = text.lines();
    if lines.next()?.trim() != VERSION {
        return None;
    }
    let lib = Path::new(lines.next()?.trim()).join(format!("libmujoco.so.{VERSION}"));
    lib.is_file().then_some(lib)
}
