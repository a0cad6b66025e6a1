#!/usr/bin/env bash
# One-time setup after cloning (idempotent; only package registries are contacted):
#   - rapier3d 0.36.1 from crates.io with this project's patches (scripts/fetch_rapier.sh):
#     every cargo command in this repository builds against it (.cargo/config.toml);
#   - libmujoco 3.17.0 from the PyPI wheel (scripts/fetch_mujoco.sh), for the `mujoco` feature.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
./scripts/fetch_rapier.sh
./scripts/fetch_mujoco.sh
