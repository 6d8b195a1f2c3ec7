#!/usr/bin/env bash
# One frame of a relight animation, as a task of a Slurm job array: task K renders frame K
# (give -o with #### for the frame number, and the per-frame change, e.g. --turntable 3):
#
#   sbatch --array=0-119 deploy/slurm/render_frames.sbatch model.glb --probe place.hdr --turntable 3 -o out/frame_####.png
#
# A preempted frame leaves its checkpoint (out/frame_K.png.ckpt); run again, the task
# resumes from it (--resume auto).
#SBATCH --job-name=relight-frame
#SBATCH --output=relight-frame_%A_%a.log
#SBATCH --requeue
#SBATCH --cpus-per-task=1
set -euo pipefail
k=${SLURM_ARRAY_TASK_ID:?run this as a job array task (sbatch --array=A-B)}
exec "${RELIGHT:-relight}" render "$@" --threads "${SLURM_CPUS_PER_TASK:-0}" --quiet --frame "$k" --resume auto
