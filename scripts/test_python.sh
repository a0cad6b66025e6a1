#!/usr/bin/env bash
# The Python package's tests, from a fresh clone: a virtual environment under target/pyenv
# (python3 -m venv), maturin, gymnasium, numpy, pytest and ray from PyPI, the extension module built
# with `maturin develop --release` into the workspace's target directory (the dependencies the
# Rust suite compiled are reused), with the MuJoCo backend when ./scripts/fetch_mujoco.sh has
# laid out libmujoco, then pytest over python/tests. Extra arguments go to pytest.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
venv="$root/target/pyenv"
python="$(command -v python3 || command -v python)" || { echo "test_python: python3 is required" >&2; exit 1; }
if [[ ! -x "$venv/bin/python" ]]; then
  "$python" -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check maturin gymnasium numpy pytest ray

features="extension-module"
if [[ -e "$root/third_party/mujoco/lib/libmujoco.so" ]]; then
  features+=",mujoco"
fi
export VIRTUAL_ENV="$venv" PATH="$venv/bin:$PATH"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target}"
cargo fmt --manifest-path python/Cargo.toml -- --check
# (maturin may warn that patchelf is missing: harmless, python/build.rs already embeds the
# runpath to libmujoco.)
(cd python && maturin develop --release --quiet --features "$features")
# Tests run from the repository root (policies/ and the object cache are relative to it).
python -m pytest python/tests -q "$@"
