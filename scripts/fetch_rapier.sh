#!/usr/bin/env bash
# Prepares rapier3d 0.36.1 with this project's patches (patches/rapier3d-0.36.1/*.patch, our own
# changes in upstreamable form): the crate as published on crates.io (sha256-pinned; taken from
# cargo's download cache when it is there, else from crates.io), unpacked to
# third_party/rapier3d-0.36.1 and patched, with the patch series' digest in its .inhand-patches
# stamp. Run by scripts/setup.sh, which then points `.cargo/config.toml`'s `[patch.crates-io]`
# at that directory (the patched fast path; without it cargo builds the published crate).
# Idempotent: does nothing when the tree is there with the same patches.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
version="0.36.1"
crate_sha256="033e2edc815d61ab97bd74ed5d1cbea5ebe575218774a7cfedbd3551f0033317"
dest="$root/third_party/rapier3d-$version"
patch_dir="$root/patches/rapier3d-$version"

shopt -s nullglob
patches=("$patch_dir"/*.patch)
if [[ ${#patches[@]} -eq 0 ]]; then
  echo "fetch_rapier: no patches in $patch_dir" >&2
  exit 1
fi
stamp="$(cat "${patches[@]}" | sha256sum | cut -d' ' -f1) $crate_sha256"
if [[ -f "$dest/.inhand-patches" && "$(cat "$dest/.inhand-patches")" == "$stamp" ]]; then
  exit 0
fi

download_dir="$root/third_party/download"
mkdir -p "$download_dir"
crate="$download_dir/rapier3d-$version.crate"
if [[ ! -f "$crate" ]]; then
  cached=("${CARGO_HOME:-$HOME/.cargo}"/registry/cache/*/rapier3d-$version.crate)
  if [[ ${#cached[@]} -gt 0 ]]; then
    cp "${cached[0]}" "$crate.tmp"
  else
    curl --fail --silent --show-error --location --retry 3 \
      -o "$crate.tmp" "https://static.crates.io/crates/rapier3d/rapier3d-$version.crate"
  fi
  mv "$crate.tmp" "$crate"
fi
actual="$(sha256sum "$crate" | cut -d' ' -f1)"
if [[ "$actual" != "$crate_sha256" ]]; then
  echo "fetch_rapier: sha256 mismatch for $crate: got $actual, want $crate_sha256" >&2
  rm -f "$crate"
  exit 1
fi

# Unpack and patch beside the destination, then move it into place: an interrupted run never
# leaves a half-patched tree that cargo would build.
work="$(mktemp -d "$root/third_party/.rapier3d-$version.XXXXXX")"
trap 'rm -rf "$work"' EXIT
tar -xzf "$crate" -C "$work" --strip-components=1
for patch_file in "${patches[@]}"; do
  patch --quiet --forward --strip=1 --directory="$work" --input="$patch_file"
done
echo "$stamp" > "$work/.inhand-patches"
rm -rf "$dest"
mv "$work" "$dest"
trap - EXIT
echo "fetch_rapier: rapier3d $version with ${#patches[@]} patch(es) ready in $dest"
