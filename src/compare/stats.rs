//! The comparison's statistics: one image's error with its tail, the spread of an error over
//! independent seeds, the reference's own noise from two independent halves, and a test for
//! bias that counts both the estimate's and the reference's noise.
//!
//! Per pixel, the error is the relative squared error averaged over the channels,
//! `e = mean_c (x_c − r_c)² / (r_c² + ε)` ([`super::REL_MSE_EPS`]); the image's relMSE is the
//! mean of `e` over pixels. Monte Carlo errors of light transport are often heavy-tailed: one
//! firefly can carry most of an image's squared error, and then a single image's relMSE moves
//! by 10× from seed to seed. So each image also gets the share of its squared error in its
//! worst [`TAIL_FRACTION`] of pixels and a robust relMSE with each pixel's error winsorised
//! at that quantile, and strategies are ranked by the median over seeds of the robust figure,
//! which one outlier cannot flip.

use super::REL_MSE_EPS;
use crate::image::Image;

/// The worst fraction of pixels whose share of the squared error is reported: 0.1%.
pub const TAIL_FRACTION: f64 = 0.001;

/// A strategy is heavy-tailed when its worst 0.1% of pixels carry more than this share of its
/// squared error (mean over seeds). For Gaussian per-pixel errors the worst 0.1% of squared
/// errors (χ² with one degree of freedom) carry 1.3% of the total (`P(χ²₃ > 10.83)`), so 10%
/// is eight times what well-behaved noise gives.
pub const HEAVY_TAIL_SHARE: f64 = 0.1;

/// The reference is good enough to rank the strategies when its own relMSE is under this
/// fraction of the best strategy's: then its noise moves each measured relMSE (the strategy's
/// own plus the reference's) by at most a quarter.
pub const REFERENCE_MARGIN: f64 = 0.25;

/// One image's error against the reference.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct ImageError {
    /// Mean over pixels of the per-pixel relative squared error.
    pub rel_mse: f64,
    /// The same with each pixel's error winsorised at the 99.9th percentile.
    pub rel_mse_robust: f64,
    /// Share of the summed error in the worst 0.1% of pixels (at least one pixel).
    pub tail_share: f64,
    /// Root mean squared error over pixels and channels.
    pub rmse: f64,
    /// The pixels of the worst 0.1% (indices), for marking in the error map.
    #[serde(skip)]
    pub worst: Vec<usize>,
}

/// Per-pixel relative squared error of `img` against `reference`, averaged over channels.
pub fn pixel_errors(img: &Image, reference: &Image) -> Vec<f64> {
    img.pixels
        .iter()
        .zip(&reference.pixels)
        .map(|(a, b)| {
            (0..3)
                .map(|c| {
                    let (x, r) = (a[c] as f64, b[c] as f64);
                    (x - r) * (x - r) / (r * r + REL_MSE_EPS)
                })
                .sum::<f64>()
                / 3.0
        })
        .collect()
}

/// The error of `img` against `reference` (same size), with its tail.
pub fn image_error(img: &Image, reference: &Image) -> ImageError {
    let e = pixel_errors(img, reference);
    let n = e.len().max(1);
    let total: f64 = e.iter().sum();
    let k = ((n as f64 * TAIL_FRACTION).ceil() as usize).clamp(1, n);
    let mut order: Vec<usize> = (0..e.len()).collect();
    order.sort_by(|&i, &j| e[j].total_cmp(&e[i]));
    let worst: Vec<usize> = order[..k.min(order.len())].to_vec();
    let tail: f64 = worst.iter().map(|&i| e[i]).sum();
    // Winsorised at the 99.9th percentile: the worst k pixels take the largest error below them.
    let cap = order.get(k).map_or(0.0, |&i| e[i]);
    let robust: f64 = e.iter().map(|&x| x.min(cap)).sum();
    let se: f64 = img.pixels.iter().zip(&reference.pixels).map(|(a, b)| (*a - *b).as_dvec3().length_squared()).sum();
    ImageError {
        rel_mse: total / n as f64,
        rel_mse_robust: robust / n as f64,
        tail_share: if total > 0.0 { tail / total } else { 0.0 },
        rmse: (se / (3 * n) as f64).sqrt(),
        worst,
    }
}

/// A figure measured once per seed, summarised.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OverSeeds {
    /// Arithmetic mean.
    pub mean: f64,
    /// Median.
    pub median: f64,
    /// 95% confidence interval of the geometric mean (the median of a log-normal figure):
    /// a t-interval on the figure's logarithm, `exp(m ± t₀.₉₇₅,ₖ₋₁ · s / √k)`; `None` with
    /// fewer than two seeds or a non-positive value.
    pub ci95: Option<[f64; 2]>,
}

/// The 97.5th percentile of Student's t with `dof` degrees of freedom (1 to 30; the normal
/// 1.96 beyond): two-sided 95% intervals.
pub fn t975(dof: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
        2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
    ];
    T.get(dof.wrapping_sub(1)).copied().unwrap_or(1.96)
}

