#!/usr/bin/env bash
# Regenerates docs/gallery/: for each example scene, `verity validate` at a moderate spp,
# the side-by-side image of the whole model (ground truth | raster model | heatmap) and
# the report's rows, collected in docs/gallery/gallery.md for the README.
#
#   tools/make_gallery.sh [SPP]      # default 256 spp; a few minutes on 2 cores
set -euo pipefail
cd "$(dirname "$0")/.."
spp=${1:-256}
cargo build --release --quiet
verity="${CARGO_TARGET_DIR:-target}/release/verity"
out=docs/gallery
mkdir -p "$out"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
md="$out/gallery.md"
# Written aside and moved into place at the end: a run that fails (a validate error,
# under set -e) leaves the gallery as it was.
: > "$tmp/gallery.md"
for name in distance_fog gamma height_fog spot line_light noise_fog showcase; do
  extra=()
  [ "$name" = showcase ] && extra=(--width 200 --height 112)
  "$verity" validate "scenes/$name.toml" -o "$tmp/$name" --spp "$spp" "${extra[@]}" > "$tmp/$name.txt" 2>/dev/null
  cp "$tmp/$name/01-whole.png" "$out/$name.png"
  {
    echo "### $name"
    echo
    head -n 1 "scenes/$name.toml" | sed 's/^# //'
    echo
    echo "![$name: ground truth, raster model, error](docs/gallery/$name.png)"
    echo
    grep '^|' "$tmp/$name.txt" | sed 's/ [0-9][0-9]-[a-z0-9-]*\.png |$/ |/' | cut -d'|' -f1-9 | sed 's/$/|/'
    echo
  } >> "$tmp/gallery.md"
done
mv "$tmp/gallery.md" "$md"
echo "wrote $md"
