#!/usr/bin/env bash
# Our sparse engine beside spconv (the field's sparse conv library) on the same layer and the
# same voxels: a 3×3×3 submanifold convolution, 32 → 32 channels, over the 20 000-voxel shell
# of nn/examples/sparse_conv.rs (3 mm voxels). Steps:
#   1. torch + spconv 2.3.8 (CPU) from PyPI in a venv of their own (target/spconv-venv, made
#      once; ≈ 3 GB with torch's CUDA libraries, which the CPU run does not load);
#   2. `sparse_conv --export` writes the voxels, features, weights and our output;
#      scripts/spconv_layer.py check loads them into spconv's layer and must give our output;
#   3. ROUNDS alternating rounds of ours then spconv's, on 1 and 2 threads, so both see the same
#      machine state; prints every line, then the best of each and ours ÷ spconv.
# Forward is compared with the index pairs built beforehand on both sides (spconv caches them
# on the tensor) and with them built in the call; spconv has no CPU backward, ours is printed.
# Usage: scripts/spconv_parity.sh [ROUNDS] [RUNS_PER_ROUND]
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-5}
runs=${2:-10}
venv=target/spconv-venv
if [[ ! -x "$venv/bin/python" ]] || ! "$venv/bin/python" -c "import spconv.pytorch" 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --disable-pip-version-check torch "spconv==2.3.8" numpy
fi
cargo build --release -q -p inhand-nn --example sparse_conv
bin=./target/release/examples/sparse_conv
dir=target/spconv-parity
"$bin" --export "$dir"
"$venv/bin/python" scripts/spconv_layer.py check "$dir"

field() { sed -E "s/.* $1=([0-9.]+).*/\1/" <<<"$2"; }
declare -A ours_fwd ours_maps ours_both theirs_fwd theirs_fresh
for _ in $(seq "$rounds"); do
  for threads in 1 2; do
    line=$("$bin" --time "$dir" "$threads" "$runs")
    echo "$line"
    ours_fwd[$threads]+="$(field forward_ms "$line") "
    ours_maps[$threads]+="$(field maps_ms "$line") "
    ours_both[$threads]+="$(field forward_backward_ms "$line") "
    line=$("$venv/bin/python" scripts/spconv_layer.py time "$dir" "$threads" "$runs")
    echo "$line"
    theirs_fwd[$threads]+="$(field forward_ms "$line") "
    theirs_fresh[$threads]+="$(field maps_forward_ms "$line") "
  done
done
best() { tr ' ' '\n' <<<"$1" | grep . | sort -g | head -1; }
echo "best of $rounds rounds × $runs runs, 3×3×3 submanifold 32→32:"
for threads in 1 2; do
  of=$(best "${ours_fwd[$threads]}") om=$(best "${ours_maps[$threads]}")
  ob=$(best "${ours_both[$threads]}")
  tf=$(best "${theirs_fwd[$threads]}") tm=$(best "${theirs_fresh[$threads]}")
  awk -v t="$threads" -v of="$of" -v om="$om" -v ob="$ob" -v tf="$tf" -v tm="$tm" 'BEGIN {
    printf "  %d thread(s): forward ours %.2f ms, spconv %.2f ms, ours/spconv = %.2f\n", t, of, tf, of / tf
    printf "               map + forward ours %.2f ms, spconv %.2f ms, ours/spconv = %.2f\n", om + of, tm, (om + of) / tm
    printf "               forward + backward ours %.2f ms (spconv: none on CPU)\n", ob
  }'
done
