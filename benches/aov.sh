#!/usr/bin/env bash
# The cost of the data passes: instructions per sample (valgrind's callgrind, repeatable
# whatever else the machine runs) of the built-in demo with and without --aov all, from the
# difference between two sample counts, so that loading and writing cancel out.
#
#   bash benches/aov.sh [SIZE]        # default 96x54; about 2 minutes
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
aov=$(($(count 12 --aov all) - $(count 4 --aov all)))
echo "| size | instructions per 8 spp, beauty | with --aov all | ratio |"
echo "|---|---|---|---|"
awk -v s="$size" -v b="$base" -v a="$aov" 'BEGIN { printf "| %s | %.1f M | %.1f M | %.3f |\n", s, b / 1e6, a / 1e6, a / b }'
