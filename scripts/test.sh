#!/usr/bin/env bash
# The full test suite, on both backends, from a fresh clone: sets up the fast path
# (scripts/setup.sh: rapier3d 0.36.1 from crates.io with this project's patches, libmujoco
# 3.17.0 from the PyPI wheel, both sha256-pinned), then runs every test of the workspace in
# release mode with the MuJoCo backend compiled in next to the default Rapier one, then inhand
# as a dependency of a crate outside this repository on the published rapier3d, and its Python
# sdist in a fresh venv (scripts/test_downstream.sh), then the Python package's tests
# (scripts/test_python.sh: a venv under target/pyenv, the extension built with maturin).
# INHAND_TEST_RLLIB=1 adds RLlib's PPO on the env (scripts/test_rllib.sh: torch + ray[rllib]
# in a venv of their own, ≈ 6 GB from PyPI).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
./scripts/setup.sh
cargo fmt --all -- --check
cargo test --release --workspace --features inhand/mujoco "$@"
./scripts/test_downstream.sh
./scripts/test_python.sh
if [[ "${INHAND_TEST_RLLIB:-0}" == "1" ]]; then
  ./scripts/test_rllib.sh
fi
