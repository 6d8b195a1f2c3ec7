#!/usr/bin/env bash
# Tests the Slurm scripts on a real, single-node Slurm cluster started on this machine:
# installs Slurm and MUNGE from Debian's packages when missing (slurm-wlm, munge; needs
# root), starts munged, slurmctld and slurmd configured in a temporary folder, then
#   1. renders a shipped scene as a 4-task job array of shards plus a dependent merge job,
#      requeueing one running task once (as a preemption would: SIGTERM, then the task runs
#      again and resumes its part), and checks the merged image against a one-machine render
#      bit for bit;
#   2. renders a 3-frame turntable as a job array of frames and checks each frame against
#      the same frame rendered on one machine;
# and stops the daemons it started. Where it cannot run (not root, no package), it says so
# loudly and exits 0; RELIGHT_REQUIRE_SLURM=1 makes that a failure.
#
#   bash deploy/slurm/test.sh            # builds target/release/relight first
set -euo pipefail
cd "$(dirname "$0")/../.."
repo=$(pwd)

skip() {
  echo "################################################################" >&2
  echo "## SKIPPED: the Slurm test cannot run here: $*" >&2
  echo "################################################################" >&2
  [ "${RELIGHT_REQUIRE_SLURM:-0}" = 1 ] && exit 1
  exit 0
}

[ "$(id -u)" = 0 ] || skip "it needs root (to install Slurm and run slurmd)"
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  echo "== installing slurm-wlm and munge from Debian's packages"
  export DEBIAN_FRONTEND=noninteractive
  apt-get install -y --no-install-recommends slurm-wlm munge >/dev/null 2>&1 ||
    { apt-get update >/dev/null 2>&1 && apt-get install -y --no-install-recommends slurm-wlm munge >/dev/null; } ||
    skip "apt-get could not install slurm-wlm and munge"
fi

cargo build --release -q
export RELIGHT="$repo/target/release/relight"

tmp=$(mktemp -d /tmp/relight-slurm.XXXXXX)
chmod 755 "$tmp"
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  sleep 1
  for p in "${pids[@]}"; do kill -9 "$p" 2>/dev/null || true; done
  rm -rf "$tmp"
}
trap cleanup EXIT

# MUNGE, on a socket of our own so that a munged already running is left alone.
mkdir -p "$tmp/munge"

key=/etc/munge/munge.key
[ -f "$key" ] || mungekey --create --keyfile="$key" >/dev/null
sock="$tmp/munge/munge.socket"
munged --socket="$sock" --pid-file="$tmp/munge/munged.pid" --log-file="$tmp/munge/munged.log" \
  --seed-file="$tmp/munge/munged.seed" --force
sleep 1
pids+=("$(cat "$tmp/munge/munged.pid")")

host=$(hostname -s)
cpus=$(nproc)
mem=$(awk '/MemTotal/ {print int($2 / 1024 * 0.8)}' /proc/meminfo)
mkdir -p "$tmp/state" "$tmp/spool" "$tmp/log"
export SLURM_CONF="$tmp/slurm.conf"
cat >"$SLURM_CONF" <<CONF
ClusterName=relight-test
SlurmctldHost=$host
SlurmUser=root
SlurmctldPort=16817
SlurmdPort=16818
AuthType=auth/munge
AuthInfo=socket=$sock
CredType=cred/munge
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/log/slurmctld.log
SlurmdLogFile=$tmp/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
JobRequeue=1
KillWait=10
InactiveLimit=0
MinJobAge=600
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
slurmctld -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"
sleep 2
pids+=("$(cat "$tmp/slurmctld.pid")" "$(cat "$tmp/slurmd.pid")")
for _ in $(seq 30); do
  sinfo -h -o %T 2>/dev/null | grep -qE '^(idle|mixed|allocated)' && break
  sleep 1
done
sinfo -h -o "%P %D %T %C" | sed 's/^/== node: partition nodes state cpus(A\/I\/O\/T): /'
sinfo -h -o %T | grep -qE '^(idle|mixed|allocated)' || { cat "$tmp/log/"*.log >&2; echo "error: the node did not come up" >&2; exit 1; }

state() { scontrol show job "$1" 2>/dev/null | grep -o 'JobState=[A-Z_]*' | head -1 | cut -d= -f2; }
wait_for() { # JOBID...: until none is pending or running
  for _ in $(seq 600); do
    local busy=0
    for j in "$@"; do
      case $(squeue -h -j "$j" -o %T 2>/dev/null | sort -u | tr '\n' ' ') in
      *PENDING* | *RUNNING* | *REQUEUED* | *CONFIGURING* | *COMPLETING*) busy=1 ;;
      esac
    done
    [ $busy = 0 ] && return 0
    sleep 1
  done
  echo "error: jobs $* did not finish in 10 minutes" >&2
  return 1
}

# 1. Shards and a dependent merge, with one task requeued while it runs.
scene=(--size 96x54 --spp 64 --pass-spp 2 --seed 7)
out="$tmp/shards"
mkdir -p "$out"
ids=$(bash deploy/slurm/submit.sh 4 "$out" "$out/final.pfm" "${scene[@]}")
echo "== $ids"
array=$(echo "$ids" | sed -n 's/^shards: job \([0-9]*\).*/\1/p')
merge=$(echo "$ids" | sed -n 's/.*merge: job \([0-9]*\)$/\1/p')
# Requeue task 1 once it has saved a pass: Slurm sends it SIGTERM, relight saves its part
# partial, and the task's next run resumes from it.
for _ in $(seq 300); do
  [ "$(squeue -h -j "${array}_1" -o %T 2>/dev/null)" = RUNNING ] && break
  sleep 0.2
done
sleep 2
scontrol requeue "${array}_1"
# Slurm holds a requeued job back for two minutes (its BeginTime); let it go at once.
scontrol update JobId="${array}_1" StartTime=now 2>/dev/null || true
echo "== requeued task ${array}_1 while it was running"
wait_for "$array" "$merge"
[ "$(state "$merge")" = COMPLETED ] || { cat "$out"/*.log >&2; echo "error: the merge job did not complete" >&2; exit 1; }
grep -h "resuming" "$out"/relight-shard_"${array}"_1.log ||
  { cat "$out"/*.log >&2; echo "error: the requeued task did not resume its part" >&2; exit 1; }
"$RELIGHT" render "${scene[@]}" --quiet -o "$tmp/one_machine.pfm" 2>/dev/null
# PFM has no header attributes (an EXR records the render time), so the bytes are the pixels.
cmp "$out/final.pfm" "$tmp/one_machine.pfm"
echo "== PASS: 4 shards on Slurm, one requeued mid-render, merged bit-identical to one machine"

# 2. A 3-frame turntable as a job array of frames.
frames="$tmp/frames"
mkdir -p "$frames"
ft=(--size 64x36 --spp 8 --turntable 40)
job=$(sbatch --parsable --array=0-2 --chdir="$frames" deploy/slurm/render_frames.sbatch "${ft[@]}" -o "$frames/f_####.png")
wait_for "$job"
"$RELIGHT" render "${ft[@]}" --frames 0..2 --quiet -o "$tmp/f_####.png" 2>/dev/null
for k in 0 1 2; do
  cmp "$frames/f_000$k.png" "$tmp/f_000$k.png"
done
echo "== PASS: a 3-frame turntable as a Slurm job array, each frame bit-identical to one machine"
