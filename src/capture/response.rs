//! The camera's response: `g(Z) = ln f⁻¹(Z)`, the log exposure that produces code value `Z`,
//! per channel, recovered from a bracket or read from a file.
//!
//! **Debevec & Malik 1997** ("Recovering High Dynamic Range Radiance Maps from Photographs",
//! SIGGRAPH 97, §2.1): for pixels `i` sampled across the image and frames `j` of exposure
//! `Δt_j`, minimise
//!
//! `Σ_ij [w(Z_ij)(g(Z_ij) − ln E_i − ln Δt_j)]² + λ Σ_z [w(z) g''(z)]²`
//!
//! over the 256 values of `g` and the unknown `ln E_i`, with `g(128) = 0` fixing the scale
//! and the hat weight `w(z) = min(z, 255 − z)`. The system is overdetermined and solved in
//! the least-squares sense by SVD (nalgebra), one channel at a time.
//!
//! **Robertson, Borman & Stevenson 1999** ("Dynamic range improvement through multiple
//! exposures", ICIP): alternately `E_i = Σ_j w_ij Δt_j I(Z_ij) / Σ_j w_ij Δt_j²` and
//! `I(m) = mean over {Z_ij = m} of Δt_j E_i`, with the Gaussian weight
//! `w(z) = exp(−4 (z − 127.5)² / 127.5²)`, `I(128) = 1`; `g = ln I`.

use super::frames::{Frame, Z_MAX};
use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Number of levels of `g`: one per 8-bit code.
pub const LEVELS: usize = 256;

/// The level `g` is pinned to 0 at.
pub const ANCHOR: usize = 128;

/// Default smoothness λ. Over synthetic brackets of the two shipped probes through a film
/// S-curve and a gamma curve, at 1 EV × 9 and 2 EV × 7 frames, 1% noise (`tests/assemble.rs`),
/// the worst curve error over codes 16–239 was 0.006–0.052 in `ln` exposure with λ = 30,
/// against up to 0.093 with OpenCV's default of 10 (too little smoothing for 2 EV steps);
/// 100 did as well at 2 EV and worse at 1 EV (0.018–0.022 against 0.006–0.011), rounding
/// off the S's ends.
pub const DEFAULT_SMOOTHNESS: f64 = 30.0;

/// Debevec & Malik's hat weight, 0 at black and at saturation.
#[inline]
pub fn hat(z: f32) -> f32 {
    z.min(Z_MAX - z).max(0.0)
}

/// A response curve: `g[c][z]`, the natural log of the exposure that gives level `z` in
/// channel `c` (`g[c][128] = 0`). Saved as JSON by `--save-response`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Response {
    /// How it was made (`debevec`, `robertson`, `linear`).
    pub method: String,
    /// `ln f⁻¹(z)` for z = 0..=255, for R, G and B.
    pub g: [Vec<f64>; 3],
}

impl Response {
    /// The response of a linear camera (RAW developed linearly): `g(z) = ln(z / 128)`, with
    /// level 0 taken as ½ so that it stays finite.
    pub fn linear() -> Response {
        let g: Vec<f64> = (0..LEVELS).map(|z| ((z as f64).max(0.5) / ANCHOR as f64).ln()).collect();
        Response { method: "linear".into(), g: [g.clone(), g.clone(), g] }
    }

    /// `g` of channel `c` at a level `z ∈ [0, 255]` between codes, linearly interpolated.
    #[inline]
    pub fn ln_exposure(&self, c: usize, z: f32) -> f64 {
        let g = &self.g[c];
        let z = z.clamp(0.0, Z_MAX);
        let k = (z.floor() as usize).min(LEVELS - 2);
        let t = (z - k as f32) as f64;
        g[k] * (1.0 - t) + g[k + 1] * t
    }

    /// Reads a curve saved by [`Response::save`].
    pub fn load(path: &Path) -> Result<Response> {
        let bytes = crate::input::read_input(path)?;
        let r: Response =
            serde_json::from_slice(&bytes).map_err(|e| Error::format(path, format!("not a response curve: {e}")))?;
        for (c, g) in r.g.iter().enumerate() {
            if g.len() != LEVELS || g.iter().any(|v| !v.is_finite()) {
                return Err(Error::format(path, format!("channel {c}: a curve needs {LEVELS} finite values")));
            }
        }
        Ok(r)
    }

    /// Writes the curve as JSON (atomically).
    pub fn save(&self, path: &Path) -> Result<()> {
        let s = serde_json::to_string_pretty(self).map_err(|e| Error::format(path, e.to_string()))?;
        crate::image::atomic::write_bytes_atomic(path, s.as_bytes())
    }
}

