#!/usr/bin/env python3
"""relight assemble against OpenCV's Debevec calibration and merge, on synthetic brackets
with a known answer (written by `cargo run --release --example brackets`).

    python3 benches/assemble_opencv.py RELIGHT_BIN CASE_DIR...

For each case it prints, for relight and for OpenCV (createCalibrateDebevec, createMergeDebevec,
default settings), the worst error of the recovered curve in ln exposure over codes 16-239
(after the one offset the curve's scale leaves free) and the relative MSE of the merged map
against the truth over the pixels some frame exposed well (every channel in 16-239), after
the least-squares global scale. Needs numpy and opencv-python-headless (pip).
"""
import glob, json, os, subprocess, sys, tempfile
import numpy as np
import cv2


def read_pfm(path):
    with open(path, "rb") as f:
        assert f.readline().strip() == b"PF"
        w, h = map(int, f.readline().split())
        scale = float(f.readline())
        data = np.fromfile(f, dtype="<f4" if scale < 0 else ">f4")
    return data.reshape(h, w, 3)[::-1]


def curve_error(ln_g, truth):
    """ln_g, truth: (256,) arrays; worst |difference - mean difference| over 16..239."""
    z = np.arange(16, 240)
    d = ln_g[z] - truth[z]
    return float(np.max(np.abs(d - d.mean())))


def map_error(merged, truth, frames):
    well = np.zeros(truth.shape[:2], bool)
    for f in frames:
        well |= np.all((f >= 16) & (f <= 239), axis=2)
    q = (merged[well] / truth[well]).ravel().astype(np.float64)
    k = q.sum() / (q * q).sum()
    return float(np.mean((k * q - 1.0) ** 2))


def case(relight, d):
    names = sorted(glob.glob(os.path.join(d, "frame*.png")), key=lambda p: int(p[len(d) + 6:-4]))
    times = np.loadtxt(os.path.join(d, "times.txt"), dtype=np.float32)
    truth = read_pfm(os.path.join(d, "truth.pfm"))
    truth_g = np.loadtxt(os.path.join(d, "truth_g.txt"))
    rgb = [cv2.imread(n)[:, :, ::-1] for n in names]
    # OpenCV works in BGR.
    bgr = [cv2.imread(n) for n in names]
    resp = cv2.createCalibrateDebevec().process(bgr, times.copy())
    hdr = cv2.createMergeDebevec().process(bgr, times.copy(), resp)[:, :, ::-1]
    ocv_g = np.log(np.maximum(resp[:, 0, ::-1], 1e-30))
    ocv = (max(curve_error(ocv_g[:, c], truth_g) for c in range(3)), map_error(hdr, truth, rgb))
    with tempfile.TemporaryDirectory() as t:
        out, curve = os.path.join(t, "m.pfm"), os.path.join(t, "g.json")
        ts = ",".join(repr(float(x)) for x in times)
        subprocess.run([relight, "assemble", *names, "--times", ts, "--save-response", curve, "-o", out],
                       check=True, capture_output=True)
        g = np.array(json.load(open(curve))["g"])
        rel = (max(curve_error(g[c], truth_g) for c in range(3)), map_error(read_pfm(out), truth, rgb))
    return rel, ocv


def main():
    relight, dirs = sys.argv[1], sys.argv[2:]
    print(f"| case | relight curve | OpenCV curve | relight map relMSE | OpenCV map relMSE |")
    print(f"|---|---|---|---|---|")
    for d in dirs:
        (rc, rm), (oc, om) = case(relight, d)
        print(f"| {os.path.basename(d.rstrip('/'))} | {rc:.3f} | {oc:.3f} | {rm:.2e} | {om:.2e} |")


if __name__ == "__main__":
    main()
