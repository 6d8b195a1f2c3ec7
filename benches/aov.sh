#!/usr/bin/env bash
# The cost of the passes: instructions per sample (valgrind's callgrind, repeatable whatever
# else the machine runs) of the built-in demo without passes, with the data passes and with
# --aov all, from the difference between two sample counts, so that loading and writing
# cancel out.
#
#   bash benches/aov.sh [SIZE]        # default 96x54; about 3 minutes
set -euo pipefail
cd "$(dirname "$0")/.."
size=${1:-96x54}
command -v valgrind >/dev/null || { echo "error: needs valgrind (Debian package valgrind)" >&2; exit 1; }
cargo build --release -q
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
count() {
  valgrind --tool=callgrind --callgrind-out-file="$tmp/cg" target/release/relight render \
    --size "$size" --spp "$1" --threads 1 --quiet "${@:2}" -o "$tmp/o.exr" 2>&1 |
    sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}
base=$(($(count 12) - $(count 4)))
data=$(($(count 12 --aov albedo,normal,position,depth,alpha) - $(count 4 --aov albedo,normal,position,depth,alpha)))
all=$(($(count 12 --aov all) - $(count 4 --aov all)))
echo "| size | instructions per 8 spp, beauty | data passes | ratio | --aov all (data and 7 light passes) | ratio |"
echo "|---|---|---|---|---|---|"
awk -v s="$size" -v b="$base" -v d="$data" -v a="$all" \
  'BEGIN { printf "| %s | %.1f M | %.1f M | %.3f | %.1f M | %.3f |\n", s, b / 1e6, d / 1e6, d / b, a / 1e6, a / b }'