/// Pixels for the response fit: of each of `n` equal bins of `Σ_j Z_ij` (which grows with the
/// irradiance whatever the response, so the bins spread the samples from the darkest to the
/// brightest part of the scene), the pixel whose 3×3 neighbourhood varies least in the middle
/// frame (smooth, so that a small misalignment or lens blur does not mix irradiances). Pixels
/// saturated or black in every frame tell nothing and are skipped.
pub fn pick_samples(frames: &[Frame], n: usize) -> Vec<usize> {
    let (w, h) = (frames[0].width, frames[0].height);
    let mid = &frames[frames.len() / 2];
    let luma = |i: usize| (0..3).map(|c| mid.level(i, c)).sum::<f32>();
    let nf = frames.len() as f32;
    let mut best: Vec<Option<(f32, usize)>> = vec![None; n];
    // A grid of candidates keeps this linear in the frame size with a bounded count.
    let step = ((w * h) as f64 / 250_000.0).sqrt().ceil().max(1.0) as usize;
    for y in (1..h.saturating_sub(1)).step_by(step) {
        for x in (1..w.saturating_sub(1)).step_by(step) {
            let i = y * w + x;
            let sum: f32 = frames.iter().map(|f| (0..3).map(|c| f.level(i, c)).sum::<f32>()).sum::<f32>() / (3.0 * nf);
            let useful = frames.iter().any(|f| (0..3).all(|c| hat(f.level(i, c)) > 0.0));
            if !useful {
                continue;
            }
            let centre = luma(i);
            let mut var = 0.0f32;
            for (dx, dy) in [(-1i64, -1i64), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)] {
                let j = ((y as i64 + dy) as usize) * w + (x as i64 + dx) as usize;
                var = var.max((luma(j) - centre).abs());
            }
            let bin = ((sum / Z_MAX * n as f32) as usize).min(n - 1);
            if best[bin].is_none_or(|(v, _)| var < v) {
                best[bin] = Some((var, i));
            }
        }
    }
    best.into_iter().flatten().map(|(_, i)| i).collect()
}

/// Debevec & Malik's response of channel `c` from `samples` (pixel indices) of `frames`
/// exposed `times` seconds, with smoothness `lambda`.
pub fn debevec_channel(frames: &[Frame], times: &[f64], samples: &[usize], c: usize, lambda: f64) -> Vec<f64> {
    let (n, p) = (samples.len(), frames.len());
    let rows = n * p + 1 + (LEVELS - 2);
    let cols = LEVELS + n;
    let mut a = nalgebra::DMatrix::<f64>::zeros(rows, cols);
    let mut b = nalgebra::DVector::<f64>::zeros(rows);
    let mut k = 0;
    for (s, &i) in samples.iter().enumerate() {
        for (f, &t) in frames.iter().zip(times) {
            let z = f.level(i, c).round();
            let wz = hat(z) as f64;
            a[(k, z as usize)] = wz;
            a[(k, LEVELS + s)] = -wz;
            b[k] = wz * t.ln();
            k += 1;
        }
    }
    a[(k, ANCHOR)] = 1.0;
    k += 1;
    for z in 1..LEVELS - 1 {
        let wz = lambda * hat(z as f32) as f64;
        a[(k, z - 1)] = wz;
        a[(k, z)] = -2.0 * wz;
        a[(k, z + 1)] = wz;
        k += 1;
    }
    let svd = a.svd(true, true);
    let x = svd.solve(&b, 1e-12).unwrap_or_else(|_| nalgebra::DVector::zeros(cols));
    // The system fixes g only up to the offset that the one anchor row pins; its least-squares
    // solution can miss that row by a little or, when the offset direction's singular value
    // is small beside the data rows', by a lot (8 in a blue channel). The offset changes no
    // other residual, so it is set exactly here.
    let anchor = x[ANCHOR];
    x.iter().take(LEVELS).map(|v| v - anchor).collect()
}

/// Debevec & Malik's response, all three channels; `n_samples` pixels (see [`pick_samples`]).
pub fn debevec(frames: &[Frame], times: &[f64], n_samples: usize, lambda: f64) -> Result<Response> {
    let samples = pick_samples(frames, n_samples);
    let need = (LEVELS as f64 / (frames.len() - 1) as f64).ceil() as usize;
    if samples.len() < need.min(n_samples) {
        return Err(Error::format(
            &frames[0].path,
            format!(
                "only {} usable pixels (every frame saturated or black elsewhere): too few to recover a response",
                samples.len()
            ),
        ));
    }
    let g = [0, 1, 2].map(|c| increasing(debevec_channel(frames, times, &samples, c, lambda)));
    Ok(Response { method: "debevec".into(), g })
}

/// `g` made strictly increasing outwards from [`ANCHOR`]: a response cannot fall, and where
/// few samples reach the ends of the code range, the least-squares curve can bend back there.
fn increasing(mut g: Vec<f64>) -> Vec<f64> {
    const STEP: f64 = 1e-6;
    for z in ANCHOR + 1..LEVELS {
        g[z] = g[z].max(g[z - 1] + STEP);
    }
    for z in (0..ANCHOR).rev() {
        g[z] = g[z].min(g[z + 1] - STEP);
    }
    g
}

/// Robertson's Gaussian weight `exp(−4 (z − 127.5)² / 127.5²)`, shifted and rescaled to be 0 at
/// black and saturation as the hat is: a clipped code says nothing of the exposure, and with
/// the Gaussian's own `e⁻⁴` there, saturated pixels pull the curve's top down round after
/// round.
#[inline]
fn robertson_weight(z: f32) -> f64 {
    let d = (z as f64 - 127.5) / 127.5;
    let floor = (-4.0f64).exp();
    (((-4.0 * d * d).exp() - floor) / (1.0 - floor)).max(0.0)
}

