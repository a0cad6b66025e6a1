#!/usr/bin/env bash
# RLlib's own PPO on an inhand task (python/tests/test_rllib.py), in a venv of its own under
# target/pyenv-rllib: torch and ray[rllib] 2.61.0 from PyPI (≈ 6 GB with torch's CUDA wheels,
# ≈ 10 minutes here; Ray 2.61 pins Gymnasium 1.2.2, so this venv cannot be the main test
# venv, which tests Gymnasium 1.4). Not part of ./scripts/test.sh unless INHAND_TEST_RLLIB=1.
# Uses the extension module that ./scripts/test_python.sh built into python/inhand/.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
if ! ls python/inhand/_native*.so >/dev/null 2>&1; then
  echo "test_rllib: build the extension first (./scripts/test_python.sh)" >&2
  exit 1
fi
venv="$root/target/pyenv-rllib"
python="$(command -v python3 || command -v python)" || { echo "test_rllib: python3 is required" >&2; exit 1; }
if [[ ! -x "$venv/bin/python" ]]; then
  "$python" -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check torch "ray[rllib]==2.61.0" pytest
PYTHONPATH="$root/python" "$venv/bin/python" -m pytest python/tests/test_rllib.py -q -p no:cacheprovider "$@"
