#!/usr/bin/env bash
# relight's ray kernel against Embree 4 on the same mesh and rays, in one run:
#
#   bash benches/embree.sh [THREADS]            # default 1
#
# Needs $RELIGHT_REFS (the reference scripts: the Embree script and its ray recipe) and
# `pip install embreex numpy`.
# Writes the displaced level-8 icosphere (1,310,720 triangles) with the script, runs Embree,
# then examples/raybench on the same PLY, and prints both RESULT lines and the ratios (with
# relight's rays also one by one, where raybench traces them in packets or streams).
# Then the same for the demo scene and, when $RELIGHT_DATA is set, its largest model
# (FlightHelmet): raybench exports the scene's triangles and rays, benches/embree_scene.py
# runs Embree on them. Last, a memory table: relight's BVH and mesh per triangle (raybench's
# MEMORY line) against the bytes Embree itself reports holding after its build
# (benches/embree_memory.py) plus the scene's glTF vertex and index data.
set -euo pipefail
cd "$(dirname "$0")/.."
threads=${1:-1}
refs=$(cd "${RELIGHT_REFS:?set RELIGHT_REFS to the reference scripts folder}" && pwd)
work=$(mktemp -d /tmp/relight-embree.XXXXXX)
trap 'rm -rf "$work"' EXIT
cp -r "$refs" "$work/refs"
mkdir -p "$work/refs/out"
cargo build --release -q --example raybench
python3 "$work/refs/embree_bench.py" --level 8 --threads "$threads" --write-mesh | tee "$work/embree.txt"
./target/release/examples/raybench "$work/refs/out/bench_mesh.ply.gz" --threads "$threads" | tee "$work/relight.txt"
python3 benches/embree_memory.py "$work/refs/out/bench_mesh.ply.gz" | tee -a "$work/embree.txt"
table() {
  python3 - "$1" "$2" "$3" <<'PY'
import re, sys
emb = {}
for l in open(sys.argv[1]):
    m = re.match(r"RESULT (\S+) threads=\d+ rays=\d+ best_of_3=\S+\s+([\d.]+) Mrays/s\s+hits=(\d+).*net ([\d.]+) Mrays/s", l)
    if m:
        emb[m[1]] = (float(m[2]), int(m[3]), float(m[4]))
print("\n%s\n\n| ray set" % sys.argv[3] + " | Embree Mrays/s (net of binding) | relight closest / occlusion Mrays/s | ratio closest (vs net) | relight one by one: closest Mrays/s, ratio (vs net) | hits Embree / relight |")
print("|---|---|---|---|---|---|")
# The RESULT line's closest rays go in packets (PACKET line) or streams (STREAM line) where
# raybench uses them; those lines give the same rays one by one, from the same run.
single = {}
for l in open(sys.argv[2]):
    m = re.match(r"(?:PACKET (\S+): one by one|STREAM (\S+): closest one by one) \S+ ([\d.]+) Mrays/s", l)
    if m:
        single[m[1] or m[2]] = float(m[3])
for l in open(sys.argv[2]):
    m = re.match(r"RESULT (\S+) threads=\d+ rays=\d+ closest \S+ ([\d.]+) Mrays/s hits=(\d+).*occlusion \S+ ([\d.]+) Mrays/s", l)
    if m and m[1] in emb:
        e = emb[m[1]]
        r = float(m[2])
        s1 = single.get(m[1], r)
        print(f"| {m[1]} | {e[0]:.2f} ({e[2]:.2f}) | {r:.2f} / {float(m[4]):.2f} | {r/e[0]:.2f} ({r/e[2]:.2f}) "
              f"| {s1:.2f}, {s1/e[0]:.2f} ({s1/e[2]:.2f}) | {e[1]} / {m[3]} |")
PY
}
scenes=("icosphere:")
for s in demo "${RELIGHT_DATA:-/nonexistent}/models/FlightHelmet/FlightHelmet.gltf"; do
  if [ "$s" = demo ] || [ -f "$s" ]; then
    name=$(basename "$s" | sed 's/\..*//')
    ./target/release/examples/raybench "$s" --threads "$threads" --export "$work/$name" | tee "$work/$name.relight.txt"
    python3 benches/embree_scene.py "$work/$name" --threads "$threads" --refs "$work/refs" | tee "$work/$name.embree.txt"
    python3 benches/embree_memory.py "$work/$name" | tee -a "$work/$name.embree.txt"
    scenes+=("$name:$work/$name.embree.txt:$work/$name.relight.txt")
  fi
done
table "$work/embree.txt" "$work/relight.txt" "icosphere (1,310,720 triangles)"
for e in "${scenes[@]:1}"; do
  IFS=: read -r name emb rel <<<"$e"
  table "$emb" "$rel" "$name"
done
memory() {
  python3 - "$@" <<'PY'
import re, sys
print("\nmemory, bytes per triangle\n")
print("| scene | relight BVH + mesh = total | Embree (its own count) + glTF data = total | ratio |")
print("|---|---|---|---|")
args = sys.argv[1:]
for name, emb, rel in zip(args[::3], args[1::3], args[2::3]):
    e = next(re.search(r"embree_bytes=\d+\s+([\d.]+) B/triangle", l) for l in open(emb) if l.startswith("MEMORY"))
    r = next(re.search(r"bvh=([\d.]+) mesh=([\d.]+) total=([\d.]+) B/triangle \| glTF data ([\d.]+)", l)
             for l in open(rel) if l.startswith("MEMORY"))
    eb, g = float(e[1]), float(r[4])
    print(f"| {name} | {r[1]} + {r[2]} = {r[3]} | {eb:.1f} + {g:.1f} = {eb + g:.1f} | {float(r[3]) / (eb + g):.2f} |")
PY
}
margs=(icosphere "$work/embree.txt" "$work/relight.txt")
for e in "${scenes[@]:1}"; do
  IFS=: read -r name emb rel <<<"$e"
  margs+=("$name" "$emb" "$rel")
done
memory "${margs[@]}"
