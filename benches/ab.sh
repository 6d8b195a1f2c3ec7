#!/usr/bin/env bash
# A/B speed of two revisions of relight on the built-in demo, in one run on one machine:
#
#   bash benches/ab.sh [BASE_REV] [ROUNDS] [NEW_REV]   # defaults HEAD~1, 5, the working tree
#
# Builds BASE_REV (and NEW_REV, if given) in temporary git worktrees, or else uses the working
# tree as it is (release),
# then alternates single-threaded renders of the demo (480×270, 16 spp) with each binary,
# ROUNDS times in ABBA order, and prints each run's samples/s and the ratio of the medians.
# Alternating cancels most of the drift of a shared, noisy machine; check the harness with an
# A/A run (the same revision twice) before trusting a ratio. AB_COUNT=instructions counts
# instructions under valgrind instead (deterministic; needs valgrind).
set -euo pipefail
cd "$(dirname "$0")/.."
base=${1:-HEAD~1}
rounds=${2:-5}
new=${3:-}
wt=$(mktemp -d /tmp/relight-ab.XXXXXX)
trap 'git worktree remove --force "$wt/a" >/dev/null 2>&1; git worktree remove --force "$wt/b" >/dev/null 2>&1; rm -rf "$wt"' EXIT
build() { # REV DIR -> path of REV's release binary (cached in /tmp by commit hash)
  local h; h=$(git rev-parse "$1")
  local bin="/tmp/relight-ab-bin/$h/relight"
  if [ ! -x "$bin" ]; then
    git worktree add --detach "$2" "$1" >/dev/null 2>&1
    (cd "$2" && CARGO_TARGET_DIR="$2/target" cargo build --release -q) >&2
    mkdir -p "$(dirname "$bin")" && cp "$2/target/release/relight" "$bin"
  fi
  echo "$bin"
}
a=$(build "$base" "$wt/a")
if [ -n "$new" ]; then
  b=$(build "$new" "$wt/b")
else
  cargo build --release -q
  b=target/release/relight
fi
if [ "${AB_COUNT:-}" = instructions ]; then
  # Deterministic alternative to wall time (a shared machine's A/A medians spread ±8%):
  # instructions executed by valgrind's callgrind for the render alone, i.e. 8 spp minus 1 spp
  # at 240×135, which subtracts loading and the BVH build.
  ir() { valgrind --tool=callgrind --callgrind-out-file=/dev/null "$1" render --threads 1 --size 240x135 \
           --spp "$2" --quiet -o "$wt/out.exr" 2>&1 | sed -n 's/.*Collected : \([0-9]*\).*/\1/p'; }
  ia=$(( $(ir "$a" 8) - $(ir "$a" 1) )); ib=$(( $(ir "$b" 8) - $(ir "$b" 1) ))
  python3 -c "print(f'render instructions (7 spp, 240x135): base {$ia/1e6:.1f} M, new {$ib/1e6:.1f} M; new/base = {$ib/$ia:.4f}')"
  exit 0
fi
run() { "$1" render --threads 1 --size 480x270 --spp 16 -o "$wt/out.exr" 2>&1 | sed -n 's/.* \([0-9.]*\) M samples\/s.*/\1/p'; }
sa=(); sb=()
for i in $(seq "$rounds"); do
  # ABBA order: whichever runs second in a pair is measurably slower on this machine (an A/A
  # test with a fixed order gave 0.92), so the order alternates.
  if [ $((i % 2)) -eq 1 ]; then x=$(run "$a"); y=$(run "$b"); else y=$(run "$b"); x=$(run "$a"); fi
  echo "round $i: base $x, new $y M samples/s"
  sa+=("$x"); sb+=("$y")
done
python3 - "${sa[*]}" "${sb[*]}" <<'PY'
import statistics, sys
a = [float(x) for x in sys.argv[1].split()]; b = [float(x) for x in sys.argv[2].split()]
ma, mb = statistics.median(a), statistics.median(b)
print(f"median base {ma:.3f}, new {mb:.3f} M samples/s; new/base = {mb/ma:.3f}")
PY
