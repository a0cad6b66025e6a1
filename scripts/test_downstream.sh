#!/usr/bin/env bash
# inhand as a dependency, built the way a user's crate builds it: from a directory outside this
# repository (so none of its .cargo/config.toml applies), depending on inhand by path.
#
# 1. A crate that depends on inhand with the default features builds against the published
#    rapier3d 0.36.1 from crates.io, and so does one with the `mujoco` feature (pointed at
#    libmujoco with MUJOCO_DYNAMIC_LINK_DIR, as a user points it).
# 2. Both run examples/downstream_trajectory.rs (the same file as its main.rs): a scripted
#    trajectory of the built-in hand scenes on each backend. The same example is run from this
#    repository's build (patched rapier3d when scripts/setup.sh set it up). MuJoCo must agree
#    bit for bit; the published rapier3d must stay within the consistency suite's cross-engine
#    bound (0.01 rad per joint, tests/consistency.rs) of the patched one on the hand alone.
# 3. With the patch, the same crate outside the repository is built once more against this
#    checkout's patched rapier3d (its own [patch] and INHAND_RAPIER_PATCHES, as
#    docs/backends.md tells a user): then Rapier must agree bit for bit too.
# 4. The Python package as an sdist (`maturin sdist`), pip-installed into a fresh venv outside
#    the repository (published rapier3d), steps an env on Rapier.
#
# The crates share this repository's target directory and start from its Cargo.lock, so what the
# test suite compiled is not compiled again. INHAND_SKIP_SDIST=1 skips step 4.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
python="$(command -v python3 || command -v python)" || { echo "test_downstream: python3 is required" >&2; exit 1; }
work="$(mktemp -d /tmp/inhand-downstream.XXXXXX)"
trap 'rm -rf "$work"' EXIT
export CARGO_TARGET_DIR="$root/target"
mujoco_lib="$root/third_party/mujoco/lib"

# --- the crate a user writes -----------------------------------------------------------------
make_crate() {
  local dir="$1"
  mkdir -p "$dir/src"
  cp "$root/examples/downstream_trajectory.rs" "$dir/src/main.rs"
  cp "$root/Cargo.lock" "$dir/Cargo.lock"
  cat > "$dir/Cargo.toml" <<TOML
[package]
name = "inhand-downstream-check"
version = "0.0.0"
edition = "2021"
publish = false

[dependencies]
inhand = { path = "$root" }

[features]
mujoco = ["inhand/mujoco"]

# A workspace of its own, as a user's crate is; the release profile of inhand's workspace so the
# two builds compile the same code.
[workspace]

[profile.release]
debug = false
TOML
}

published="$work/published"
make_crate "$published"
cd "$published"
echo "test_downstream: default features, outside the repository"
cargo build --release --quiet
if cargo tree --quiet -p rapier3d --depth 0 2>/dev/null | grep -q "$root"; then
  echo "test_downstream: the downstream crate resolved a patched rapier3d, expected crates.io" >&2
  exit 1
fi
features=()
if [[ -e "$mujoco_lib/libmujoco.so" ]]; then
  features=(--features mujoco)
  export MUJOCO_DYNAMIC_LINK_DIR="$mujoco_lib"
fi
echo "test_downstream: ${features[*]:-default features} outside the repository, trajectory"
LD_LIBRARY_PATH="$mujoco_lib" cargo run --release --quiet "${features[@]}" > "$work/published.json"

echo "test_downstream: the same example inside the repository"
(cd "$root" && cargo run --release --quiet "${features[@]}" \
  --example downstream_trajectory > "$work/repo.json")

patched_run=""
stamp="$root/third_party/rapier3d-0.36.1/.inhand-patches"
if grep -q INHAND_RAPIER_PATCHES "$root/.cargo/config.toml" 2>/dev/null && [[ -f "$stamp" ]]; then
  patched="$work/patched"
  make_crate "$patched"
  mkdir -p "$patched/.cargo"
  cat > "$patched/.cargo/config.toml" <<TOML
[env]
INHAND_RAPIER_PATCHES = "$(cut -d' ' -f1 "$stamp")"
[patch.crates-io]
rapier3d = { path = "$root/third_party/rapier3d-0.36.1" }
TOML
  echo "test_downstream: outside the repository against the patched rapier3d, trajectory"
  (cd "$patched" && LD_LIBRARY_PATH="$mujoco_lib" cargo run --release --quiet "${features[@]}" \
    > "$work/patched.json")
  patched_run="$work/patched.json"
