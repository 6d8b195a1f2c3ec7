//! Merging a bracket into one radiance map (Debevec & Malik 1997, eq. 6): per pixel and
//! channel, `ln E = Σ_j w(Z_j)(g(Z_j) − ln Δt_j) / Σ_j w(Z_j)`, the hat weight trusting
//! mid-range codes most and ignoring black and saturated ones.

use super::align::Shift;
use super::frames::{Frame, Z_MAX};
use super::response::{hat, Response};
use crate::image::Image;
use glam::Vec3;
use rayon::prelude::*;

/// What the merge could not measure.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MergeStats {
    /// Pixels with a channel saturated in every frame: estimated from the shortest exposure
    /// at its top code, a lower bound of the truth.
    pub saturated: usize,
    /// Pixels with a channel black in every frame: estimated from the longest exposure.
    pub black: usize,
}

/// The radiance map of `frames` exposed `times`, each frame read shifted by `shifts` (see
/// [`super::align`]), in relative units (`g(128) = 0`: a mid-grey code at 1 s is radiance 1).
pub fn merge(frames: &[Frame], times: &[f64], response: &Response, shifts: &[Shift]) -> (Image, MergeStats) {
    let (w, h) = (frames[0].width, frames[0].height);
    let ln_t: Vec<f64> = times.iter().map(|t| t.ln()).collect();
    // Frames from the shortest exposure to the longest.
    let mut order: Vec<usize> = (0..times.len()).collect();
    order.sort_by(|&a, &b| times[a].total_cmp(&times[b]));
    let rows: Vec<(Vec<Vec3>, MergeStats)> = (0..h)
        .into_par_iter()
        .map(|y| {
            let mut stats = MergeStats::default();
            let mut src = vec![0usize; frames.len()];
            let mut z = vec![0.0f32; frames.len()];
            let row = (0..w)
                .map(|x| {
                    for (s, sh) in src.iter_mut().zip(shifts) {
                        *s = sh.source(x, y, w, h);
                    }
                    let mut px = [0.0f32; 3];
                    let (mut sat, mut dark) = (false, false);
                    for (c, out) in px.iter_mut().enumerate() {
                        for (k, &j) in order.iter().enumerate() {
                            z[k] = frames[j].level(src[j], c);
                        }
                        let ln_e = match consistent_mean(&z, &order, response, c, &ln_t) {
                            Some(v) => v,
                            // Every frame clipped: the brightest pixels are saturated even in
                            // the shortest exposure, the darkest black even in the longest.
                            None if z[0] >= 0.5 * Z_MAX => {
                                sat = true;
                                response.ln_exposure(c, Z_MAX) - ln_t[order[0]]
                            }
                            None => {
                                dark = true;
                                let last = order.len() - 1;
                                response.ln_exposure(c, z[last]) - ln_t[order[last]]
                            }
                        };
                        *out = ln_e.exp() as f32;
                    }
                    stats.saturated += sat as usize;
                    stats.black += dark as usize;
                    Vec3::from_array(px)
                })
                .collect();
            (row, stats)
        })
        .collect();
    let mut img = Image::new(w, h);
    let mut stats = MergeStats::default();
    for (y, (row, s)) in rows.into_iter().enumerate() {
        img.pixels[y * w..(y + 1) * w].copy_from_slice(&row);
        stats.saturated += s.saturated;
        stats.black += s.black;
    }
    (img, stats)
}

/// Codes at or beyond these are clipped: noise can lift a saturated code to 254 or a black
/// one to 1 in a single frame, so the bracket's order decides instead (below).
const CLIPPED_HIGH: f32 = Z_MAX - 0.5;
const CLIPPED_LOW: f32 = 0.5;

/// The hat-weighted mean of `g(Z) − ln Δt` over the frames whose code is consistent with the
/// others: `z` holds the codes from the shortest exposure to the longest (`order` maps them
/// to frames). A frame exposed longer than one that is saturated is saturated too, whatever
/// noise says, and a frame exposed shorter than one that is black is black; those are left
/// out. `None` when no frame is left with a positive weight.
#[inline]
fn consistent_mean(z: &[f32], order: &[usize], response: &Response, c: usize, ln_t: &[f64]) -> Option<f64> {
    let first_saturated = z.iter().position(|&v| v >= CLIPPED_HIGH).unwrap_or(z.len());
    let last_black = z.iter().rposition(|&v| v <= CLIPPED_LOW).map_or(0, |k| k + 1);
    let (mut num, mut den) = (0.0f64, 0.0f64);
    for k in last_black..first_saturated {
        let wz = hat(z[k]) as f64;
        num += wz * (response.ln_exposure(c, z[k]) - ln_t[order[k]]);
        den += wz;
    }
    (den > 0.0).then(|| num / den)
}
