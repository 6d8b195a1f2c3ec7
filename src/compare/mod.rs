//! The noise comparison: renders one scene with each sampling strategy, measures each
//! against a reference, fits the convergence rate, and writes pictures and reports.
//!
//! Every strategy is rendered as two independent half-sample films (disjoint sample indices),
//! so the per-pixel variance of the final image is estimated without the reference as
//! `(A - B)² / 4` (Var[(A+B)/2] = Var[A-B]/4 for independent A, B of equal variance).

pub mod draw;
pub mod report;

use crate::image::Image;
use crate::integrator::{Settings, Strategy, World};
use crate::render::{render_pass, Film, RenderOptions};
use crate::scene::Camera;
use std::time::{Duration, Instant};

/// ε in the relative MSE, `mean((x - r)² / (r² + ε))` over pixels and channels.
pub const REL_MSE_EPS: f64 = 1e-2;

/// Error metrics of an image against a reference.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Errors {
    /// Root mean squared error over pixels and channels.
    pub rmse: f64,
    /// Relative MSE: mean of `(x - r)² / (r² + ε)`, ε = [`REL_MSE_EPS`].
    pub rel_mse: f64,
    /// Mean absolute error.
    pub mae: f64,
}

/// Metrics of `img` against `reference` (same size).
pub fn errors(img: &Image, reference: &Image) -> Errors {
    let n = (img.pixels.len() * 3) as f64;
    let (mut se, mut rel, mut ae) = (0.0f64, 0.0f64, 0.0f64);
    for (a, b) in img.pixels.iter().zip(&reference.pixels) {
        for c in 0..3 {
            let (x, r) = (a[c] as f64, b[c] as f64);
            let d = x - r;
            se += d * d;
            rel += d * d / (r * r + REL_MSE_EPS);
            ae += d.abs();
        }
    }
    Errors { rmse: (se / n).sqrt(), rel_mse: rel / n, mae: ae / n }
}

/// Mean over pixels of the channel mean (the "mean image value").
pub fn image_mean(img: &Image) -> f64 {
    img.pixels.iter().map(|p| (p.x + p.y + p.z) as f64 / 3.0).sum::<f64>() / img.pixels.len().max(1) as f64
}

/// One point of a convergence curve.
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct ConvergencePoint {
    /// Samples per pixel.
    pub spp: u32,
    /// Relative MSE at that spp.
    pub rel_mse: f64,
    /// RMSE at that spp.
    pub rmse: f64,
}

/// The outcome of one strategy.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct StrategyReport {
    /// Strategy name.
    pub strategy: String,
    /// Samples per pixel rendered.
    pub spp: u32,
    /// Render time in seconds.
    pub time_s: f64,
    /// Pixel samples per second.
    pub samples_per_s: f64,
    /// Errors against the reference.
    pub errors: Errors,
    /// Mean image value.
    pub mean: f64,
    /// Reference mean image value.
    pub reference_mean: f64,
    /// Mean minus the reference mean.
    pub bias: f64,
    /// Standard error of the mean image value (from the two half images).
    pub mean_se: f64,
    /// Mean per-pixel variance of the image, estimated from the two half images (no reference).
    pub pixel_variance: f64,
    /// Efficiency: 1 / (relative MSE × time).
    pub efficiency: f64,
    /// Error against spp: at 1, 2, 4, … the mean error of the two half films, then the whole image.
    pub convergence: Vec<ConvergencePoint>,
    /// Least-squares slope of log relMSE against log spp (≈ -1 for an unbiased estimator).
    pub slope: f64,
    /// The image file written for this strategy.
    pub image: String,
}

/// Least-squares slope of `log y` against `log x`.
pub(crate) fn loglog_slope(points: &[(f64, f64)]) -> f64 {
    let pts: Vec<(f64, f64)> =
        points.iter().filter(|(x, y)| *x > 0.0 && *y > 0.0).map(|(x, y)| (x.ln(), y.ln())).collect();
    let n = pts.len() as f64;
    if n < 2.0 {
        return f64::NAN;
    }
    let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    sxy / sxx
}

/// How much to render per strategy.
#[derive(Clone, Copy, Debug)]
pub enum Budget {
    /// Equal samples per pixel.
    Spp(u32),
    /// Equal render time (seconds); spp follows.
    Time(f64),
}

/// A strategy's render: the two half films, the combined image, the time and the
/// convergence snapshots (images of the first half at 1, 2, 4, … spp).
pub struct StrategyRun {
    /// Combined image.
    pub image: Image,
    /// First half.
    pub half_a: Image,
    /// Second half.
    pub half_b: Image,
    /// Samples per pixel in all.
    pub spp: u32,
    /// Wall time.
    pub time: Duration,
    /// (spp, image of half A, image of half B) snapshots at powers of two.
    pub snapshots: Vec<(u32, Image, Image)>,
}

