#!/usr/bin/env bash
# The Python package's tests, from a fresh clone: a virtual environment under target/pyenv
# (python3 -m venv), then the package installed the way a user installs it, `pip install
# ./python` (pip builds the wheel with maturin, from PyPI, in an isolated build environment;
# the workspace's target directory is reused, so the dependencies the Rust suite compiled are
# not built twice), with the MuJoCo backend when ./scripts/fetch_mujoco.sh has laid out
# libmujoco: then the wheel loads libmujoco from the `mujoco` package of PyPI (the `mujoco`
# extra), not from this checkout. gymnasium, numpy, pytest and ray from PyPI; then pytest over
# python/tests against the installed package. Extra arguments go to pytest.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
venv="$root/target/pyenv"
python="$(command -v python3 || command -v python)" || { echo "test_python: python3 is required" >&2; exit 1; }
if [[ ! -x "$venv/bin/python" ]]; then
  "$python" -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check gymnasium numpy pytest ray

extras="test"
export INHAND_TEST_EXPECT_MUJOCO=0
if [[ -e "$root/third_party/mujoco/lib/libmujoco.so" ]]; then
  extras+=",mujoco"
  export MATURIN_PEP517_ARGS="--features mujoco" INHAND_TEST_EXPECT_MUJOCO=1
fi
export VIRTUAL_ENV="$venv" PATH="$venv/bin:$PATH"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target}"
cargo fmt --manifest-path python/Cargo.toml -- --check
# Uninstalled first, so a rebuild of the same version replaces the installed wheel.
"$venv/bin/python" -m pip uninstall --quiet --yes inhand 2>/dev/null || true
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check "./python[$extras]"
# The tests import the installed package (test_install.py checks it is not this source tree).
export INHAND_TEST_INSTALLED=1
# Tests run from the repository root (policies/ and the object cache are relative to it).
python -m pytest python/tests -q "$@"
