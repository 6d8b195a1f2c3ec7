#!/usr/bin/env bash
# One shard of a relight render, as a task of a Slurm job array: task K of M renders samples
# K·N/M to (K+1)·N/M of every pixel into OUTDIR/part_K.rla. Submit with submit.sh, or:
#
#   sbatch --array=0-7 deploy/slurm/render_shards.sbatch OUTDIR [render flags...]
#
# A task that is preempted or requeued (SIGTERM) leaves its part partial; run again, it
# resumes from it, so the merged image stays bit-identical. RELIGHT names the binary
# (default: relight on PATH).
#SBATCH --job-name=relight-shard
#SBATCH --output=relight-shard_%A_%a.log
#SBATCH --requeue
#SBATCH --cpus-per-task=1
set -euo pipefail
out=$1
shift
k=${SLURM_ARRAY_TASK_ID:?run this as a job array task (sbatch --array=0-M)}
m=${SLURM_ARRAY_TASK_COUNT:?run this as a job array task}
# SLURM_ARRAY_TASK_COUNT is M only for an array that starts at 0 with step 1 (--array=0-M-1).
# --resume auto continues this task's own part if an earlier run of it left one.
exec "${RELIGHT:-relight}" render "$@" --threads "${SLURM_CPUS_PER_TASK:-0}" --quiet \
  --shard "$k/$m" -o "$out/part_$k.rla" --resume auto
