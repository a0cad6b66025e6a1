#!/usr/bin/env bash
# The recurrent PPO-update ratio against PyTorch CPU: runs our update
# (learners/examples/ppo_update_time.rs --gru: the paper's RNN over 64 sequences of 50 steps)
# and scripts/ppo_update_gru_torch.py alternately, ROUNDS times each, so both see the same
# machine state; prints every run, the best of each and the ratio of the medians of the runs'
# medians. TORCH_ARGS=--whole times PyTorch's one-call-per-sequence GRU instead (no resets
# inside sequences: a lower bound on its time, see the script).
# Needs `pip install torch` in the Python given by $PYTHON (default: python3).
# Usage: scripts/ppo_parity_gru.sh [ROUNDS] [ITERATIONS]
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-5}
iters=${2:-10}
python=${PYTHON:-python3}
torch_args=${TORCH_ARGS:-}
cargo build --release -q -p inhand-learners --example ppo_update_time
ours=() theirs=() ours_med=() theirs_med=()
for _ in $(seq "$rounds"); do
  line=$(./target/release/examples/ppo_update_time --gru "$iters")
  echo "$line"
  ours+=("$(sed -E 's/.*min ([0-9.]+) ms.*/\1/' <<<"$line")")
  ours_med+=("$(sed -E 's/.*median ([0-9.]+) ms.*/\1/' <<<"$line")")
  # shellcheck disable=SC2086 # TORCH_ARGS is a list of flags
  line=$("$python" scripts/ppo_update_gru_torch.py "$iters" $torch_args 2>/dev/null)
  echo "$line"
  theirs+=("$(sed -E 's/.*min ([0-9.]+) ms.*/\1/' <<<"$line")")
  theirs_med+=("$(sed -E 's/.*median ([0-9.]+) ms.*/\1/' <<<"$line")")
done
best() { printf '%s\n' "$@" | sort -g | head -1; }
median() { printf '%s\n' "$@" | sort -g | awk '{v[NR]=$1} END{print v[int((NR+1)/2)]}'; }
o=$(best "${ours[@]}") t=$(best "${theirs[@]}")
om=$(median "${ours_med[@]}") tm=$(median "${theirs_med[@]}")
ratio() { awk -v o="$1" -v t="$2" 'BEGIN{printf "%.2f", o/t}'; }
echo "best of $rounds rounds: ours $o ms, PyTorch $t ms, ours/PyTorch = $(ratio "$o" "$t")"
echo "median of medians: ours $om ms, PyTorch $tm ms, ours/PyTorch = $(ratio "$om" "$tm")"