/// Mean and sample standard deviation.
fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n.max(1.0);
    let var = if v.len() > 1 { v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0) } else { f64::NAN };
    (m, var.sqrt())
}

/// The median of `v` (the mean of the middle two for an even count).
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => s[n / 2],
        n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
}

/// Summarises one figure over seeds.
pub fn over_seeds(v: &[f64]) -> OverSeeds {
    let (mean, _) = mean_sd(v);
    let ci95 = (v.len() > 1 && v.iter().all(|&x| x > 0.0 && x.is_finite())).then(|| {
        let logs: Vec<f64> = v.iter().map(|x| x.ln()).collect();
        let (m, s) = mean_sd(&logs);
        let half = t975(v.len() - 1) * s / (v.len() as f64).sqrt();
        [(m - half).exp(), (m + half).exp()]
    });
    OverSeeds { mean, median: median(v), ci95 }
}

/// How many times smaller `a`'s figures are than `b`'s: the ratio of their geometric means,
/// with a 95% interval (Welch's t on the logarithms); `None` without two positive values each.
pub fn ratio(a: &[f64], b: &[f64]) -> Option<(f64, [f64; 2])> {
    let ok = |v: &[f64]| v.len() > 1 && v.iter().all(|&x| x > 0.0 && x.is_finite());
    if !ok(a) || !ok(b) {
        return None;
    }
    let la: Vec<f64> = a.iter().map(|x| x.ln()).collect();
    let lb: Vec<f64> = b.iter().map(|x| x.ln()).collect();
    let ((ma, sa), (mb, sb)) = (mean_sd(&la), mean_sd(&lb));
    let (va, vb) = (sa * sa / a.len() as f64, sb * sb / b.len() as f64);
    // Welch–Satterthwaite degrees of freedom.
    let dof = (va + vb).powi(2) / (va * va / (a.len() - 1) as f64 + vb * vb / (b.len() - 1) as f64).max(1e-300);
    let half = t975(dof.floor().max(1.0) as usize) * (va + vb).sqrt();
    let d = mb - ma;
    Some((d.exp(), [(d - half).exp(), (d + half).exp()]))
}

/// The relMSE of the mean `(a + b) / 2` of two independent renders of equal variance, from
/// their difference alone: `Var[(a + b)/2] = E[(a − b)²] / 4` per pixel and channel.
pub fn reference_noise(a: &Image, b: &Image) -> f64 {
    let n = (a.pixels.len() * 3).max(1) as f64;
    let mut sum = 0.0;
    for (x, y) in a.pixels.iter().zip(&b.pixels) {
        for c in 0..3 {
            let (p, q) = (x[c] as f64, y[c] as f64);
            let r = 0.5 * (p + q);
            sum += (p - q) * (p - q) / 4.0 / (r * r + REL_MSE_EPS);
        }
    }
    sum / n
}

/// The image mean's difference from the reference's, and whether it is larger than the noise
/// of both allows.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Bias {
    /// Mean over seeds of the image mean, minus the reference's.
    pub bias: f64,
    /// Standard error of the estimate's mean, from the seeds.
    pub se_estimate: f64,
    /// Standard error of the reference's mean, from its halves; `None` when unknown.
    pub se_reference: Option<f64>,
    /// `|bias|` over [`BIAS_Z`] combined standard errors (never with the reference's unknown).
    pub significant: bool,
}

/// Combined standard errors a difference must exceed to be reported as bias. Six, because the
/// seeds' standard error has few degrees of freedom (with 4 seeds, 3; a t of 6 is then
/// exceeded by chance with probability 0.9%) and several strategies are tested at once.
pub const BIAS_Z: f64 = 6.0;

