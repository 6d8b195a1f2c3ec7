#!/usr/bin/env python3
"""Embree 4 (PyPI `embreex`) on the triangles and rays that `examples/raybench.rs --export DIR`
wrote for a glTF scene or the demo:

    python3 benches/embree_scene.py DIR [--threads N] [--refs DIR]

DIR holds `mesh.f32` (9 little-endian floats per triangle, world space) and one `NAME.f32` per
ray set (origin and direction, 6 floats per ray). Timing and the binding-overhead baseline
are those of `$RELIGHT_REFS/embree_bench.py` (its `bench`, imported from there): best of 3
of the intersect call, and the same rays against a one-triangle scene they all miss. Prints
the same `RESULT` lines as that script, so `benches/embree.sh` builds one table from both.
"""
import argparse
import glob
import os
import sys

import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--refs", default=os.environ.get("RELIGHT_REFS"))
    a = ap.parse_args()
    if not a.refs:
        sys.exit("the reference renderers' scripts are needed: set RELIGHT_REFS or pass --refs DIR")
    sys.path.insert(0, a.refs)
    from embree_bench import bench  # noqa: E402  ($RELIGHT_REFS)
    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh

    V = np.fromfile(os.path.join(a.dir, "mesh.f32"), "<f4").reshape(-1, 3)
    F = np.arange(len(V), dtype=np.int32).reshape(-1, 3)
    print("mesh: %d triangles (unindexed)" % len(F))
    scene = rtcs.EmbreeScene()
    TriangleMesh(scene, V, F)
    scene.run(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32))  # commit (BVH build)
    base = rtcs.EmbreeScene()
    c = V.max(0) + 100
    TriangleMesh(base, np.array([c, c + [0.001, 0, 0], c + [0, 0.001, 0]], np.float32), np.array([[0, 1, 2]], np.int32))
    for path in sorted(glob.glob(os.path.join(a.dir, "*.f32"))):
        name = os.path.basename(path)[:-4]
        if name == "mesh":
            continue
        r = np.fromfile(path, "<f4").reshape(-1, 6)
        o, d = np.ascontiguousarray(r[:, :3]), np.ascontiguousarray(r[:, 3:])
        dt, nh, st = bench(scene, o, d, a.threads)
        db, _, _ = bench(base, o, d, a.threads)
        print("RESULT %s threads=%d rays=%d best_of_3=%.3fs  %.2f Mrays/s  hits=%d sum_t=%.6f  "
              "| binding overhead (1-tri miss scene) %.3fs -> net %.2f Mrays/s"
              % (name, a.threads, len(o), dt, len(o) / dt / 1e6, nh, st, db, len(o) / max(dt - db, 1e-9) / 1e6))


if __name__ == "__main__":
    main()
