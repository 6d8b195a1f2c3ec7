//! The noise comparison: renders one scene with each sampling strategy, with several
//! independent seeds, measures each render against a reference, and summarises the errors
//! over the seeds with intervals that one lucky or unlucky render cannot hide ([`stats`]); the
//! reference is two independent halves, so its own noise is known ([`Reference`]); a few
//! sentences say what the figures show ([`summary`]); and pictures and reports are written
//! ([`report`]).

pub mod draw;
pub mod report;
pub mod stats;
pub mod summary;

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
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct ConvergencePoint {
    /// Samples per pixel.
    pub spp: u32,
    /// Relative MSE at that spp, mean over seeds.
    pub rel_mse: f64,
    /// Its 95% interval over seeds ([`stats::OverSeeds::ci95`]).
    pub rel_mse_ci95: Option<[f64; 2]>,
    /// The robust relative MSE at that spp, median over seeds.
    pub rel_mse_robust: f64,
}

/// The outcome of one strategy, over its seeds.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct StrategyReport {
    /// Strategy name.
    pub strategy: String,
    /// `"spp"` (equal samples) or `"time"` (equal time).
    pub budget: String,
    /// Samples per pixel per seed (at equal time, the median over seeds).
    pub spp: u32,
    /// Independent renders.
    pub seeds: usize,
    /// Relative MSE, mean over seeds.
    pub rel_mse: f64,
    /// Relative MSE, median over seeds.
    pub rel_mse_median: f64,
    /// 95% interval of the relative MSE's geometric mean over seeds.
    pub rel_mse_ci95: Option<[f64; 2]>,
    /// Median over seeds of the relative MSE with each pixel's error winsorised at the 99.9th
    /// percentile: the figure strategies are ranked by.
    pub rel_mse_robust: f64,
    /// The relative MSE of each seed.
    pub rel_mse_per_seed: Vec<f64>,
    /// Share of the squared error in the worst 0.1% of pixels, mean over seeds.
    pub tail_share: f64,
    /// `tail_share` over [`stats::HEAVY_TAIL_SHARE`].
    pub heavy_tailed: bool,
    /// RMSE, mean over seeds.
    pub rmse: f64,
    /// Render time per seed, mean, in seconds.
    pub time_s: f64,
    /// Pixel samples per second.
    pub samples_per_s: f64,
    /// Efficiency 1 / (relative MSE × time), median over seeds.
    pub efficiency: f64,
    /// Its 95% interval (of the geometric mean over seeds).
    pub efficiency_ci95: Option<[f64; 2]>,
    /// Mean image value, mean over seeds.
    pub mean: f64,
    /// The reference's mean image value.
    pub reference_mean: f64,
    /// The mean's difference from the reference's, and whether it exceeds the noise.
    pub bias: stats::Bias,
    /// Error against spp: at 1, 2, 4, …, mean over seeds.
    pub convergence: Vec<ConvergencePoint>,
    /// Least-squares slope of log relMSE (mean over seeds) against log spp (≈ -1 for an
    /// unbiased estimator whose error is not led by rare outliers).
    pub slope: f64,
    /// The same slope of the robust relative MSE: the rate of the bulk of the pixels, ≈ -1
    /// even when rare fireflies make the mean's slope wander.
    pub slope_robust: f64,
    /// The image file written for this strategy (seed 0's).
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

impl Budget {
    /// `"spp"` or `"time"`.
    pub fn name(&self) -> &'static str {
        match self {
            Budget::Spp(_) => "spp",
            Budget::Time(_) => "time",
        }
    }
}

/// One render of a strategy with one seed: its image, time and the snapshots at 1, 2, 4, …
/// spp.
pub struct SeedRun {
    /// The image.
    pub image: Image,
    /// Samples per pixel.
    pub spp: u32,
    /// Wall time.
    pub time: Duration,
    /// (spp, image) at powers of two.
    pub snapshots: Vec<(u32, Image)>,
}

/// Renders one strategy with `budget` and `seed`, in doubling passes (1, 1, 2, 4, …), keeping
/// the image at each power of two. `tick(samples)` reports progress in samples of one pixel.
pub fn run_seed(
    world: &World,
    cam: &Camera,
    base: &RenderOptions,
    strategy: Strategy,
    budget: Budget,
    seed: u64,
    tick: &(dyn Fn(u64) + Sync),
) -> SeedRun {
    let opts =
        RenderOptions { settings: Settings { strategy, ..base.settings }, progress: false, seed, ..base.clone() };
    let mut film = Film::new(opts.width, opts.height);
    let mut snapshots = Vec::new();
    let start = Instant::now();
    let target = match budget {
        Budget::Spp(n) => n.max(1),
        Budget::Time(_) => u32::MAX / 2,
    };
    let mut step = 1u32;
    while film.spp < target {
        let mut k = step.min(target - film.spp);
        if let Budget::Time(t) = budget {
            // Equal time: size the pass by the time per spp so far, so no strategy overshoots.
            if film.spp > 0 {
                let per = start.elapsed().as_secs_f64() / film.spp as f64;
                let left = (t - start.elapsed().as_secs_f64()).max(0.0);
                k = k.min(((left / per.max(1e-9)) as u32).max(1));
            }
        }
        render_pass(world, cam, &mut film, k, &opts, &crate::render::Pass::default());
        tick(k as u64);
        if film.spp.is_power_of_two() {
            snapshots.push((film.spp, film.image()));
        }
        step = film.spp;
        if matches!(budget, Budget::Time(t) if start.elapsed().as_secs_f64() >= t) {
            break;
        }
    }
    SeedRun { image: film.image(), spp: film.spp, time: start.elapsed(), snapshots }
}

