#!/usr/bin/env bash
# Regenerates reference/: one converged EXR per example scene, and reference/README.md,
# the manifest (scene, resolution, spp, time, relative standard error).
#
#   tools/make_references.sh            # all scenes (about 25 minutes on 2 cores; each at most 10)
#   tools/make_references.sh spot       # one scene
#
# References use seed 1000 so that the tests (seed 0) are independent of them. The sample
# counts below are what reaches about 1% relative standard error per pixel on the bright
# parts; reference/README.md says what each reached.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
verity="${CARGO_TARGET_DIR:-target}/release/verity"

# scene  spp  [extra flags]
list=(
  "distance_fog 2048"
  "gamma 2048"
  "gamma_linear 2048"
  "height_fog 4096"
  "spot 12288"
  "line_light 2048"
  "noise_fog 6144"
  "showcase 3072 --width 200 --height 112"
)

manifest=reference/README.md.tmp
{
  echo "# Reference images"
  echo
  echo "Made by \`tools/make_references.sh\` from the scenes in \`scenes/\` (seed 1000), and used by"
  echo "\`tests/it/reference.rs\`, which renders each scene at low spp and z-tests it against these with"
  echo "both variances. The relative standard error is that of each pixel mean (see"
  echo "\`film::Convergence\`: pixels darker than 1% of the image mean count against that floor)."
  echo
  echo "| scene | resolution | spp | time (s) | rel. std. error median | 99th pct | pixels <= 1% |"
  echo "|---|---|---|---|---|---|---|"
} > "$manifest"

for entry in "${list[@]}"; do
  read -r name spp extra <<< "$entry"
  if [ $# -gt 0 ] && [[ " $* " != *" $name "* ]]; then continue; fi
  log=$(mktemp)
  # shellcheck disable=SC2086
  "$verity" render "scenes/$name.toml" -o "reference/$name" --spp "$spp" --seed 1000 $extra 2>&1 | tee "$log"
  rm -f "reference/$name.png"
  res=$(grep -o '([0-9]*x[0-9]*' "$log" | tr -d '(')
  secs=$(grep -o '[0-9.]* s,' "$log" | tr -d ' s,')
  med=$(grep -o 'median [0-9.]*%' "$log" | grep -o '[0-9.]*%')
  p99=$(grep -o 'percentile [0-9.]*%' "$log" | grep -o '[0-9.]*%')
  within=$(grep -o '[0-9]*% of pixels' "$log" | grep -o '[0-9]*%')
  echo "| $name | $res | $spp | $secs | $med | $p99 | $within |" >> "$manifest"
  rm -f "$log"
done
{
  echo
  echo "Where the 99th percentile is above 1%, the pixels are those of fog lit by paths that pass"
  echo "close to a point or spot light after a bounce: the in-scattered radiance there is singular"
  echo "(it grows as 1/distance), so a few pixels converge slowly. The tests' z-scores use each"
  echo "pixel's own variance, so they stay honest there."
} >> "$manifest"
if [ $# -eq 0 ]; then mv "$manifest" reference/README.md; else rm -f "$manifest"; fi
du -ch reference/*.exr | tail -n 1
