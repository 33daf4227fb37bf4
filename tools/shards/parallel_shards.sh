#!/usr/bin/env bash
# Render one scene in shards on several machines with GNU parallel over ssh, then merge.
#
#   tools/shards/parallel_shards.sh scenes/showcase.toml 1024 8 out/showcase host1,host2,host3
#
# Arguments: SCENE TOTAL_SPP SHARDS OUT [HOSTS]. Each shard renders an equal part of the
# sample range of every pixel (`verity render --samples START..END`); `verity merge` then
# combines them exactly. HOSTS is a comma-separated list for `parallel -S` (":" is this
# machine); without it the shards run here, one at a time per core group. Every host needs
# verity on its PATH and the scene (with its OBJ files) at the same path; --return brings
# each shard's EXR back.
set -euo pipefail

SCENE=${1:?usage: parallel_shards.sh SCENE TOTAL_SPP SHARDS OUT [HOSTS]}
TOTAL=${2:?}
N=${3:?}
OUT=${4:?}
HOSTS=${5:-:}
PER=$((TOTAL / N))

# The one-liner: shard k renders samples k*PER .. (k+1)*PER (the last one to TOTAL).
seq 0 $((N - 1)) | parallel -S "$HOSTS" --return "$OUT.shard-{}.exr" --cleanup \
    'verity render '"$SCENE"' --spp '"$TOTAL"' --quiet -o '"$OUT"'.shard-{} --samples $(({} * '"$PER"'))..$(({} == '"$N"' - 1 ? '"$TOTAL"' : ({} + 1) * '"$PER"'))'

files=()
for ((k = 0; k < N; k++)); do files+=("$OUT.shard-$k.exr"); done
verity merge "${files[@]}" -o "$OUT"
