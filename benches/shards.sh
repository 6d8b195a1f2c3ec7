#!/usr/bin/env bash
# What cutting a render into shards costs, and what merging costs:
#
#   bash benches/shards.sh [M] [SCENE]      # default 4 shards of scenes/materials.glb
#
# 1. CPU time (user + system) of one render against the total of M shards of it (480×270,
#    64 spp, one thread each), and the fixed cost every task pays (loading the scene and the
#    probe, building the BVH and the light's distributions, aiming the caustics: the CPU time
#    of the same command at 1 spp on 8×8 pixels).
# 2. The merge of a 4K image (3840×2160) from M shards: wall time and peak memory (the parts
#    are rendered cheaply, since the merge does not depend on what they hold).
# Checks that the merged image is the single render's, byte for byte.
set -euo pipefail
cd "$(dirname "$0")/.."
m=${1:-4}
scene=${2:-scenes/materials.glb}
cargo build --release -q
r=target/release/relight
t=$(mktemp -d /tmp/relight-shards.XXXXXX)
trap 'rm -rf "$t"' EXIT
cpu() { # COMMAND...: prints "user+sys seconds" and "peak RSS MiB" of it
  /usr/bin/time -f "%U %S %M %e" -o "$t/time" "$@" >/dev/null 2>&1
  awk '{printf "%.3f %.1f %.3f\n", $1 + $2, $3 / 1024, $4}' "$t/time"
}
base=(render "$scene" --size 480x270 --spp 64 --threads 1 --quiet)
read -r one _ _ < <(cpu "$r" "${base[@]}" -o "$t/one.exr")
fixed=$(cpu "$r" render "$scene" --size 8x8 --spp 1 --threads 1 --quiet -o "$t/fixed.exr" | cut -d' ' -f1)
total=0
for ((k = 0; k < m; k++)); do
  read -r c _ _ < <(cpu "$r" "${base[@]}" --shard "$k/$m" -o "$t/p$k.rla")
  total=$(python3 -c "print($total + $c)")
done
"$r" merge "$t"/p*.rla -o "$t/merged.exr" 2>/dev/null
cmp "$t/one.exr" "$t/merged.exr"
python3 - "$one" "$total" "$fixed" "$m" <<'PY'
import sys
one, total, fixed, m = float(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
print(f"one render {one:.2f} s CPU; {m} shards {total:.2f} s CPU in all = {total / one:.3f}x; "
      f"fixed cost per task {fixed:.2f} s ({m} x {fixed:.2f} = {m * fixed:.2f} s); merged image identical")
PY
cheap=(render "$scene" --size 3840x2160 --spp "$m" --max-depth 1 --photons 0 --split 1 --threads 2 --quiet)
for ((k = 0; k < m; k++)); do
  "$r" "${cheap[@]}" --shard "$k/$m" -o "$t/big$k.rla" 2>/dev/null
done
read -r _ rss wall < <(cpu "$r" merge "$t"/big*.rla -o "$t/big.exr")
size=$(du -m "$t/big0.rla" | cut -f1)
echo "merge of 3840x2160 from $m parts ($size MiB each): $wall s wall, peak RSS $rss MiB"