/// The image every strategy is measured against, with its own noise when it is known.
pub struct Reference {
    /// The reference image.
    pub image: Image,
    /// Two independent halves whose mean `image` is, when known.
    pub halves: Option<[Image; 2]>,
    /// How it was made.
    pub source: String,
}

impl Reference {
    /// The mean of two independent halves.
    pub fn from_halves(a: Image, b: Image, source: String) -> Reference {
        let pixels = a.pixels.iter().zip(&b.pixels).map(|(x, y)| (*x + *y) * 0.5).collect();
        let image = Image { width: a.width, height: a.height, pixels };
        Reference { image, halves: Some([a, b]), source }
    }

    /// The reference's own relative MSE, from its halves ([`stats::reference_noise`]).
    pub fn rel_mse(&self) -> Option<f64> {
        self.halves.as_ref().map(|[a, b]| stats::reference_noise(a, b))
    }

    /// The standard error of its mean image value, from its halves (`|m_a − m_b| / 2`).
    pub fn mean_se(&self) -> Option<f64> {
        self.halves.as_ref().map(|[a, b]| 0.5 * (image_mean(a) - image_mean(b)).abs())
    }
}

/// Summarises a strategy's runs (one per seed) against the reference.
pub fn report_strategy(
    strategy: Strategy,
    budget: Budget,
    runs: &[SeedRun],
    reference: &Reference,
    image_file: &str,
) -> StrategyReport {
    let r = &reference.image;
    let errs: Vec<stats::ImageError> = runs.iter().map(|run| stats::image_error(&run.image, r)).collect();
    let rel: Vec<f64> = errs.iter().map(|e| e.rel_mse).collect();
    let robust: Vec<f64> = errs.iter().map(|e| e.rel_mse_robust).collect();
    let secs: Vec<f64> = runs.iter().map(|run| run.time.as_secs_f64().max(1e-9)).collect();
    let eff: Vec<f64> = rel.iter().zip(&secs).map(|(e, t)| 1.0 / (e * t).max(1e-300)).collect();
    let means: Vec<f64> = runs.iter().map(|run| image_mean(&run.image)).collect();
    let (rs, es) = (stats::over_seeds(&rel), stats::over_seeds(&eff));
    let n = len_f(runs);
    let tail_share = errs.iter().map(|e| e.tail_share).sum::<f64>() / n;
    let spp_per_seed: Vec<f64> = runs.iter().map(|run| run.spp as f64).collect();
    let spp = stats::median(&spp_per_seed).round() as u32;
    let pixels = r.pixels.len() as f64;
    let convergence = convergence(runs, r);
    let slope = loglog_slope(&convergence.iter().map(|c| (c.spp as f64, c.rel_mse)).collect::<Vec<_>>());
    let slope_robust = loglog_slope(&convergence.iter().map(|c| (c.spp as f64, c.rel_mse_robust)).collect::<Vec<_>>());
    let time_s = secs.iter().sum::<f64>() / n;
    StrategyReport {
        strategy: strategy.name().to_string(),
        budget: budget.name().to_string(),
        spp,
        seeds: runs.len(),
        rel_mse: rs.mean,
        rel_mse_median: rs.median,
        rel_mse_ci95: rs.ci95,
        rel_mse_robust: stats::median(&robust),
        rel_mse_per_seed: rel.clone(),
        tail_share,
        heavy_tailed: tail_share > stats::HEAVY_TAIL_SHARE,
        rmse: errs.iter().map(|e| e.rmse).sum::<f64>() / n,
        time_s,
        samples_per_s: pixels * spp_per_seed.iter().sum::<f64>() / secs.iter().sum::<f64>(),
        efficiency: es.median,
        efficiency_ci95: es.ci95,
        mean: means.iter().sum::<f64>() / n,
        reference_mean: image_mean(r),
        bias: stats::bias(&means, image_mean(r), reference.mean_se()),
        convergence,
        slope,
        slope_robust,
        image: image_file.to_string(),
    }
}

fn len_f<T>(v: &[T]) -> f64 {
    v.len().max(1) as f64
}

/// The mean over seeds of the relative MSE at each power of two all the seeds reached, and
/// at the final count when that is the same for all.
fn convergence(runs: &[SeedRun], reference: &Image) -> Vec<ConvergencePoint> {
    let common = runs.iter().map(|r| r.snapshots.len()).min().unwrap_or(0);
    let mut out: Vec<ConvergencePoint> =
        (0..common).map(|i| point(runs[0].snapshots[i].0, runs.iter().map(|r| &r.snapshots[i].1), reference)).collect();
    let last = runs.first().map_or(0, |r| r.spp);
    if runs.iter().all(|r| r.spp == last) && out.last().is_none_or(|c| c.spp != last) {
        out.push(point(last, runs.iter().map(|r| &r.image), reference));
    }
    out
}

/// The convergence point of `images` (one per seed) at `spp`.
fn point<'a>(spp: u32, images: impl Iterator<Item = &'a Image>, reference: &Image) -> ConvergencePoint {
    let e: Vec<stats::ImageError> = images.map(|img| stats::image_error(img, reference)).collect();
    let s = stats::over_seeds(&e.iter().map(|e| e.rel_mse).collect::<Vec<_>>());
    let robust = stats::median(&e.iter().map(|e| e.rel_mse_robust).collect::<Vec<_>>());
    ConvergencePoint { spp, rel_mse: s.mean, rel_mse_ci95: s.ci95, rel_mse_robust: robust }
}
