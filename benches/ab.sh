#!/usr/bin/env bash
# A/B speed of two revisions of relight on the built-in demo, in one run on one machine:
#
#   bash benches/ab.sh [BASE_REV] [ROUNDS]      # default BASE_REV = HEAD~1, ROUNDS = 5
#
# Builds BASE_REV in a temporary git worktree and the working tree as they are (release),
# then alternates single-threaded renders of the demo (480×270, 16 spp) with each binary,
# ROUNDS times, and prints each run's samples/s and the ratio of the medians. Alternating
# cancels most of the drift of a shared, noisy machine.
set -euo pipefail
cd "$(dirname "$0")/.."
base=${1:-HEAD~1}
rounds=${2:-5}
wt=$(mktemp -d /tmp/relight-ab.XXXXXX)
trap 'git worktree remove --force "$wt" >/dev/null 2>&1 || true' EXIT
git worktree add --detach "$wt" "$base" >/dev/null 2>&1
(cd "$wt" && CARGO_TARGET_DIR="$PWD/../$(basename "$wt")-target" cargo build --release -q)
cargo build --release -q
a="$wt/../$(basename "$wt")-target/release/relight"
b=target/release/relight
run() { "$1" render --threads 1 --size 480x270 --spp 16 -o "$wt/out.exr" 2>&1 | sed -n 's/.* \([0-9.]*\) M samples\/s.*/\1/p'; }
sa=(); sb=()
for i in $(seq "$rounds"); do
  x=$(run "$a"); y=$(run "$b")
  echo "round $i: base $x, new $y M samples/s"
  sa+=("$x"); sb+=("$y")
done
python3 - "${sa[*]}" "${sb[*]}" <<'PY'
import statistics, sys
a = [float(x) for x in sys.argv[1].split()]; b = [float(x) for x in sys.argv[2].split()]
ma, mb = statistics.median(a), statistics.median(b)
print(f"median base {ma:.3f}, new {mb:.3f} M samples/s; new/base = {mb/ma:.3f}")
PY
rm -rf "$wt/../$(basename "$wt")-target"
