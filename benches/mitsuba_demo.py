#!/usr/bin/env python3
"""relight's demo scene (`scenes/demo.glb`) rendered by Mitsuba 3, for `benches/mitsuba_e2e.py`:

    python3 benches/mitsuba_demo.py --env ENV.exr --spp 64 --res 256x144 --out out.exr
        [--glb scenes/demo.glb] [--variant llvm_ad_rgb|scalar_rgb] [--threads 2] [--max-depth 8]

The same command line and output line ("... render_s=..") as `$RELIGHT_REFS/mitsuba_render.py`,
whose conventions it follows: the lat-long map is turned to glTF's orientation by
to_world = rotate(+Y, 90°), the glTF camera becomes a Mitsuba sensor by M · diag(-1, 1, -1),
and metallic-roughness materials become `principled` (specular 0.5, i.e. F0 = 0.04, no tint,
sheen or clearcoat).

The scene is read from the GLB itself: every node of the demo has an identity transform, so its
meshes are already in world space. Each mesh is written as a binary PLY with normals and UVs
(glTF's v grows down the image, as Mitsuba's bitmap lookup does, so UVs are kept as they are).
The base-colour texture is decoded to linear RGB and multiplied by the material's factor into an
EXR (Mitsuba's `principled` takes one texture). The emitter's emissive factor × strength is an
`area` emitter on its mesh, one-sided like the glTF material.
"""
import argparse
import json
import math
import os
import struct
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))

if "DRJIT_LIBLLVM_PATH" not in os.environ:  # as mitsuba_render.py: LLVM 19, not Debian's 15
    for cand in ("/usr/lib/x86_64-linux-gnu/libLLVM-19.so", "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1"):
        if os.path.exists(cand):
            os.environ["DRJIT_LIBLLVM_PATH"] = cand
            break


def read_glb(path):
    b = open(path, "rb").read()
    if b[:4] != b"glTF":
        sys.exit("%s: not a GLB file" % path)
    jlen = struct.unpack_from("<I", b, 12)[0]
    doc = json.loads(b[20:20 + jlen])
    bin_off = 20 + jlen + 8
    return doc, b[bin_off:]


def accessor(doc, blob, i):
    a = doc["accessors"][i]
    v = doc["bufferViews"][a["bufferView"]]
    dtype = {5126: "<f4", 5125: "<u4", 5123: "<u2", 5121: "u1"}[a["componentType"]]
    n = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[a["type"]]
    off = v.get("byteOffset", 0) + a.get("byteOffset", 0)
    return np.frombuffer(blob, dtype, a["count"] * n, off).reshape(a["count"], n)


def write_ply(path, P, N, UV, F):
    head = ("ply\nformat binary_little_endian 1.0\nelement vertex %d\n"
            "property float x\nproperty float y\nproperty float z\n"
            "property float nx\nproperty float ny\nproperty float nz\n"
            "property float u\nproperty float v\n"
            "element face %d\nproperty list uchar int vertex_indices\nend_header\n" % (len(P), len(F)))
    verts = np.hstack([P, N, UV]).astype("<f4")
    faces = np.zeros(len(F), dtype=[("n", "u1"), ("i", "<i4", 3)])
    faces["n"] = 3
    faces["i"] = F
    with open(path, "wb") as f:
        f.write(head.encode())
        f.write(verts.tobytes())
        f.write(faces.tobytes())


