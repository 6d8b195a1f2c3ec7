#!/usr/bin/env python3
"""The refs scenes (`$RELIGHT_REFS/scenes.py`) rendered by Mitsuba 3 on the same triangles that
relight traces, for `benches/mitsuba_e2e.py --mitsuba-geometry mesh`:

    python3 benches/mitsuba_mesh.py --scene sphere_diffuse --env ENV.exr --spp 64 --res 256x256
        --out out.exr [--refs DIR] [--variant llvm_ad_rgb|scalar_rgb] [--threads 2]
        [--max-depth 8] [--seed 0]

`$RELIGHT_REFS/mitsuba_render.py` gives Mitsuba its analytic `sphere` shape, while the GLB that
relight renders holds the scripts' 192x96 UV-sphere mesh. This driver builds the scene exactly as
`mitsuba_render.py` does (its own `build_scene_dict`: camera, environment, materials) and then
swaps each analytic sphere for a `ply` shape of that same mesh (`scenes.uv_sphere_mesh`, translated
to the sphere's centre as the GLB's node is, with its smooth vertex normals), so both renderers
intersect the same triangles. Planes stay Mitsuba `rectangle`s: two triangles either way.
Prints the same line as `mitsuba_render.py` ("... render_s=..").
"""
import argparse
import os
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))


def write_ply(path, P, N, F):
    head = ("ply\nformat binary_little_endian 1.0\nelement vertex %d\n"
            "property float x\nproperty float y\nproperty float z\n"
            "property float nx\nproperty float ny\nproperty float nz\n"
            "element face %d\nproperty list uchar int vertex_indices\nend_header\n" % (len(P), len(F)))
    faces = np.zeros(len(F), dtype=[("n", "u1"), ("i", "<i4", 3)])
    faces["n"] = 3
    faces["i"] = F
    with open(path, "wb") as f:
        f.write(head.encode())
        f.write(np.hstack([P, N]).astype("<f4").tobytes())
        f.write(faces.tobytes())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", required=True)
    ap.add_argument("--env", required=True)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--res", default="256x256")
    ap.add_argument("--out", required=True)
    ap.add_argument("--refs", default=os.environ.get("RELIGHT_REFS"))
    ap.add_argument("--max-depth", type=int, default=8)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    if not a.refs:
        sys.exit("the reference renderers' scripts are needed: set RELIGHT_REFS or pass --refs DIR")
    for need in (a.env, os.path.join(a.refs, "mitsuba_render.py")):
        if not os.path.exists(need):
            sys.exit("missing: %s" % need)
    sys.path.insert(0, a.refs)
    import mitsuba_render  # noqa: E402  (sets DRJIT_LIBLLVM_PATH as it does for itself)
    from mitsuba_demo import timed_render  # noqa: E402  (this folder)
    import scenes  # noqa: E402
    import drjit as dr
    import mitsuba as mi
    mi.set_variant(a.variant)
    dr.set_thread_count(a.threads)
    w, h = (int(v) for v in a.res.lower().split("x"))
    try:
        sc = scenes.get_scene(a.scene)
    except ValueError as e:
        sys.exit(str(e))
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="relight-mi-mesh-") as work:
        d = mitsuba_render.build_scene_dict(mi, sc, a.env, w, h, "path", a.max_depth, 0.0, "box")
        for k, o in enumerate(sc["objects"]):
            if o["kind"] != "sphere":
                continue
            p, n, i = scenes.uv_sphere_mesh(o["radius"], *o["seg"])
            P = np.array(p, np.float64).reshape(-1, 3) + np.array(o["center"])
            ply = os.path.join(work, "sphere%d.ply" % k)
            write_ply(ply, P, np.array(n).reshape(-1, 3), np.array(i).reshape(-1, 3))
            d["obj%d" % k] = {"type": "ply", "filename": ply, "bsdf": d["obj%d" % k]["bsdf"], "face_normals": False}
        scene = mi.load_dict(d)
        load = time.perf_counter() - t0
        img, render = timed_render(mi, dr, scene, a.spp, a.seed)
    mi.Bitmap(img).write(a.out)
    print("mitsuba %s variant=%s threads=%d scene=%s geometry=mesh spp=%d res=%dx%d load_s=%.3f render_s=%.3f "
          "wall_s=%.3f out=%s" % (mi.__version__, a.variant, dr.thread_count(), a.scene, a.spp, w, h, load, render,
                                  load + render, a.out))


if __name__ == "__main__":
    main()