/// Renders one strategy with `budget`, as two half films, snapshotting the first half at
/// powers of two. `tick(samples)` reports progress in pixel-samples of one pixel.
pub fn run_strategy(
    world: &World,
    cam: &Camera,
    base: &RenderOptions,
    strategy: Strategy,
    budget: Budget,
    tick: &(dyn Fn(u64) + Sync),
) -> StrategyRun {
    let opts = RenderOptions { settings: Settings { strategy, ..base.settings }, progress: false, ..base.clone() };
    let (w, h) = (opts.width, opts.height);
    // Half B uses sample indices from 2^30 on, disjoint from half A's.
    let mut a = Film::new(w, h);
    let mut b = Film::starting_at(w, h, 1 << 30);
    let mut snapshots = Vec::new();
    let start = Instant::now();
    let mut step = 1u32;
    loop {
        let target = match budget {
            Budget::Spp(n) => (n / 2).max(1),
            Budget::Time(_) => u32::MAX / 4,
        };
        if a.spp >= target {
            break;
        }
        let mut k = step.min(target - a.spp);
        if let Budget::Time(t) = budget {
            // Equal time: size the pass by the time per spp so far, so no strategy overshoots.
            if a.spp > 0 {
                let per = start.elapsed().as_secs_f64() / a.spp as f64;
                let left = (t - start.elapsed().as_secs_f64()).max(0.0);
                k = k.min(((left / per.max(1e-9)) as u32).max(1));
            }
        }
        let pass = crate::render::Pass::default();
        render_pass(world, cam, &mut a, k, &opts, &pass);
        render_pass(world, cam, &mut b, k, &opts, &pass);
        tick(2 * k as u64);
        if a.spp.is_power_of_two() {
            snapshots.push((a.spp, a.image(), b.image()));
        }
        step = a.spp; // doubling passes: 1, 1, 2, 4, …
        if let Budget::Time(t) = budget {
            if start.elapsed().as_secs_f64() >= t {
                break;
            }
        }
    }
    let time = start.elapsed();
    let (ia, ib) = (a.image(), b.image());
    let image =
        Image { width: w, height: h, pixels: ia.pixels.iter().zip(&ib.pixels).map(|(x, y)| (*x + *y) * 0.5).collect() };
    StrategyRun { image, half_a: ia, half_b: ib, spp: a.spp + b.spp, time, snapshots }
}

/// Summarises a strategy's run against the reference.
pub fn report_strategy(strategy: Strategy, run: &StrategyRun, reference: &Image, image_file: &str) -> StrategyReport {
    let e = errors(&run.image, reference);
    let n = run.image.pixels.len() as f64;
    // Per-pixel variance (mean of the channels) from the halves, and the SE of the image mean.
    let (mut var_sum, mut mean_var_sum) = (0.0f64, 0.0f64);
    for (x, y) in run.half_a.pixels.iter().zip(&run.half_b.pixels) {
        let d = *x - *y;
        var_sum += (d.x as f64 * d.x as f64 + d.y as f64 * d.y as f64 + d.z as f64 * d.z as f64) / 3.0 / 4.0;
        let dm = (d.x + d.y + d.z) as f64 / 3.0;
        mean_var_sum += dm * dm / 4.0;
    }
    let mean = image_mean(&run.image);
    let reference_mean = image_mean(reference);
    let secs = run.time.as_secs_f64().max(1e-9);
    let mut convergence: Vec<ConvergencePoint> = run
        .snapshots
        .iter()
        .map(|(spp, ia, ib)| {
            // Two independent realisations at this spp: average their errors.
            let (ea, eb) = (errors(ia, reference), errors(ib, reference));
            ConvergencePoint {
                spp: *spp,
                rel_mse: 0.5 * (ea.rel_mse + eb.rel_mse),
                rmse: (0.5 * (ea.rmse.powi(2) + eb.rmse.powi(2))).sqrt(),
            }
        })
        .collect();
    if convergence.last().is_none_or(|c| c.spp != run.spp) {
        convergence.push(ConvergencePoint { spp: run.spp, rel_mse: e.rel_mse, rmse: e.rmse });
    }
    let slope = loglog_slope(&convergence.iter().map(|c| (c.spp as f64, c.rel_mse)).collect::<Vec<_>>());
    StrategyReport {
        strategy: strategy.name().to_string(),
        spp: run.spp,
        time_s: secs,
        samples_per_s: n * run.spp as f64 / secs,
        errors: e,
        mean,
        reference_mean,
        bias: mean - reference_mean,
        mean_se: mean_var_sum.sqrt() / n,
        pixel_variance: var_sum / n,
        efficiency: 1.0 / (e.rel_mse * secs).max(1e-300),
        convergence,
        slope,
        image: image_file.to_string(),
    }
}
