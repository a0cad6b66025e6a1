#!/usr/bin/env bash
# Fetches libmujoco 3.17.0 from the PyPI wheel (the only registry this project may use),
# checks its sha256, and lays it out for mujoco-rs:
#   third_party/mujoco/lib/libmujoco.so.3.17.0  and the unversioned symlink libmujoco.so
# Idempotent: does nothing when the library is already there with the right hash.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
lib_dir="$root/third_party/mujoco/lib"
wheel="mujoco-3.17.0-cp311-cp311-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl"
wheel_sha256="d66928d86a2d1b601bbaa4dc11db50214d17d5301bb8afd84721313b67ff0874"
so_name="libmujoco.so.3.17.0"

if [[ -f "$lib_dir/$so_name" && -L "$lib_dir/libmujoco.so" && -f "$lib_dir/.wheel_sha256" ]] \
   && [[ "$(cat "$lib_dir/.wheel_sha256")" == "$wheel_sha256" ]]; then
  exit 0
fi

python="$(command -v python3 || command -v python)" || { echo "fetch_mujoco: python3 is required" >&2; exit 1; }
download_dir="$root/third_party/mujoco/download"
mkdir -p "$download_dir" "$lib_dir"
if [[ ! -f "$download_dir/$wheel" ]]; then
  "$python" -m pip download --quiet --no-deps --only-binary=:all: \
    --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 \
    --python-version 3.11 --implementation cp --abi cp311 \
    -d "$download_dir" "mujoco==3.17.0"
fi
actual="$(sha256sum "$download_dir/$wheel" | cut -d' ' -f1)"
if [[ "$actual" != "$wheel_sha256" ]]; then
  echo "fetch_mujoco: sha256 mismatch for $wheel: got $actual, want $wheel_sha256" >&2
  rm -f "$download_dir/$wheel"
  exit 1
fi
"$python" - "$download_dir/$wheel" "$lib_dir" "$so_name" <<'PY'
import os, sys, zipfile, tempfile
wheel, lib_dir, so_name = sys.argv[1:]
with zipfile.ZipFile(wheel) as z:
    data = z.read(f"mujoco/{so_name}")
# Atomic write: a kill mid-extraction never leaves a truncated library behind.
fd, tmp = tempfile.mkstemp(dir=lib_dir)
with os.fdopen(fd, "wb") as f:
    f.write(data)
os.chmod(tmp, 0o755)
os.replace(tmp, os.path.join(lib_dir, so_name))
PY
ln -sfn "$so_name" "$lib_dir/libmujoco.so"
echo "$wheel_sha256" > "$lib_dir/.wheel_sha256"
echo "fetch_mujoco: libmujoco 3.17.0 ready in $lib_dir"
