#!/usr/bin/env bash
# Re-measures the PPO-update ratio against PyTorch CPU: runs our update
# (learners/examples/ppo_update_time.rs) and scripts/ppo_update_torch.py alternately, ROUNDS
# times each, so both see the same machine state; prints every run and the best of each.
# Needs `pip install torch` in the Python given by $PYTHON (default: python3).
# Usage: scripts/ppo_parity.sh [ROUNDS] [ITERATIONS]
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-5}
iters=${2:-15}
python=${PYTHON:-python3}
cargo build --release -q -p inhand-learners --example ppo_update_time
ours=() theirs=()
for _ in $(seq "$rounds"); do
  line=$(./target/release/examples/ppo_update_time "$iters")
  echo "$line"
  ours+=("$(sed -E 's/.*min ([0-9.]+) ms.*/\1/' <<<"$line")")
  line=$("$python" scripts/ppo_update_torch.py "$iters" 2>/dev/null)
  echo "$line"
  theirs+=("$(sed -E 's/.*min ([0-9.]+) ms.*/\1/' <<<"$line")")
done
best() { printf '%s\n' "$@" | sort -g | head -1; }
o=$(best "${ours[@]}") t=$(best "${theirs[@]}")
echo "best of $rounds rounds: ours $o ms, PyTorch $t ms, ours/PyTorch = $(awk -v o="$o" -v t="$t" 'BEGIN{printf "%.2f", o/t}')"
