#!/usr/bin/env python3
"""End to end against Mitsuba 3: time to reach the same relative MSE.

    python3 benches/mitsuba_e2e.py [--threads 1|all] [--variant llvm_ad_rgb|scalar_rgb]
                                   [--scenes a,b] [--spp 4,16,64] [--relight-spp 1,2,4] [--repeat 3]
                                   [--ref-spp-relight 2048] [--ref-spp-mitsuba 8192]
                                   [--mitsuba-geometry analytic|mesh] [--seeds 4] [--demo-seeds 48] [--reuse-mitsuba]
                                   [--reuse-relight]

Needs `pip install mitsuba==3.9.1 OpenEXR numpy` and Debian's `libllvm19` (for `llvm_ad_rgb`),
`$RELIGHT_REFS` (its scene definitions and Mitsuba driver) and `$RELIGHT_DATA` (the probe).
Builds nothing: run `cargo build --release` first.

For each scene of `$RELIGHT_REFS/scenes.py` (256x256, box filter, max depth 8, the forest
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
   image against its own reference, averaged over `--seeds` seeds (`--demo-seeds` for the
   demo; the later seeds rendered with all threads, for their error only). One image's relMSE
   is a noisy number where a few fireflies carry much of it: on the plane-and-sphere and demo
   scenes, 0.1% of the pixels hold 20-40% of relight's error, and the demo's single-seed values
   range over 50x at relight's 1 spp and 22x at Mitsuba's 4 (sun caustics off its polished
   copper sphere), hence its 48 seeds. A point of n spp averages
   ceil(seeds * target spp / n) seeds (at most 8x): at relight's 1 spp the plane and sphere's
   mean over 4 seeds was 0.033 and over 200 seeds 0.036 +- 0.002 (one seed in 48 holds a
   single pixel worth 0.29), so means over equal numbers of paths, not of images, are compared.
   The table gives each mean's standard error. The summary also gives the ratio from medians
   over seeds, which those rare paths do not move.
3. Time to equal relative MSE: the target is Mitsuba's error at the middle of `--spp`; relight's
   spp for that error is interpolated (log-log) between the two of its points, `--relight-spp`,
   that bracket it, and its time between theirs. relight reaches Mitsuba's
   16-spp error at 1-2 spp, below the default list, so pass e.g. `--relight-spp 1,2,4,8`: when
   even relight's fewest spp beat the target, the time of that point bounds the ratio (marked
   "≤"); beyond its most spp the script extrapolates a log-log fit of its points ("*"). (A fit
   extrapolated downwards flatters relight: at low spp its error grows faster than the fit
   over 4-64 spp says.) Reported as the ratio relight time / Mitsuba time (below 1: relight is
   faster).

Geometry: `$RELIGHT_REFS/mitsuba_render.py` gives Mitsuba analytic spheres, while relight traces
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
import hashlib
import json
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
    ap.add_argument("--refs", default=os.environ.get("RELIGHT_REFS"))
    ap.add_argument("--data", default=os.environ.get("RELIGHT_DATA"))
    ap.add_argument("--threads", default="1", help="1 (one core) or all")
    ap.add_argument("--scenes", default="sphere_diffuse,sphere_rough_metal,plane_and_sphere,demo")
    ap.add_argument("--spp", default="4,16,64", help="Mitsuba's spp; the middle one sets the target error")
    ap.add_argument("--relight-spp", help="relight's spp (default: --spp); choose them to bracket the target")
    ap.add_argument("--ref-spp-relight", type=int, default=2048)
    ap.add_argument("--ref-spp-mitsuba", type=int, default=8192)
    ap.add_argument("--keep", help="write the work folder here instead of a temporary one")
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per point; the fastest counts")
    ap.add_argument("--mitsuba-geometry", choices=("analytic", "mesh"), default="analytic",
                    help="refs scenes in Mitsuba: analytic spheres (mitsuba_render.py) or the GLB's own "
                    "sphere meshes (mitsuba_mesh.py)")
    ap.add_argument("--seeds", type=int, default=4,
                    help="seeds whose relMSE is averaged at the target's spp (Mitsuba's middle --spp); a point of n "
                         "spp averages ceil(seeds * target / n) of them, at least seeds and at most 8 * seeds, so that "
                         "the means at few spp, where rare fireflies carry the error, are over as many paths")
    ap.add_argument("--reuse-mitsuba", action="store_true",
                    help="reuse the Mitsuba images of later seeds already in the work folder (--keep)")
    ap.add_argument("--reuse-relight", action="store_true",
                    help="reuse relight's images of later seeds in the work folder when they were all made by "
                         "this same relight binary from the same scene and probe files (their SHA-256s, recorded "
                         "in the folder once a pass has rendered them all): relight's images are a function of "
                         "those, the seed and the spp, so a pass that only re-times (e.g. with --threads all after "
                         "one core) need not render them again")
    ap.add_argument("--demo-seeds", type=int, default=48,
                    help="the same for the demo, whose relMSE at a few spp is carried by rare caustic fireflies "
                         "(over 48 seeds it ranges 50x for relight at 1 spp, 22x for Mitsuba at 4)")
    ap.add_argument("--variant", default="llvm_ad_rgb",
                    help="Mitsuba variant timed (llvm_ad_rgb or scalar_rgb); the reference is always llvm_ad_rgb")
    a = ap.parse_args()
    if not a.refs:
        sys.exit("the reference renderers' scripts are needed: set RELIGHT_REFS or pass --refs DIR")
    if not a.data:
        sys.exit("the real-data probes are needed: set RELIGHT_DATA or pass --data DIR")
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
    import exrio  # noqa: E402  (from $RELIGHT_REFS)

    # What made each point's later-seed images (--reuse-relight): an entry "SCENE.rlN" ->
    # ["BINARY_SHA:SCENE_SHA:PROBE_SHA", seeds] (SHA-256 of the relight binary, the scene's GLB
    # and the probe) is dropped before that point's images are rendered and written once they
    # all are.
    def sha(path):
        with open(path, "rb") as f:
            return hashlib.sha256(f.read()).hexdigest()

    relight_sha = sha(a.relight)
    made_path = os.path.join(out, "relight_images.json")
    made = {}
    if os.path.exists(made_path):
        try:
            with open(made_path) as f:
                made = json.load(f)
            if not isinstance(made, dict):
                raise ValueError("not an object")
        except ValueError as e:
            print("%s: unreadable (%s); relight's images will be rendered again" % (made_path, e), file=sys.stderr)
            made = {}

    def save_made():
        with open(made_path + ".tmp", "w") as f:
            json.dump(made, f, indent=1, sort_keys=True)
        os.replace(made_path + ".tmp", made_path)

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
    rl_spps = [int(s) for s in (a.relight_spp or a.spp).split(",")]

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

    print("| scene | refs agree (relMSE, object) | renderer | spp | s | relMSE (mean over seeds ± its standard error) | median | per-seed range (seeds) |")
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
        # (renderer, spp) points: Mitsuba at --spp, relight at --relight-spp (default the same).
        points = [("mi", n) for n in spps] + [("rl", n) for n in rl_spps]
        path = {("mi", n): os.path.join(out, "%s.mi%s%d.exr" % (scene, geo, n)) for n in spps}
        path.update({("rl", n): os.path.join(out, "%s.rl%d.exr" % (scene, n)) for n in rl_spps})
        # Alternating rounds, fastest of --repeat per point: the machine is shared and noisy.
        best = {p: math.inf for p in points}
        for _ in range(a.repeat):
            for p in points:
                run_one = mitsuba if p[0] == "mi" else (lambda sc, n, q: relight(glb, res(sc), n, q))
                best[p] = min(best[p], run_one(scene, p[1], path[p]))
        rows = {"mi": [], "rl": []}
        maker = "%s:%s:%s" % (relight_sha, sha(glb), sha(env))  # what makes relight's images
        for p in points:
            kind, n = p
            ref = M if kind == "mi" else R
            errs = [relmse(exrio.read_rgb(path[p]), ref)]
            base_seeds = a.demo_seeds if scene == "demo" else a.seeds
            target = spps[len(spps) // 2]
            nseeds = min(8 * base_seeds, max(base_seeds, math.ceil(base_seeds * target / n)))
            key = "%s.rl%d" % (scene, n)
            entry = made.get(key)
            reuse_rl = (kind == "rl" and a.reuse_relight and entry is not None and entry[0] == maker
                        and entry[1] >= nseeds)
            if kind == "rl" and not reuse_rl and key in made:
                del made[key]
                save_made()
            for seed in range(1, nseeds):
                q = os.path.join(out, "%s.%s%s%d.s%d.exr" % (scene, kind, geo if kind == "mi" else "", n, seed))
                if kind == "mi" and a.reuse_mitsuba and os.path.exists(q):
                    pass
                elif reuse_rl and os.path.exists(q):
                    pass
                elif kind == "mi":
                    mitsuba(scene, n, q, threads=str(os.cpu_count()), pinned=[], seed=seed)
                else:
                    relight(glb, res(scene), n, q, extra=["--seed", str(seed)], pinned=[], threads=[])
                errs.append(relmse(exrio.read_rgb(q), ref))
            if kind == "rl" and not reuse_rl:
                made[key] = [maker, nseeds]
                save_made()
            rows[kind].append((n, best[p], float(np.mean(errs)), float(np.median(errs))))
            print("| %s | %.2e (lum %.4f) | %s | %d | %.3f | %.3e ± %.1e | %.3e | %.2g-%.2g (%d) |"
                  % (scene, agree, lum_ratio, "Mitsuba" if kind == "mi" else "relight", n, best[p], np.mean(errs),
                     np.std(errs) / math.sqrt(len(errs)), np.median(errs), min(errs), max(errs), len(errs)), flush=True)
        mid = rows["mi"][len(spps) // 2]
        rl = rows["rl"]

        def time_to(col):
            """relight's spp and time for Mitsuba's error at the middle spp (column `col`: 2 mean,
            3 median over seeds): log-log interpolation between relight's two points that bracket
            it, its time interpolated linearly between theirs. If relight's fewest spp already
            beat the target, that point (an upper bound on the time, marked "≤"); if its most
            spp do not, the log-log fit of all its points and its time per spp there ("*")."""
            target = mid[col]
            if rl[0][col] <= target:
                # Already below the target at relight's fewest spp: that point's time bounds it.
                # (Checked first: a later point's error can be above the target again when a
                # firefly seed lands there, as on the demo; the first crossing counts.)
                return rl[0][0], rl[0][1], "≤"
            for (n0, t0, *e0), (n1, t1, *e1) in zip(rl, rl[1:]):
                a0, a1 = e0[col - 2], e1[col - 2]
                if a0 >= target >= a1:
                    f = 0.0 if a0 == a1 else math.log(a0 / target) / math.log(a0 / a1)
                    n = math.exp(math.log(n0) + f * math.log(n1 / n0))
                    return n, t0 + (t1 - t0) * (n - n0) / (n1 - n0), ""
            sl, c = np.polyfit(np.log([r[0] for r in rl]), np.log([r[col] for r in rl]), 1)
            n = math.exp((math.log(target) - c) / sl)
            return n, n * rl[-1][1] / rl[-1][0], "*"

        spp_rl, t_rl, flag = time_to(2)
        _, t_med, flag_med = time_to(3)
        slope = float(np.polyfit(np.log([r[0] for r in rl]), np.log([r[2] for r in rl]), 1)[0])
        per_spp = (sum(r[1] for r in rl) / sum(r[0] for r in rl)) / (sum(r[1] for r in rows["mi"]) / sum(spps))
        summary.append((scene, agree, mid[0], mid[1], mid[2], spp_rl, t_rl, t_rl / mid[1], slope, per_spp,
                        t_med / mid[1], flag, flag_med))
    print()
    print("threads=%s variant=%s geometry=%s; target = Mitsuba's relMSE at %d spp"
          % (a.threads, a.variant, a.mitsuba_geometry, spps[len(spps) // 2]))
    print("| scene | refs agree | Mitsuba s | target relMSE | relight spp for it | relight s | **time ratio** "
          "| relight error slope | time per spp ratio | time ratio by median relMSE |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in summary:
        print("| %s | %.2e | %.3f | %.3e | %.2f | %.3f | **%.2f%s** | %.2f | %.2f | %.2f%s |"
              % (r[0], r[1], r[3], r[4], r[5], r[6], r[7], r[11], r[8], r[9], r[10], r[12]))
    print("≤: relight's fewest spp already beat the target, so its time there bounds the ratio; "
          "*: beyond relight's most spp, extrapolated by the log-log fit (--relight-spp sets them)")
    print("RESULT work=%s" % work)


if __name__ == "__main__":
    main()