def quat_matrix(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def build(mi, doc, blob, env, w, h, max_depth, work):
    T = mi.ScalarTransform4f
    d = {"type": "scene", "integrator": {"type": "path", "max_depth": max_depth},
         "env": {"type": "envmap", "filename": env, "to_world": T().rotate([0, 1, 0], 90.0)}}
    textures = {}

    def texture(k, factor):
        key = (k, tuple(factor))
        if key not in textures:
            img = doc["images"][doc["textures"][k]["source"]]
            v = doc["bufferViews"][img["bufferView"]]
            png = os.path.join(work, "tex%d.png" % k)
            with open(png, "wb") as f:
                f.write(blob[v.get("byteOffset", 0):v.get("byteOffset", 0) + v["byteLength"]])
            bmp = mi.Bitmap(png).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False)
            lin = np.array(bmp) * np.array(factor[:3], np.float32)
            exr = os.path.join(work, "tex%d_%d.exr" % (k, len(textures)))
            mi.Bitmap(lin.astype(np.float32)).write(exr)
            textures[key] = exr
        return {"type": "bitmap", "filename": textures[key], "raw": True, "filter_type": "bilinear",
                "wrap_mode": "repeat"}

    for n, node in enumerate(doc["nodes"]):
        if "camera" in node:
            cam = doc["cameras"][node["camera"]]["perspective"]
            M = np.eye(4)
            M[:3, :3] = quat_matrix(node.get("rotation", [0, 0, 0, 1]))
            M[:3, 3] = node.get("translation", [0, 0, 0])
            M = M @ np.diag([-1.0, 1.0, -1.0, 1.0])
            d["sensor"] = {"type": "perspective", "fov": math.degrees(cam["yfov"]), "fov_axis": "y",
                           "near_clip": cam.get("znear", 0.01), "far_clip": 1000.0, "to_world": T(M.tolist()),
                           "film": {"type": "hdrfilm", "width": w, "height": h, "pixel_format": "rgb",
                                    "rfilter": {"type": "box"}}}
            continue
        if any(k in node for k in ("matrix", "rotation", "scale", "translation")):
            sys.exit("node %d has a transform; this exporter expects the demo's world-space meshes" % n)
        for p_i, prim in enumerate(doc["meshes"][node["mesh"]]["primitives"]):
            at = prim["attributes"]
            P = accessor(doc, blob, at["POSITION"])
            N = accessor(doc, blob, at["NORMAL"])
            UV = accessor(doc, blob, at["TEXCOORD_0"])
            F = accessor(doc, blob, prim["indices"]).reshape(-1, 3)
            ply = os.path.join(work, "mesh%d_%d.ply" % (n, p_i))
            write_ply(ply, P, N, UV, F)
            m = doc["materials"][prim["material"]]
            pbr = m.get("pbrMetallicRoughness", {})
            factor = pbr.get("baseColorFactor", [1, 1, 1, 1])
            if "baseColorTexture" in pbr:
                base = texture(pbr["baseColorTexture"]["index"], factor)
            else:
                base = {"type": "rgb", "value": factor[:3]}
            bsdf = {"type": "principled", "base_color": base, "metallic": pbr.get("metallicFactor", 1.0),
                    "roughness": pbr.get("roughnessFactor", 1.0), "specular": 0.5, "spec_tint": 0.0,
                    "anisotropic": 0.0, "sheen": 0.0, "clearcoat": 0.0, "spec_trans": 0.0}
            shape = {"type": "ply", "filename": ply, "bsdf": bsdf, "face_normals": False}
            e = m.get("emissiveFactor")
            if e and max(e) > 0:
                s = m.get("extensions", {}).get("KHR_materials_emissive_strength", {}).get("emissiveStrength", 1.0)
                shape["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": [c * s for c in e]}}
                shape["bsdf"] = {"type": "diffuse", "reflectance": {"type": "rgb", "value": factor[:3]}}
            d["shape%d_%d" % (n, p_i)] = shape
    return d


def timed_render(mi, dr, scene, spp, seed):
    """`mi.render` of `scene`, waited for; returns the image and the seconds it took."""
    t = time.perf_counter()
    img = mi.render(scene, spp=spp, seed=seed)
    dr.eval(img)
    if hasattr(dr, "sync_thread"):
        dr.sync_thread()
    return img, time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--env", required=True)
    ap.add_argument("--glb", default=os.path.join(HERE, "../scenes/demo.glb"))
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--res", default="256x144")
    ap.add_argument("--out", required=True)
    ap.add_argument("--max-depth", type=int, default=8)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    for need in (a.env, a.glb):
        if not os.path.exists(need):
            sys.exit("missing: %s" % need)
    import drjit as dr
    import mitsuba as mi
    mi.set_variant(a.variant)
    dr.set_thread_count(a.threads)
    w, h = (int(v) for v in a.res.lower().split("x"))
    doc, blob = read_glb(a.glb)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="relight-mi-demo-") as work:
        scene = mi.load_dict(build(mi, doc, blob, a.env, w, h, a.max_depth, work))
        load = time.perf_counter() - t0
        img, render = timed_render(mi, dr, scene, a.spp, a.seed)
    mi.Bitmap(img).write(a.out)
    print("mitsuba %s variant=%s threads=%d scene=demo spp=%d res=%dx%d load_s=%.3f render_s=%.3f wall_s=%.3f out=%s"
          % (mi.__version__, a.variant, dr.thread_count(), a.spp, w, h, load, render, load + render, a.out))


if __name__ == "__main__":
    main()
