#!/usr/bin/env bash
# Puts the shards of render_shards.sbatch together (run it after the array, with
# --dependency=afterok:ARRAY_JOB_ID, as submit.sh does):
#
#   sbatch --dependency=afterok:1234 deploy/slurm/merge.sbatch OUTDIR FINAL.exr
#SBATCH --job-name=relight-merge
#SBATCH --output=relight-merge_%j.log
#SBATCH --cpus-per-task=1
set -euo pipefail
out=$1
final=$2
exec "${RELIGHT:-relight}" merge "$out"/part_*.rla -o "$final"
