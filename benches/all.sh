#!/usr/bin/env bash
# Regenerates every table of BENCHMARKS.md, in its order, into one log:
#
#   RELIGHT_REFS=DIR RELIGHT_DATA=DIR bash benches/all.sh [OUT_DIR]     # default bench-out/
#
# RELIGHT_REFS is the folder of the reference renderers' scripts (scenes.py, mitsuba_render.py,
# embree_bench.py, exrio.py, prep_env.py); RELIGHT_DATA the real-data folder (probes and
# models, with MANIFEST.md). Needs, besides the Rust toolchain:
#   pip install embreex numpy mitsuba==3.9.1 OpenEXR    and Debian's libllvm19 (llvm_ad_rgb)
# Every figure is a ratio against a baseline measured in the same run. On a machine that
# gives about one core this takes several hours, the end-to-end part most of it; each part
# can be run alone with the command printed before it.
set -euo pipefail
cd "$(dirname "$0")/.."
: "${RELIGHT_REFS:?set RELIGHT_REFS to the reference renderers' scripts folder}"
: "${RELIGHT_DATA:?set RELIGHT_DATA to the real-data folder}"
export RELIGHT_REFS RELIGHT_DATA
out=${1:-bench-out}
mkdir -p "$out"
log="$out/benchmarks.log"
: >"$log"
step() {
  echo "== $*" | tee -a "$log"
  "$@" 2>&1 | tee -a "$log"
}
{
  echo "commit $(git rev-parse --short HEAD), $(date -u +%Y-%m-%d)"
  lscpu | grep -E 'Model name|^CPU\(s\)|Flags' | sed 's/\(Flags:\).*\(avx512f\).*/\1 ... \2 .../'
} | tee -a "$log"
cargo build --release -q

# 1. Ray kernel and memory against Embree 4 (one core, then two threads).
step bash benches/embree.sh 1
step bash benches/embree.sh 2
# 2. Environment sampling and probe conversion; the Sobol sampler against sobol_burley.
step cargo bench --bench probe
step cargo bench --bench sampler
# 3. Renderer throughput (demo and FlightHelmet).
step cargo bench --bench render
# 4. End to end against Mitsuba 3, the same triangles, at three error levels, one core and
#    two threads (the second pass re-times relight's seed 0 and reuses the other images).
e2e=(python3 benches/mitsuba_e2e.py --mitsuba-geometry mesh --keep "$out/e2e")
for threads in 1 all; do
  reuse=()
  [ "$threads" = all ] && reuse=(--reuse-mitsuba --reuse-relight)
  step "${e2e[@]}" --threads "$threads" "${reuse[@]}" --scenes sphere_diffuse,sphere_rough_metal \
    --seeds 8 --spp 4,16,64 --relight-spp 1,2,4
  step "${e2e[@]}" --threads "$threads" "${reuse[@]}" --scenes plane_and_sphere,demo \
    --seeds 32 --demo-seeds 48 --spp 4,16,64 --relight-spp 1,2,4,8
  step "${e2e[@]}" --threads "$threads" "${reuse[@]}" --scenes sphere_diffuse,sphere_rough_metal \
    --seeds 8 --spp 16,64,256 --relight-spp 1,2,4
  step "${e2e[@]}" --threads "$threads" "${reuse[@]}" --scenes plane_and_sphere,demo \
    --seeds 32 --demo-seeds 48 --spp 16,64,256 --relight-spp 2,4,8
  step "${e2e[@]}" --threads "$threads" "${reuse[@]}" --scenes plane_and_sphere,demo \
    --seeds 8 --demo-seeds 8 --spp 64,256,1024 --relight-spp 4,8,16,32
done
# 5. relight assemble against OpenCV on synthetic brackets.
step bash benches/assemble.sh
# 6. Shards: their total cost against one render, and merging a 4K image.
step bash benches/shards.sh 4
# 7. The data passes' cost per sample (instruction counts).
step bash benches/aov.sh
echo "wrote $log"
