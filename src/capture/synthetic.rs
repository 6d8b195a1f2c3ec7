//! Synthetic brackets with a known answer, for the tests and the benchmark against OpenCV:
//! a radiance map photographed through a known response curve with sensor noise and 8-bit
//! quantisation.

use super::frames::Frame;
use crate::image::Image;
use crate::sampling::rng::Rng;

/// A film-like S-curve in log exposure, `Z = 255 / (1 + (x / 0.18)^−2.2)`: about 8 stops from
/// black to white, mid-grey 0.18 at code 127.5. Not a gamma, so a fit that assumes one fails.
pub fn film(x: f32) -> f32 {
    255.0 / (1.0 + (x.max(1e-30) / 0.18).powf(-2.2))
}

/// The film curve's `g(z) = ln f⁻¹(z) = ln 0.18 + ln(z / (255 − z)) / 2.2`.
pub fn film_g(z: f64) -> f64 {
    0.18f64.ln() + (z / (255.0 - z)).ln() / 2.2
}

/// Frames of `img` exposed `times` seconds through `curve` (exposure to code value): 1%
/// multiplicative sensor noise, half a code of read noise, rounding to 8 bits; seeded.
pub fn bracket(img: &Image, times: &[f64], seed: u64, curve: fn(f32) -> f32) -> Vec<Frame> {
    let mut rng = Rng::new(seed);
    let mut gauss = move || {
        // Box–Muller.
        let (a, b) = (rng.next_f32().max(1e-7), rng.next_f32());
        (-2.0 * a.ln()).sqrt() * (std::f32::consts::TAU * b).cos()
    };
    times
        .iter()
        .enumerate()
        .map(|(k, &t)| {
            let codes = img
                .pixels
                .iter()
                .map(|p| {
                    p.to_array().map(|v| {
                        let x = v * t as f32 * (1.0 + 0.01 * gauss());
                        (curve(x) + 0.5 * gauss()).round().clamp(0.0, 255.0) as u8
                    })
                })
                .collect();
            Frame::from_codes8(format!("frame{k}.png"), img.width, img.height, codes)
        })
        .collect()
}

/// `img` at half its size, by 2×2 means (odd last rows and columns dropped).
pub fn half(img: &Image) -> Image {
    let (w, h) = (img.width / 2, img.height / 2);
    let mut out = Image::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let at = |dx: usize, dy: usize| img.pixels[(2 * y + dy) * img.width + 2 * x + dx];
            out.pixels[y * w + x] = (at(0, 0) + at(1, 0) + at(0, 1) + at(1, 1)) * 0.25;
        }
    }
    out
}