/// Robertson's iteration stops when a round changes `ln I` by less than this, rms over the
/// codes (OpenCV's `createCalibrateRobertson` threshold).
pub const ROBERTSON_TOLERANCE: f64 = 0.01;

/// Robertson et al.'s response by at most `iterations` rounds of the two updates, over a grid
/// of at most about 100 000 pixels.
///
/// The iteration's fixed point is biased by noise: the pixels at a code are chosen by their
/// own noisy values, so their irradiance estimated from the other frames regresses towards
/// the mean, and the bias compounds round after round through the slowly mixing modes of the
/// update. Noise-free synthetic brackets converge in two rounds to 2% (gamma curve, 1 EV
/// steps); with 1% sensor noise, 30 rounds drift by 0.4 in `ln` exposure where the first
/// rounds were within 0.12. So the iteration stops at [`ROBERTSON_TOLERANCE`], as OpenCV's
/// does.
pub fn robertson(frames: &[Frame], times: &[f64], iterations: usize) -> Result<Response> {
    let (w, h) = (frames[0].width, frames[0].height);
    let step = ((w * h) as f64 / 100_000.0).sqrt().ceil().max(1.0) as usize;
    let pixels: Vec<usize> = (0..h).step_by(step).flat_map(|y| (0..w).step_by(step).map(move |x| y * w + x)).collect();
    let mut g = [vec![0.0; LEVELS], vec![0.0; LEVELS], vec![0.0; LEVELS]];
    for (c, gc) in g.iter_mut().enumerate() {
        let z: Vec<Vec<usize>> =
            frames.iter().map(|f| pixels.iter().map(|&i| f.level(i, c).round() as usize).collect()).collect();
        // Start from a linear response.
        let mut inv: Vec<f64> = (0..LEVELS).map(|m| (m as f64).max(0.5) / ANCHOR as f64).collect();
        let mut e = vec![0.0f64; pixels.len()];
        let mut prev = inv.clone();
        for _ in 0..iterations {
            for (i, ei) in e.iter_mut().enumerate() {
                let (mut num, mut den) = (0.0, 0.0);
                for (zj, &t) in z.iter().zip(times) {
                    let wz = robertson_weight(zj[i] as f32);
                    num += wz * t * inv[zj[i]];
                    den += wz * t * t;
                }
                *ei = if den > 0.0 { num / den } else { 0.0 };
            }
            let mut sum = vec![0.0f64; LEVELS];
            let mut count = vec![0usize; LEVELS];
            for (zj, &t) in z.iter().zip(times) {
                // Clipped codes and pixels no frame measured stay out; codes 0 and 255 are
                // then extrapolated from their neighbours.
                for (i, &m) in zj.iter().enumerate() {
                    if m > 0 && m < LEVELS - 1 && e[i] > 0.0 {
                        sum[m] += t * e[i];
                        count[m] += 1;
                    }
                }
            }
            for m in 0..LEVELS {
                if count[m] > 0 {
                    inv[m] = sum[m] / count[m] as f64;
                }
            }
            fill_unobserved(&mut inv, &count);
            let a = inv[ANCHOR];
            if !(a > 0.0 && a.is_finite()) {
                return Err(Error::format(&frames[0].path, "Robertson: no pixel at the middle level to fix the scale"));
            }
            inv.iter_mut().for_each(|v| *v /= a);
            // Stop once a round moves the curve by less than 1% rms in exposure.
            let change = (1..LEVELS - 1).map(|m| (inv[m] / prev[m]).ln().powi(2)).sum::<f64>() / (LEVELS - 2) as f64;
            if change.sqrt() < ROBERTSON_TOLERANCE {
                break;
            }
            prev.copy_from_slice(&inv);
        }
        // Keep the curve increasing so that its log is defined everywhere.
        let mut last = f64::MIN_POSITIVE;
        for (m, v) in inv.iter().enumerate() {
            last = v.max(last * (1.0 + 1e-9));
            gc[m] = last.ln();
        }
    }
    Ok(Response { method: "robertson".into(), g })
}

/// Replaces the values of levels no pixel showed by linear interpolation between the nearest
/// observed ones (constant beyond the last).
fn fill_unobserved(v: &mut [f64], count: &[usize]) {
    let seen: Vec<usize> = (0..v.len()).filter(|&m| count[m] > 0).collect();
    let (Some(&first), Some(&last)) = (seen.first(), seen.last()) else { return };
    for m in 0..v.len() {
        if count[m] > 0 {
            continue;
        }
        v[m] = if m < first {
            v[first] * (m as f64).max(0.5) / first as f64
        } else if m > last {
            v[last]
        } else {
            let hi = seen.partition_point(|&s| s < m);
            let (a, b) = (seen[hi - 1], seen[hi]);
            let t = (m - a) as f64 / (b - a) as f64;
            v[a] * (1.0 - t) + v[b] * t
        };
    }
}
