#!/usr/bin/env bash
# Makes seed corpora for the fuzz targets from the shipped probes and scenes:
#   bash fuzz/seed.sh && RUSTC_BOOTSTRAP=1 cargo fuzz run TARGET -- -max_total_time=600
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q
r=target/release/relight
for t in pfm hdr exr probe gltf gltf_graph checkpoint cli; do mkdir -p fuzz/corpus/$t; done
$r convert probes/forest_256.hdr --to latlong --size 4 -o fuzz/corpus/pfm/a.pfm 2>/dev/null
$r convert probes/forest_256.hdr --to latlong --size 4 -o fuzz/corpus/hdr/a.hdr 2>/dev/null
$r convert probes/forest_256.hdr --to cross --size 4 -o fuzz/corpus/exr/cross.exr 2>/dev/null
$r convert probes/forest_256.hdr --to strip --size 4 -o fuzz/corpus/exr/strip.exr 2>/dev/null
cp fuzz/corpus/exr/*.exr fuzz/corpus/pfm/a.pfm fuzz/corpus/hdr/a.hdr fuzz/corpus/probe/
python3 - <<'PY'
import base64, struct
pos = struct.pack('<9f', 0,0,0, 1,0,0, 0,1,0) + struct.pack('<3H', 0, 1, 2) + b'\0\0'
uri = 'data:application/octet-stream;base64,' + base64.b64encode(pos).decode()
g = ('{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],'
     '"nodes":[{"mesh":0,"translation":[0,0,-1]}],"materials":[{"emissiveFactor":[1,1,1]}],'
     '"meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1,"material":0}]}],'
     '"accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]},'
     '{"bufferView":1,"componentType":5123,"count":3,"type":"SCALAR"}],'
     '"bufferViews":[{"buffer":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":6}],'
     '"buffers":[{"byteLength":44,"uri":"%s"}]}' % uri)
open('fuzz/corpus/gltf/triangle.gltf', 'w').write(g)
PY
$r render --size 4x4 --spp 8 --pass-spp 2 --time-limit 0 --quiet -o /tmp/relight-seed.exr 2>/dev/null
cp /tmp/relight-seed.exr.ckpt fuzz/corpus/checkpoint/a.ckpt
$r render --size 4x4 --spp 8 --shard 1/3 --region 1,1,3,4 --quiet -o fuzz/corpus/checkpoint/b.rla 2>/dev/null
# The checkpoint target's first byte picks its mode (0: raw bytes, 1: a sealed recipe, 2: headers).
printf '\x00' | cat - fuzz/corpus/checkpoint/a.ckpt > fuzz/corpus/checkpoint/raw_a && rm fuzz/corpus/checkpoint/a.ckpt
printf '\x00' | cat - fuzz/corpus/checkpoint/b.rla > fuzz/corpus/checkpoint/raw_b && rm fuzz/corpus/checkpoint/b.rla
printf '\x01\x02\x03\x05\x01\x01\x02\x03\x02\x03\x07\x02\x03' > fuzz/corpus/checkpoint/sealed
printf '\x02\x04\x04\x06\x05\x00\x02\x00\x01\x01\x02\x00\x01\x01\x02' > fuzz/corpus/checkpoint/headers
# The command-line target: verb, then flag and value picks.
printf '\x00\x00\x04\x00\x16\x01\x05' > fuzz/corpus/cli/render
printf '\x01\x28\x03\x00\x2e\x02\x0b' > fuzz/corpus/cli/convert
# The graph target reads any bytes as a recipe: a few seeds of each shape.
printf '\x03\x01\x01\x00\x02\x02\x00\x00\x01\x00' > fuzz/corpus/gltf_graph/tree
printf '\x02\x02\x01\x01\x00\x01\x00\x00\x00\x08\x00\x00' > fuzz/corpus/gltf_graph/dag
printf '\x04\x00\x00\x00\x03\x03\x03\x05\x05\x05\x05' > fuzz/corpus/gltf_graph/offsets
echo "seeds in fuzz/corpus"
