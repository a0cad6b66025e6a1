#!/usr/bin/env bash
# Opt-in setup of this checkout (idempotent; only package registries are contacted). Nothing
# here is needed to build or train with the default Rapier backend: a fresh clone builds
# against the rapier3d 0.36.1 published on crates.io.
#
#   ./scripts/setup.sh              the fast path: rapier3d 0.36.1 from crates.io with this
#                                   project's patches (scripts/fetch_rapier.sh), and libmujoco
#                                   3.17.0 from the PyPI wheel for the `mujoco` feature
#                                   (scripts/fetch_mujoco.sh); both sha256-pinned
#   ./scripts/setup.sh --published  undoes the Rapier patch: the published rapier3d again
#                                   (libmujoco stays)
#
# Either writes .cargo/config.toml (untracked): the directory of libmujoco for mujoco-rs, and
# with the patch its `[patch.crates-io]` plus INHAND_RAPIER_PATCHES, the patch series' digest,
# which backends/rapier/build.rs turns into the patched code path. `inhand bench` and
# `inhand compare` print which rapier3d a binary runs.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
mode="patched"
case "${1:-}" in
  "") ;;
  --published) mode="published" ;;
  -h|--help) sed -n '2,17p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
  *) echo "setup: unknown option '$1' (use --published to undo the Rapier patch)" >&2; exit 2 ;;
esac

patch_env=""
patch_table=""
if [[ "$mode" == "patched" ]]; then
  ./scripts/fetch_rapier.sh
  digest="$(cut -d' ' -f1 third_party/rapier3d-0.36.1/.inhand-patches)"
  patch_env="# The patch series of third_party/rapier3d-0.36.1 (backends/rapier/build.rs checks it
# against patches/ and turns on cfg(inhand_rapier_patched)).
INHAND_RAPIER_PATCHES = \"$digest\""
  patch_table="
# rapier3d 0.36.1 with this project's patches (patches/rapier3d-0.36.1/), laid out by
# scripts/fetch_rapier.sh.
[patch.crates-io]
rapier3d = { path = \"third_party/rapier3d-0.36.1\" }"
fi
./scripts/fetch_mujoco.sh

mkdir -p .cargo
tmp="$(mktemp .cargo/config.toml.XXXXXX)"
trap 'rm -f "$tmp"' EXIT
cat > "$tmp" <<TOML
# Written by scripts/setup.sh ($mode rapier3d); not tracked. Rewritten by each run of it:
# ./scripts/setup.sh --published builds against the published rapier3d again.
[env]
# mujoco-rs links against this directory (scripts/fetch_mujoco.sh).
MUJOCO_DYNAMIC_LINK_DIR = { value = "third_party/mujoco/lib", relative = true }
$patch_env
$patch_table
TOML
mv "$tmp" .cargo/config.toml
trap - EXIT
echo "setup: .cargo/config.toml written ($mode rapier3d)"