fi

"$python" - "$work/published.json" "$work/repo.json" "$patched_run" <<'PY'
import json, sys
published_path, repo_path, patched_path = sys.argv[1:]
def load(path):
    return {(r["scene"], r["backend"]): r for r in json.load(open(path))}
published, repo = load(published_path), load(repo_path)
patched = load(patched_path) if patched_path else None
repo_engines = next(iter(repo.values()))["engines"]
print(f"  outside: {next(iter(published.values()))['engines']}")
print(f"  inside:  {repo_engines}")
repo_patched = "patched" in repo_engines
failures = []
def worst(a, b):
    return max(abs(x - y) for ra, rb in zip(a, b) for x, y in zip(ra, rb))
for key, inside in sorted(repo.items()):
    scene, backend = key
    outside = published.get(key)
    if outside is None:
        failures.append(f"{key}: missing from the downstream run")
        continue
    a, b = outside["joint_positions_rad"], inside["joint_positions_rad"]
    if len(a) != len(b) or any(len(x) != len(y) for x, y in zip(a, b)):
        failures.append(f"{key}: trajectories of different shapes")
        continue
    diff = worst(a, b)
    same = a == b
    if backend == "rapier" and repo_patched:
        # Published against patched rapier3d: another integrator of the velocity-product
        # forces (patch 0014) and other round-off; the hand alone must stay within the
        # consistency suite's cross-engine bound.
        print(f"  {scene}/{backend}: published vs patched rapier3d: max |Δq| = {diff:.3e} rad")
        if scene == "hand" and not diff < 0.01:
            failures.append(f"{key}: published rapier3d {diff} rad from the patched one (bound 0.01)")
    else:
        print(f"  {scene}/{backend}: outside vs inside the repository: {'bit-identical' if same else f'max |Δq| = {diff:.3e} rad'}")
        if not same:
            failures.append(f"{key}: the downstream build differs from the repository's ({diff} rad)")
if patched is not None:
    for key, inside in sorted(repo.items()):
        outside = patched.get(key)
        same = outside is not None and outside["joint_positions_rad"] == inside["joint_positions_rad"]
        print(f"  {key[0]}/{key[1]}: outside on the patched rapier3d vs inside: {'bit-identical' if same else 'DIFFERENT'}")
        if not same:
            failures.append(f"{key}: the downstream build on the patched rapier3d differs from the repository's")
if failures:
    print("test_downstream: FAILED\n  " + "\n  ".join(failures), file=sys.stderr)
    sys.exit(1)
PY

if [[ "${INHAND_SKIP_SDIST:-0}" != "1" ]]; then
  echo "test_downstream: the Python sdist, installed into a fresh venv outside the repository"
  build_env="$work/build-venv"
  "$python" -m venv "$build_env"
  "$build_env/bin/python" -m pip install --quiet --disable-pip-version-check "maturin>=1.9,<2"
  # From outside the repository too: its .cargo/config.toml must not reach the sdist.
  (cd "$work" && "$build_env/bin/maturin" sdist --manifest-path "$root/python/Cargo.toml" \
    --out "$work/sdist" > "$work/sdist.log" 2>&1) \
    || { cat "$work/sdist.log" >&2; exit 1; }
  sdist="$(ls "$work"/sdist/*.tar.gz)"
  user_env="$work/user-venv"
  "$python" -m venv "$user_env"
  # From /tmp: pip unpacks and builds the sdist outside the repository, as on a user's machine.
  (cd "$work" && "$user_env/bin/python" -m pip install --quiet --disable-pip-version-check "$sdist")
  (cd "$work" && "$user_env/bin/python" - <<'PY'
import numpy as np
import inhand
assert "rapier" in inhand.compiled_backends(), inhand.compiled_backends()
envs = inhand.make_vec("up@cube", backend="rapier", num_envs=2)
obs, info = envs.reset(seed=0)
for _ in range(5):
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))
print(f"  sdist {inhand.__file__}: stepped up@cube on rapier, obs {obs.shape}")
PY
  )
fi
echo "test_downstream: ok"
