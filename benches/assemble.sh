#!/usr/bin/env bash
# relight assemble against OpenCV on synthetic brackets of the shipped probes (film S-curve,
# 1% noise, 8 bits): 2 probes × (1 EV × 9 frames, 2 EV × 7 frames) × 3 seeds.
#
#   bash benches/assemble.sh          # needs python3 with numpy and opencv-python-headless
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q --example brackets
cargo build --release -q
dir=$(mktemp -d /tmp/relight-brackets.XXXXXX)
trap 'rm -rf "$dir"' EXIT
cases=()
for probe in city_512 forest_256; do
  for spec in "1 9" "2 7"; do
    set -- $spec
    for seed in 1 2 3; do
      c="$dir/${probe}_${1}ev_${2}f_s${seed}"
      target/release/examples/brackets "$c" "probes/$probe.hdr" "$1" "$2" "$seed"
      cases+=("$c")
    done
  done
done
python3 benches/assemble_opencv.py target/release/relight "${cases[@]}"
