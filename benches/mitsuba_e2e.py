#!/usr/bin/env python3
"""End to end against Mitsuba 3 (issue 8): time to reach the same relative MSE.

    python3 benches/mitsuba_e2e.py [--threads 1|all] [--variant llvm_ad_rgb|scalar_rgb]
                                   [--scenes a,b] [--spp 4,16,64] [--repeat 3]
                                   [--ref-spp-relight 2048] [--ref-spp-mitsuba 8192]
                                   [--mitsuba-geometry analytic|mesh] [--seeds 4]

Needs `pip install mitsuba==3.9.1 OpenEXR numpy` and Debian's `libllvm19` (for `llvm_ad_rgb`),
`../shared/refs` (its scene definitions and Mitsuba driver) and `../shared/data` (the probe).
Builds nothing: run `cargo build --release` first.

For each scene of `../shared/refs/scenes.py` (256x256, box filter, max depth 8, the forest
probe with its DWAB-ringing negatives clamped by `prep_env.py`), and for relight's demo scene
(`scenes/demo.glb` at 256x144, its own camera, rendered in Mitsuba by `benches/mitsuba_demo.py`
with the same conventions):
1. References: relight and Mitsuba `llvm_ad_rgb`, each at high spp with all threads. Their
   agreement is the relative MSE (imgdiff's definition, mean((a-b)^2/(b^2+0.01))) over the
   object's pixels: the mask is where a black-background relight render is non-zero, eroded
   by 2 pixels (Mitsuba's sphere is analytic, relight's a 192x96 mesh, so silhouettes differ;
   the visible background is the probe resampled to a cube in relight and the lat-long itself
   in Mitsuba, which is display only).
2. Convergence: each renderer at each of `--spp`, timed (Mitsuba: `mi.render()` only, after a
   warm-up run so the LLVM kernels are cached; relight: its own "render N s", which excludes
   loading; the fastest of `--repeat` alternating runs of seed 0), relative MSE over the whole
   image against its own reference, averaged over `--seeds` seeds (the later seeds rendered
   with all threads, for their error only). One image's relMSE is a noisy number where a few
   fireflies carry much of it: on the plane-and-sphere and demo scenes, 0.1% of the pixels hold
   20-40% of relight's error, and the demo's single-seed values at 16 spp range over 8x (sun
   caustics off its polished spheres). The summary also gives the ratio from medians over
   seeds, which those rare paths do not move.
3. Time to equal relative MSE: the target is Mitsuba's error at the middle spp; relight's spp for
   that error comes from a log-log fit of its own error curve, its time from its measured time
   per spp. Reported as the ratio relight time / Mitsuba time (below 1: relight is faster).

Geometry: `../shared/refs/mitsuba_render.py` gives Mitsuba analytic spheres, while relight traces
the GLB's 192x96 UV-sphere meshes (36,480 triangles each). `--mitsuba-geometry mesh` renders the
refs scenes in Mitsuba through `benches/mitsuba_mesh.py` instead: the same scene dictionary with
each sphere replaced by that same mesh, so both renderers intersect the same triangles (as the
ray-kernel benchmark does). Its references are cached apart (`SCENE.mitsuba_mesh_ref.exr`). The
demo is triangles for both either way.

Single-threaded means one core: `taskset -c 0` for both, relight `--threads 1`, Mitsuba
`--threads 2` (drjit 1.5's one-thread mode hangs here at 0% CPU; two threads on one core is
the closest). "all" uses every core for both.
"""
import argparse
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)


def run(cmd, **kw):
    p = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if p.returncode != 0:
        sys.exit("command failed (%d): %s\n%s%s" % (p.returncode, " ".join(cmd), p.stdout, p.stderr))
    return p.stdout + p.stderr


