#!/usr/bin/env bash
# Submits a relight render as M shards and a merge that runs once every shard has succeeded:
#
#   bash deploy/slurm/submit.sh M OUTDIR FINAL.exr [render flags...]
#   bash deploy/slurm/submit.sh 16 /scratch/helmet helmet.exr helmet.glb --probe garden.hdr --size 3840x2160 --spp 4096
#
# Prints the two job ids. Extra sbatch options (partition, account, time) go in SBATCH_*
# environment variables, which sbatch reads (e.g. SBATCH_PARTITION=cpu).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
m=$1 out=$2 final=$3
shift 3
mkdir -p "$out"
array=$(sbatch --parsable --array=0-$((m - 1)) --chdir="$out" "$here/render_shards.sbatch" "$out" "$@")
merge=$(sbatch --parsable --dependency=afterok:"$array" --chdir="$out" "$here/merge.sbatch" "$out" "$final")
echo "shards: job $array (array 0-$((m - 1))); merge: job $merge"