/// The bias test: image means per seed against the reference's mean, whose standard error is
/// `se_reference` (from two halves: `|mean_a − mean_b| / 2`), or unknown.
pub fn bias(means: &[f64], reference_mean: f64, se_reference: Option<f64>) -> Bias {
    let (m, sd) = mean_sd(means);
    let se_estimate = if means.len() > 1 { sd / (means.len() as f64).sqrt() } else { f64::NAN };
    let combined = (se_estimate.powi(2) + se_reference.unwrap_or(0.0).powi(2)).sqrt();
    let d = m - reference_mean;
    let significant = se_reference.is_some() && combined.is_finite() && d.abs() > BIAS_Z * combined;
    Bias { bias: d, se_estimate, se_reference, significant }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::rng::Rng;
    use glam::Vec3;

    fn flat(n: usize, v: f32) -> Image {
        Image { width: n, height: 1, pixels: vec![Vec3::splat(v); n] }
    }

    /// A planted firefly: 1 pixel of 2000 with an error 10^4 times the others' carries almost
    /// all of the squared error, is named among the worst, and the robust figure ignores it.
    #[test]
    fn a_planted_firefly_is_the_tail() {
        let n = 2000;
        let reference = flat(n, 1.0);
        let mut img = flat(n, 1.01);
        img.pixels[777] = Vec3::splat(2.0);
        let e = image_error(&img, &reference);
        let base = (1.01f32 as f64 - 1.0).powi(2) / (1.0 + REL_MSE_EPS);
        let spike = 1.0 / (1.0 + REL_MSE_EPS);
        assert!((e.rel_mse - (base * 1999.0 + spike) / 2000.0).abs() < 1e-9);
        // Two pixels are the worst 0.1% of 2000: the spike and one ordinary pixel.
        assert_eq!(e.worst.len(), 2);
        assert_eq!(e.worst[0], 777);
        assert!((e.tail_share - (spike + base) / (spike + 1999.0 * base)).abs() < 1e-9);
        assert!(e.tail_share > HEAVY_TAIL_SHARE);
        assert!((e.rel_mse_robust - base).abs() < 1e-12, "{}", e.rel_mse_robust);
    }

    /// Gaussian per-pixel noise is not heavy-tailed: the worst 0.1% carry about 1.3% (the
    /// χ²₁ figure) — here within 0.6% to 2.5% for 10^5 pixels.
    #[test]
    fn gaussian_noise_has_a_thin_tail() {
        let mut rng = Rng::new(3);
        let n = 100_000;
        let reference = flat(n, 1.0);
        let mut gauss = || {
            let (u, v) = (rng.next_f32().max(1e-7) as f64, rng.next_f32() as f64);
            ((-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()) as f32
        };
        let img = Image { width: n, height: 1, pixels: (0..n).map(|_| Vec3::splat(1.0 + 0.01 * gauss())).collect() };
        let e = image_error(&img, &reference);
        assert!(e.tail_share > 0.006 && e.tail_share < 0.025, "{}", e.tail_share);
    }

    /// The interval covers the true geometric mean at about the stated rate: log-normal values
    /// with median 1, 4 seeds, 2000 trials; 95% ± 1.5% (binomial SE 0.5%, three of them).
    #[test]
    fn the_seed_interval_covers_at_its_level() {
        let mut rng = Rng::new(11);
        let mut gauss = || {
            let (u, v) = (rng.next_f32().max(1e-7) as f64, rng.next_f32() as f64);
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        };
        let trials = 2000;
        let covered = (0..trials)
            .filter(|_| {
                let v: Vec<f64> = (0..4).map(|_| (0.8 * gauss()).exp()).collect();
                let [lo, hi] = over_seeds(&v).ci95.unwrap();
                lo <= 1.0 && 1.0 <= hi
            })
            .count();
        let rate = covered as f64 / trials as f64;
        assert!((rate - 0.95).abs() < 0.015, "{rate}");
        assert_eq!(over_seeds(&[2.0]).ci95, None);
        assert_eq!(median(&[3.0, 1.0, 2.0, 10.0]), 2.5);
    }

    /// Two halves of known noise: the estimate matches the planted variance within 5%
    /// (10^5 pixel-channels, so its relative SE is 0.45%).
    #[test]
    fn reference_noise_from_halves_matches_the_planted_variance() {
        let mut rng = Rng::new(5);
        let n = 33_334;
        let mut noisy = || 1.0 + 0.1 * (rng.next_f32() - 0.5) * 12f32.sqrt();
        let a = Image { width: n, height: 1, pixels: (0..n).map(|_| Vec3::new(noisy(), noisy(), noisy())).collect() };
        let b = Image { width: n, height: 1, pixels: (0..n).map(|_| Vec3::new(noisy(), noisy(), noisy())).collect() };
        // Each half has variance 0.01, their mean 0.005; divided by r² + ε ≈ 1.01.
        let want = 0.005 / (1.0 + REL_MSE_EPS);
        let got = reference_noise(&a, &b);
        assert!((got / want - 1.0).abs() < 0.05, "{got} vs {want}");
    }

    #[test]
    fn bias_needs_both_errors_and_a_known_reference() {
        let means = [1.0, 1.02, 0.98, 1.0];
        // SE of the estimate 0.0082: a difference of 0.1 is 12 SE, but only with the
        // reference's own SE known and small.
        assert!(bias(&means, 0.9, Some(0.001)).significant);
        assert!(!bias(&means, 0.9, Some(0.05)).significant);
        assert!(!bias(&means, 0.9, None).significant);
        assert!(!bias(&means, 0.99, Some(0.001)).significant);
    }

    #[test]
    fn ratios_of_geometric_means() {
        let a = [1.0, 2.0, 1.5, 1.2];
        let b: Vec<f64> = a.iter().map(|x| 10.0 * x).collect();
        let (r, [lo, hi]) = ratio(&a, &b).unwrap();
        assert!((r - 10.0).abs() < 1e-9 && lo < 10.0 && hi > 10.0);
        assert!(ratio(&a, &[1.0]).is_none());
    }
}