def relmse(a, b, mask=None):
    e = (a - b) ** 2 / (b * b + 1e-2)
    if mask is not None:
        e = e[mask]
    return float(np.mean(e))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--relight", default=os.path.join(REPO, "target/release/relight"))
    ap.add_argument("--refs", default=os.path.join(REPO, "../shared/refs"))
    ap.add_argument("--data", default=os.path.join(REPO, "../shared/data"))
    ap.add_argument("--threads", default="1", help="1 (one core) or all")
    ap.add_argument("--scenes", default="sphere_diffuse,sphere_rough_metal,plane_and_sphere,demo")
    ap.add_argument("--spp", default="4,16,64")
    ap.add_argument("--ref-spp-relight", type=int, default=2048)
    ap.add_argument("--ref-spp-mitsuba", type=int, default=8192)
    ap.add_argument("--keep", help="write the work folder here instead of a temporary one")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per point; the fastest counts")
    ap.add_argument("--mitsuba-geometry", choices=("analytic", "mesh"), default="analytic",
                    help="refs scenes in Mitsuba: analytic spheres (mitsuba_render.py) or the GLB's own "
                    "sphere meshes (mitsuba_mesh.py)")
    ap.add_argument("--seeds", type=int, default=4, help="seeds whose relMSE is averaged per point")
    ap.add_argument("--variant", default="llvm_ad_rgb",
                    help="Mitsuba variant timed (llvm_ad_rgb or scalar_rgb); the reference is always llvm_ad_rgb")
    a = ap.parse_args()
    for need in (a.relight, a.refs, os.path.join(a.data, "probes/latlong/forest_half_zip.exr")):
        if not os.path.exists(need):
            sys.exit("missing: %s" % need)

    work = a.keep or tempfile.mkdtemp(prefix="relight-e2e-")
    refs = os.path.join(work, "refs")
    if not os.path.exists(refs):
        shutil.copytree(a.refs, refs)
        for root, dirs, files in os.walk(refs):
            for n in dirs + files:
                os.chmod(os.path.join(root, n), 0o755)
    out = os.path.join(refs, "out")
    os.makedirs(out, exist_ok=True)
    sys.path.insert(0, refs)
    import exrio  # noqa: E402  (from ../shared/refs)

    env = os.path.join(out, "forest.exr")
    if not os.path.exists(env):
        run([sys.executable, os.path.join(refs, "prep_env.py"),
             os.path.join(a.data, "probes/latlong/forest_half_zip.exr"), env])

    one = a.threads == "1"
    mesh = a.mitsuba_geometry == "mesh"
    pin = ["taskset", "-c", "0"] if one else []
    mi_threads = "2" if one else str(os.cpu_count())
    rl_threads = ["--threads", "1"] if one else []
    spps = [int(s) for s in a.spp.split(",")]

    def res(scene):
        return "256x144" if scene == "demo" else "256x256"

    def mitsuba(scene, spp, path, threads=mi_threads, pinned=pin, variant=a.variant, seed=0):
        if scene == "demo":
            driver = [os.path.join(HERE, "mitsuba_demo.py"), "--glb", os.path.join(REPO, "scenes/demo.glb")]
        elif mesh:
            driver = [os.path.join(HERE, "mitsuba_mesh.py"), "--refs", refs, "--scene", scene]
        else:
            driver = [os.path.join(refs, "mitsuba_render.py"), "--scene", scene]
        o = run(pinned + [sys.executable] + driver + ["--env", env, "--spp", str(spp), "--res", res(scene),
                                                      "--out", path, "--variant", variant, "--threads", threads,
                                                      "--max-depth", "8", "--seed", str(seed)])
        return float(re.search(r"render_s=([0-9.]+)", o).group(1))

    def relight(glb, size, spp, path, extra=(), pinned=pin, threads=rl_threads):
        o = run(pinned + [a.relight, "render", glb, "--probe", env, "--size", size, "--spp", str(spp),
                          "--max-depth", "8", "-o", path, "--quiet"] + list(threads) + list(extra))
        return float(re.search(r"render ([0-9.]+) s", o).group(1))

    print("| scene | refs agree (relMSE, object) | spp | Mitsuba s | relight s | Mitsuba relMSE | relight relMSE "
          "| per-seed range: Mitsuba, relight |")
    print("|---|---|---|---|---|---|---|---|")
    summary = []
    for scene in a.scenes.split(","):
        if scene == "demo":
            glb = os.path.join(REPO, "scenes/demo.glb")
        else:
            glb = os.path.join(out, scene + ".glb")
            run([sys.executable, os.path.join(refs, "scenes.py"), "--scene", scene, "--out", glb])
        ref_rl = os.path.join(out, scene + ".relight_ref.exr")
        geo = "_mesh" if mesh and scene != "demo" else ""
        ref_mi = os.path.join(out, scene + ".mitsuba%s_ref.exr" % geo)
        if not os.path.exists(ref_rl):
            relight(glb, res(scene), a.ref_spp_relight, ref_rl, pinned=[], threads=[])
        if not os.path.exists(ref_mi):
            mitsuba(scene, a.ref_spp_mitsuba, ref_mi, threads=str(os.cpu_count()), pinned=[], variant="llvm_ad_rgb")
        black = os.path.join(out, scene + ".black.exr")
        relight(glb, res(scene), 16, black, extra=["--background", "black"], pinned=[], threads=[])
        R, M, B = exrio.read_rgb(ref_rl), exrio.read_rgb(ref_mi), exrio.read_rgb(black)
        obj = B.sum(-1) > 0
        for _ in range(2):  # erode by one pixel, twice
            e = obj.copy()
            e[1:, :] &= obj[:-1, :]
            e[:-1, :] &= obj[1:, :]
            e[:, 1:] &= obj[:, :-1]
            e[:, :-1] &= obj[:, 1:]
            obj = e
        agree = relmse(R, M, np.repeat(obj[..., None], 3, -1))
        lum_ratio = float((R[obj] @ [0.2126, 0.7152, 0.0722]).mean() / (M[obj] @ [0.2126, 0.7152, 0.0722]).mean())
        mitsuba(scene, 1, os.path.join(out, "warm.exr"))  # LLVM kernel cache
        rows = []
        for spp in spps:
            p_mi = os.path.join(out, "%s.mi%s%d.exr" % (scene, geo, spp))
            p_rl = os.path.join(out, "%s.rl%d.exr" % (scene, spp))
            # Alternating, fastest of --repeat: the machine is shared and noisy.
            t_mi, t_rl = math.inf, math.inf
            for _ in range(a.repeat):
                t_mi = min(t_mi, mitsuba(scene, spp, p_mi))
                t_rl = min(t_rl, relight(glb, res(scene), spp, p_rl))
            e_mi = [relmse(exrio.read_rgb(p_mi), M)]
            e_rl = [relmse(exrio.read_rgb(p_rl), R)]
            for seed in range(1, a.seeds):
                q_mi = os.path.join(out, "%s.mi%s%d.s%d.exr" % (scene, geo, spp, seed))
                q_rl = os.path.join(out, "%s.rl%d.s%d.exr" % (scene, spp, seed))
                mitsuba(scene, spp, q_mi, threads=str(os.cpu_count()), pinned=[], seed=seed)
                relight(glb, res(scene), spp, q_rl, extra=["--seed", str(seed)], pinned=[], threads=[])
                e_mi.append(relmse(exrio.read_rgb(q_mi), M))
                e_rl.append(relmse(exrio.read_rgb(q_rl), R))
            spread = "%.2g-%.2g | %.2g-%.2g" % (min(e_mi), max(e_mi), min(e_rl), max(e_rl))
            med_mi, med_rl = float(np.median(e_mi)), float(np.median(e_rl))
            e_mi, e_rl = float(np.mean(e_mi)), float(np.mean(e_rl))
            rows.append((spp, t_mi, t_rl, e_mi, e_rl, med_mi, med_rl))
            print("| %s | %.2e (lum %.4f) | %d | %.3f | %.3f | %.3e | %.3e | %s |"
                  % (scene, agree, lum_ratio, spp, t_mi, t_rl, e_mi, e_rl, spread), flush=True)
        # log-log fit of relight's error curve: log e = c + s log spp (mean relMSE over seeds;
        # the same with medians over seeds, which rare fireflies do not move)
        xs = np.log([r[0] for r in rows])
        mid = rows[len(rows) // 2]
        t_per_spp_rl = sum(r[2] for r in rows) / sum(r[0] for r in rows)

        def time_to(col_rl, col_mi):
            s, c = np.polyfit(xs, np.log([r[col_rl] for r in rows]), 1)
            spp_rl = math.exp((math.log(mid[col_mi]) - c) / s)
            return spp_rl, spp_rl * t_per_spp_rl, s

        spp_rl, t_rl, s = time_to(4, 3)
        _, t_med, _ = time_to(6, 5)
        summary.append((scene, agree, mid[0], mid[1], mid[3], spp_rl, t_rl, t_rl / mid[1], s,
                        t_per_spp_rl / (sum(r[1] for r in rows) / sum(r[0] for r in rows)), t_med / mid[1]))
    print()
    print("threads=%s variant=%s geometry=%s; target = Mitsuba's relMSE at %d spp"
          % (a.threads, a.variant, a.mitsuba_geometry, spps[len(spps) // 2]))
    print("| scene | refs agree | Mitsuba s | target relMSE | relight spp for it | relight s | **time ratio** "
          "| relight error slope | time per spp ratio | time ratio by median relMSE |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in summary:
        print("| %s | %.2e | %.3f | %.3e | %.1f | %.3f | **%.2f** | %.2f | %.2f | %.2f |"
              % (r[0], r[1], r[3], r[4], r[5], r[6], r[7], r[8], r[9], r[10]))
    print("RESULT work=%s" % work)


if __name__ == "__main__":
    main()
