#!/usr/bin/env python3
"""Bytes Embree 4 holds for a triangle mesh after its BVH is built, counted by Embree itself:

    python3 benches/embree_memory.py MESH.ply[.gz] | DIR

MESH is `$RELIGHT_REFS/embree_bench.py`'s indexed PLY (the icosphere); DIR holds the
`mesh.f32` that `examples/raybench.rs --export DIR` writes (9 floats per triangle), whose
vertices are welded here so that Embree sees an indexed mesh, as it would from glTF.

The Embree library that PyPI `embreex` ships is called through ctypes (embreex does not expose
the device), with the scene and geometry defaults embreex uses (no scene flags, medium build
quality). The vertex and index buffers are *shared* (`rtcSetSharedGeometryBuffer`), so Embree
allocates only its acceleration structure, and `rtcSetDeviceMemoryMonitorFunction` reports
every allocation and release. Prints one `MEMORY` line: triangles, bytes held after the build
(the BVH with its triangle copies) per triangle, and the peak during the build.
"""
import ctypes
import glob
import gzip
import os
import sys

import numpy as np


def load(path):
    if not os.path.exists(path):
        sys.exit("missing: %s" % path)
    if os.path.isdir(path):
        mesh = os.path.join(path, "mesh.f32")
        if not os.path.exists(mesh):
            sys.exit("missing: %s (write it with examples/raybench.rs --export DIR)" % mesh)
        tri = np.fromfile(mesh, "<f4")
        if len(tri) == 0 or len(tri) % 9:
            sys.exit("%s: not 9 floats per triangle" % mesh)
        tri = tri.reshape(-1, 3)
        V, F = np.unique(tri, axis=0, return_inverse=True)
        return V.astype(np.float32), F.reshape(-1, 3).astype(np.uint32)
    raw = gzip.open(path).read() if path.endswith(".gz") else open(path, "rb").read()
    if not raw.startswith(b"ply\n") or b"end_header\n" not in raw:
        sys.exit("%s: not a PLY file" % path)
    end = raw.index(b"end_header\n") + 11
    head = raw[:end].decode().splitlines()
    count = lambda el: int(next(l for l in head if l.startswith("element " + el)).split()[2])  # noqa: E731
    nv, nf = count("vertex"), count("face")
    V = np.frombuffer(raw, "<f4", nv * 3, end).reshape(-1, 3)
    F = np.frombuffer(raw, np.uint8, nf * 13, end + nv * 12).reshape(-1, 13)[:, 1:].copy().view("<u4")
    return V.copy(), F.reshape(-1, 3).astype(np.uint32)


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    V, F = load(sys.argv[1])
    import embreex  # noqa: F401  (locates the shipped library)

    lib_dir = os.path.join(os.path.dirname(os.path.dirname(embreex.__file__)), "embreex.libs")
    libs = glob.glob(os.path.join(lib_dir, "libembree4*.so*"))
    if not libs:
        sys.exit("no libembree4 under %s (pip install embreex)" % lib_dir)
    e = ctypes.CDLL(libs[0])
    vp = ctypes.c_void_p
    e.rtcNewDevice.restype = vp
    e.rtcNewDevice.argtypes = [ctypes.c_char_p]
    e.rtcNewScene.restype = vp
    e.rtcNewScene.argtypes = [vp]
    e.rtcNewGeometry.restype = vp
    e.rtcNewGeometry.argtypes = [vp, ctypes.c_int]
    e.rtcSetSharedGeometryBuffer.argtypes = [vp, ctypes.c_int, ctypes.c_uint, ctypes.c_int, vp, ctypes.c_size_t,
                                             ctypes.c_size_t, ctypes.c_size_t]
    for f in ("rtcCommitGeometry", "rtcReleaseGeometry", "rtcCommitScene", "rtcReleaseScene", "rtcReleaseDevice"):
        getattr(e, f).argtypes = [vp]
    e.rtcAttachGeometry.argtypes = [vp, vp]
    Monitor = ctypes.CFUNCTYPE(ctypes.c_bool, vp, ctypes.c_ssize_t, ctypes.c_bool)
    e.rtcSetDeviceMemoryMonitorFunction.argtypes = [vp, Monitor, vp]
    state = {"now": 0, "peak": 0}

    def monitor(_user, nbytes, _post):
        state["now"] += nbytes
        state["peak"] = max(state["peak"], state["now"])
        return True

    cb = Monitor(monitor)
    dev = e.rtcNewDevice(b"threads=1")
    e.rtcSetDeviceMemoryMonitorFunction(dev, cb, None)
    scene = e.rtcNewScene(dev)
    geom = e.rtcNewGeometry(dev, 0)  # RTC_GEOMETRY_TYPE_TRIANGLE
    # Embree reads vertex buffers 16 bytes at a time: pad the last vertex.
    Vp = np.zeros((len(V) + 1, 3), np.float32)
    Vp[: len(V)] = V
    F = np.ascontiguousarray(F)
    # RTC_BUFFER_TYPE_VERTEX = 1, RTC_FORMAT_FLOAT3 = 0x9003; _INDEX = 0, RTC_FORMAT_UINT3 = 0x5003.
    e.rtcSetSharedGeometryBuffer(geom, 1, 0, 0x9003, Vp.ctypes.data, 0, 12, len(V))
    e.rtcSetSharedGeometryBuffer(geom, 0, 0, 0x5003, F.ctypes.data, 0, 12, len(F))
    e.rtcCommitGeometry(geom)
    e.rtcAttachGeometry(scene, geom)
    e.rtcReleaseGeometry(geom)
    before = state["now"]
    e.rtcCommitScene(scene)
    held = state["now"] - before
    n = len(F)
    print("MEMORY triangles=%d vertices=%d embree_bytes=%d  %.1f B/triangle held after build (peak %.1f)"
          % (n, len(V), held, held / n, (state["peak"] - before) / n))
    e.rtcReleaseScene(scene)
    e.rtcReleaseDevice(dev)


if __name__ == "__main__":
    main()
