#!/usr/bin/env bash
# Render one scene as a Slurm job array: each task renders its own sample range of every
# pixel (`verity render --samples START..END`), and a last job merges the shards exactly
# (`verity merge`), as if one machine had rendered all the samples.
#
#   sbatch --array=0-15 tools/shards/slurm_array.sh scenes/showcase.toml 4096 out/showcase
#   # when every task has finished (or chain it: sbatch --dependency=afterok:JOBID ...):
#   MERGE=1 SHARDS=16 tools/shards/slurm_array.sh scenes/showcase.toml 4096 out/showcase
#
# Arguments: SCENE TOTAL_SPP OUT (OUT.exr and OUT.png are the merged result; the shards are
# OUT.shard-K.exr). The array size is the number of shards; TOTAL_SPP is split evenly
# (the last shard takes the remainder). Every shard must use the same scene file, spp,
# size and seed: merge refuses anything else, naming the difference.
#
# A task that hits the Slurm time limit gets SIGTERM: verity stops after its current pass
# and writes the samples it has (SampleCount tells), so a late shard still merges; rerun
# the missing range later with --samples and merge again.
#SBATCH --job-name=verity-shard
#SBATCH --cpus-per-task=8
#SBATCH --time=04:00:00
#SBATCH --output=verity-shard-%A_%a.log
set -euo pipefail

SCENE=${1:?usage: slurm_array.sh SCENE TOTAL_SPP OUT}
TOTAL=${2:?usage: slurm_array.sh SCENE TOTAL_SPP OUT}
OUT=${3:?usage: slurm_array.sh SCENE TOTAL_SPP OUT}
VERITY=${VERITY:-verity}

if [[ "${MERGE:-0}" == 1 ]]; then
    N=${SHARDS:?set SHARDS to the number of array tasks}
    files=()
    for ((k = 0; k < N; k++)); do files+=("$OUT.shard-$k.exr"); done
    exec "$VERITY" merge "${files[@]}" -o "$OUT"
fi

K=${SLURM_ARRAY_TASK_ID:?run this under sbatch --array=0-(N-1)}
N=${SLURM_ARRAY_TASK_COUNT:?run this under sbatch --array=0-(N-1)}
PER=$((TOTAL / N))
START=$((K * PER))
END=$((K == N - 1 ? TOTAL : START + PER))
mkdir -p "$(dirname "$OUT")"
exec "$VERITY" render "$SCENE" --spp "$TOTAL" --samples "$START..$END" \
    --threads "${SLURM_CPUS_PER_TASK:-1}" --quiet -o "$OUT.shard-$K"
