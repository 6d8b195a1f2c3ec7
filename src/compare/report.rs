//! The comparison's outputs: a labelled grid PNG (every strategy next to the reference at one
//! exposure, with a false-colour relative-error map under each, its fireflies marked, and a
//! colour bar), the convergence plot as PNG and SVG, `report.json` and `report.md`.
//!
//! The pictures are drawn by hand (`draw`: an 8×8 bitmap font and lines) rather than with a
//! plotting crate: `plotters`' bitmap backend needs a TrueType font, from the system or
//! shipped with relight, and two log–log plots and a grid do not need more than this.

use super::draw::{false_colour, svg_escape, Canvas, PALETTE};
use super::StrategyReport;
use crate::image::atomic::write_bytes_atomic;
use crate::image::ldr::{encode_srgb8, write_png_rgb8};
use crate::image::tonemap::Tonemap;
use crate::image::Image;
use crate::Result;
use std::path::Path;

/// Everything written to `report.json`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Report {
    /// The scene rendered.
    pub scene: String,
    /// The probe.
    pub probe: String,
    /// Image size.
    pub width: usize,
    /// Image size.
    pub height: usize,
    /// Samples per pixel of the equal-sample renders.
    pub spp: u32,
    /// Seconds per render of the equal-time renders, when measured.
    pub equal_time_s: Option<f64>,
    /// Independent renders per strategy and budget.
    pub seeds: usize,
    /// The reference file.
    pub reference: String,
    /// How the reference was made.
    pub reference_source: String,
    /// ε of the relative MSE.
    pub rel_mse_eps: f64,
    /// The conclusions: the reference's own error and whether it could be trusted, the
    /// rankings and the summary's sentences.
    #[serde(flatten)]
    pub conclusions: super::summary::Conclusions,
    /// One entry per strategy, at equal samples.
    pub strategies: Vec<StrategyReport>,
    /// One entry per strategy, at equal time (empty unless asked for).
    pub strategies_equal_time: Vec<StrategyReport>,
}

const TILE_LABEL: usize = 28;

/// Narrowest tile of the grid: smaller renders are enlarged by a whole factor (nearest).
pub const MIN_TILE: usize = 192;

/// The error map's scale: relative error `|x − r| / (r + 0.05)`, mean over channels, from 0
/// (dark) to this (yellow), clipped above.
const ERROR_SCALE: f32 = 1.0;

/// Marks the firefly pixels (the worst 0.1%) in the error maps.
const FIREFLY: [u8; 3] = [255, 0, 255];

/// An RGB8 image enlarged `k` times (nearest).
fn enlarge(rgb: &[u8], w: usize, h: usize, k: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(rgb.len() * k * k);
    for y in 0..h * k {
        for x in 0..w * k {
            let i = ((y / k) * w + x / k) * 3;
            out.extend_from_slice(&rgb[i..i + 3]);
        }
    }
    out
}

/// One strategy's tile of the grid: its render (seed 0), its error against the reference and
/// the pixels of its worst 0.1%.
pub struct GridImage<'a> {
    /// Strategy name.
    pub name: String,
    /// The render.
    pub image: &'a Image,
    /// Its relative MSE (over seeds) and robust figure, for the label.
    pub rel_mse: f64,
    /// Pixels to mark as fireflies.
    pub worst: Vec<usize>,
}

/// The labelled grid: the top row shows the reference and each strategy's render (seed 0) at
/// one exposure, the bottom row each render's relative error as false colour with its worst
/// 0.1% of pixels marked, and a colour bar gives the scale.
pub fn grid_png(path: &Path, reference: &Image, images: &[GridImage], exposure: f32, tm: Tonemap) -> Result<()> {
    let (w, h) = (reference.width, reference.height);
    let k = MIN_TILE.div_ceil(w).max(1);
    let (tw, th) = (w * k, h * k);
    let cols = images.len() + 1;
    let bar = 40;
    let mut c = Canvas::new(cols * (tw + 8) + 8, 2 * (th + TILE_LABEL) + 40 + bar, [255, 255, 255]);
    let at = |col: usize, row: usize| (8 + col * (tw + 8), TILE_LABEL + row * (th + TILE_LABEL));
    let put = |c: &mut Canvas, rgb: &[u8], col: usize, row: usize| {
        let (x, y) = at(col, row);
        c.blit(&enlarge(rgb, w, h, k), tw, th, x, y);
    };
    put(&mut c, &encode_srgb8(reference, exposure, tm), 0, 0);
    c.text(8, 8, "reference", 2, [0, 0, 0]);
    c.text(8, (TILE_LABEL + th + 8) as i64, "rows: render, seed 0;", 1, [0, 0, 0]);
    c.text(8, (TILE_LABEL + th + 18) as i64, "its relative error", 1, [0, 0, 0]);
    let legend_y = (2 * TILE_LABEL + th + th / 2) as i64;
    c.text(8, legend_y, "error |x-r|/(r+0.05)", 1, [0, 0, 0]);
    c.text(8, legend_y + 12, "magenta: worst 0.1%", 1, FIREFLY);
    c.text(8, legend_y + 24, "pixels (fireflies)", 1, FIREFLY);
    for (i, g) in images.iter().enumerate() {
        let col = i + 1;
        put(&mut c, &encode_srgb8(g.image, exposure, tm), col, 0);
        let (x, _) = at(col, 0);
        c.text(x as i64, 8, &g.name, 2, [0, 0, 0]);
        c.text(x as i64, (TILE_LABEL + th + 10) as i64, &format!("relMSE {:.2e}", g.rel_mse), 1, [0, 0, 0]);
        let mut err = Vec::with_capacity(w * h * 3);
        for (a, b) in g.image.pixels.iter().zip(&reference.pixels) {
            let e = ((*a - *b).abs() / (b.abs() + glam::Vec3::splat(0.05))).element_sum() / 3.0;
            err.extend_from_slice(&false_colour(e / ERROR_SCALE));
        }
        for &p in &g.worst {
            err[3 * p..3 * p + 3].copy_from_slice(&FIREFLY);
        }
        put(&mut c, &err, col, 1);
    }
    // The colour bar under the error maps.
    let (x0, y0) = (8 + tw + 8, 2 * (th + TILE_LABEL) + 8);
    let len = ((cols - 1) * (tw + 8)).saturating_sub(8).max(tw);
    for i in 0..len.max(1) {
        let col = false_colour(i as f32 / (len.max(2) - 1) as f32);
        for y in 0..12 {
            c.set((x0 + i) as i64, (y0 + y) as i64, col);
        }
    }
    c.text(x0 as i64, (y0 + 16) as i64, "0", 1, [0, 0, 0]);
    c.text((x0 + len / 2) as i64 - 12, (y0 + 16) as i64, &format!("{:.1}", ERROR_SCALE / 2.0), 1, [0, 0, 0]);
    c.text((x0 + len) as i64 - 80, (y0 + 16) as i64, &format!("{ERROR_SCALE:.0} or more"), 1, [0, 0, 0]);
    write_png_rgb8(path, c.w, c.h, &c.px)
}

fn plot_ranges(reports: &[StrategyReport]) -> (f64, f64, f64, f64) {
    let pts = reports.iter().flat_map(|r| r.convergence.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in pts {
        let [lo, hi] = p.rel_mse_ci95.unwrap_or([p.rel_mse; 2]);
        for y in [p.rel_mse, lo, hi].into_iter().filter(|y| *y > 0.0 && y.is_finite()) {
            y0 = y0.min(y.log10());
            y1 = y1.max(y.log10());
        }
        x0 = x0.min((p.spp as f64).log10());
        x1 = x1.max((p.spp as f64).log10());
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if y1 <= y0 {
        y1 = y0 + 1.0;
    }
    (x0.floor(), x1.ceil(), y0.floor(), y1.ceil())
}

/// A strategy's curve in plot coordinates: the mean, and the interval's low and high edges.
type Curve = Vec<((f64, f64), (f64, f64), (f64, f64))>;

/// The log–log convergence plot as PNG and SVG: relative MSE (mean over seeds) against spp for
/// each strategy, its 95% interval over seeds as a band, and a line of slope −1, the rate of
/// an unbiased Monte Carlo estimator, for comparison. The legend gives each fitted slope.
pub fn convergence_plots(png: &Path, svg: &Path, reports: &[StrategyReport]) -> Result<()> {
    let (x0, x1, y0, y1) = plot_ranges(reports);
    let plot = Plot { w: 860.0, h: 480.0, l: 80.0, r: 330.0, t: 30.0, b: 50.0, x0, x1, y0, y1 };
    let Plot { w, h, l, r, t, b, .. } = plot;
    let (px, py) = (|x: f64| plot.px(x), |y: f64| plot.py(y));
    let curves: Vec<Curve> = reports
        .iter()
        .map(|rep| {
            rep.convergence
                .iter()
                .filter(|p| p.rel_mse > 0.0)
                .map(|p| {
                    let x = px((p.spp as f64).log10());
                    let [lo, hi] = p.rel_mse_ci95.unwrap_or([p.rel_mse; 2]);
                    ((x, py(p.rel_mse.log10())), (x, py(lo.max(1e-300).log10())), (x, py(hi.log10())))
                })
                .collect()
        })
        .collect();
    // The slope −1 guide: through the first strategy's first point.
    let guide = curves.first().and_then(|c| c.first()).map(|p| {
        let (gx, gy) = p.0;
        let dy = (gx - px(x1)) / (w - l - r) * (x1 - x0) / (y1 - y0) * (h - t - b);
        ((gx, gy), (px(x1), gy - dy))
    });
    write_png_rgb8(png, w as usize, h as usize, &plot_png(&plot, &curves, guide, reports))?;
    let svg_text = plot_svg(&plot, &curves, guide, reports);
    write_bytes_atomic(svg, svg_text.as_bytes())
}

/// The convergence plot's layout: the canvas, its margins (left, right, top, bottom) and the
/// decades each axis shows (log10 of spp and of relMSE).
#[derive(Clone, Copy)]
struct Plot {
    w: f64,
    h: f64,
    l: f64,
    r: f64,
    t: f64,
    b: f64,
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
}

impl Plot {
    /// The canvas x of decade `x`.
    fn px(&self, x: f64) -> f64 {
        self.l + (x - self.x0) / (self.x1 - self.x0) * (self.w - self.l - self.r)
    }
    /// The canvas y of decade `y`, clamped to the plot.
    fn py(&self, y: f64) -> f64 {
        self.t + (self.y1 - y).clamp(0.0, self.y1 - self.y0) / (self.y1 - self.y0) * (self.h - self.t - self.b)
    }
}

/// The whole decades from `lo` to `hi`, for the grid lines.
fn decades(lo: f64, hi: f64) -> impl Iterator<Item = f64> {
    (0..).map(move |k| lo + k as f64).take_while(move |e| *e <= hi + 1e-9)
}

type Guide = Option<((f64, f64), (f64, f64))>;

fn plot_png(plot: &Plot, curves: &[Curve], guide: Guide, reports: &[StrategyReport]) -> Vec<u8> {
    let Plot { w, h, l, r, t, b, x0, x1, y0, y1 } = *plot;
    let (px, py) = (|x: f64| plot.px(x), |y: f64| plot.py(y));
    let mut c = Canvas::new(w as usize, h as usize, [255, 255, 255]);
    let grey = [200, 200, 200];
    for e in decades(x0, x1) {
        c.line(px(e), t, px(e), h - b, 1, grey);
        c.text(px(e) as i64 - 12, (h - b + 8.0) as i64, &format!("1e{}", e as i64), 1, [0, 0, 0]);
    }
    for e in decades(y0, y1) {
        c.line(l, py(e), w - r, py(e), 1, grey);
        c.text(8, py(e) as i64 - 4, &format!("1e{}", e as i64), 1, [0, 0, 0]);
    }
    c.line(l, h - b, w - r, h - b, 1, [0, 0, 0]);
    c.line(l, t, l, h - b, 1, [0, 0, 0]);
    c.text((w / 2.0 - 100.0) as i64, (h - 20.0) as i64, "samples per pixel (log)", 1, [0, 0, 0]);
    c.text(8, 8, "relative MSE (log), mean over seeds; bands: 95% interval", 1, [0, 0, 0]);
    if let Some((a, z)) = guide {
        c.line(a.0, a.1, z.0, z.1, 1, [120, 120, 120]);
    }
    for (i, (rep, pts)) in reports.iter().zip(curves).enumerate() {
        let col = PALETTE[i % PALETTE.len()];
        let pale = col.map(|v| ((v as u16 + 3 * 255) / 4) as u8);
        for p in pts {
            c.line(p.1 .0, p.1 .1, p.2 .0, p.2 .1, 5, pale);
        }
        for s in pts.windows(2) {
            c.line(s[0].0 .0, s[0].0 .1, s[1].0 .0, s[1].0 .1, 2, col);
        }
        let ly = t + 16.0 * i as f64;
        c.line(w - r + 12.0, ly + 4.0, w - r + 32.0, ly + 4.0, 2, col);
        c.text(
            (w - r + 38.0) as i64,
            ly as i64,
            &format!("{}: slope {:.2}, robust {:.2}", rep.strategy, rep.slope, rep.slope_robust),
            1,
            [0, 0, 0],
        );
    }
    let ly = t + 16.0 * reports.len() as f64;
    c.line(w - r + 12.0, ly + 4.0, w - r + 32.0, ly + 4.0, 1, [120, 120, 120]);
    c.text((w - r + 38.0) as i64, ly as i64, "slope -1 (Monte Carlo)", 1, [0, 0, 0]);
    c.px
}

fn plot_svg(plot: &Plot, curves: &[Curve], guide: Guide, reports: &[StrategyReport]) -> String {
    let Plot { w, h, l, r, t, b, x0, x1, y0, y1 } = *plot;
    let (px, py) = (|x: f64| plot.px(x), |y: f64| plot.py(y));
    let font = "font-family=\"sans-serif\" font-size=\"12\"";
    let mut s = format!("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n");
    for e in decades(x0, x1) {
        s.push_str(&format!("<line x1=\"{0:.1}\" y1=\"{t}\" x2=\"{0:.1}\" y2=\"{1}\" stroke=\"#ccc\"/><text x=\"{0:.1}\" y=\"{2}\" {font} text-anchor=\"middle\">1e{3}</text>\n", px(e), h - b, h - b + 18.0, e as i64));
    }
    for e in decades(y0, y1) {
        s.push_str(&format!("<line x1=\"{l}\" y1=\"{0:.1}\" x2=\"{1}\" y2=\"{0:.1}\" stroke=\"#ccc\"/><text x=\"{2}\" y=\"{3:.1}\" {font} text-anchor=\"end\">1e{4}</text>\n", py(e), w - r, l - 6.0, py(e) + 4.0, e as i64));
    }
    s.push_str(&format!("<text x=\"{}\" y=\"{}\" font-family=\"sans-serif\" font-size=\"13\" text-anchor=\"middle\">samples per pixel</text>\n", (l + w - r) / 2.0, h - 10.0));
    s.push_str(&format!("<text x=\"14\" y=\"{}\" font-family=\"sans-serif\" font-size=\"13\" transform=\"rotate(-90 14 {})\" text-anchor=\"middle\">relative MSE (mean over seeds; band: 95% interval)</text>\n", h / 2.0, h / 2.0));
    if let Some((a, z)) = guide {
        s.push_str(&format!(
            "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"#777\" stroke-dasharray=\"6 4\"/>\n",
            a.0, a.1, z.0, z.1
        ));
    }
    for (i, (rep, pts)) in reports.iter().zip(curves).enumerate() {
        let col = PALETTE[i % PALETTE.len()];
        let hex = format!("#{:02x}{:02x}{:02x}", col[0], col[1], col[2]);
        let band: Vec<String> = pts
            .iter()
            .map(|p| format!("{:.1},{:.1}", p.2 .0, p.2 .1))
            .chain(pts.iter().rev().map(|p| format!("{:.1},{:.1}", p.1 .0, p.1 .1)))
            .collect();
        s.push_str(&format!(
            "<polygon fill=\"{hex}\" fill-opacity=\"0.15\" stroke=\"none\" points=\"{}\"/>\n",
            band.join(" ")
        ));
        let line: Vec<String> = pts.iter().map(|p| format!("{:.1},{:.1}", p.0 .0, p.0 .1)).collect();
        s.push_str(&format!(
            "<polyline fill=\"none\" stroke=\"{hex}\" stroke-width=\"2\" points=\"{}\"/>\n",
            line.join(" ")
        ));
        let ly = t + 16.0 * i as f64;
        s.push_str(&format!(
            "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{hex}\" stroke-width=\"2\"/><text x=\"{:.1}\" y=\"{:.1}\" {font}>{}: slope {:.2} (robust {:.2})</text>\n",
            w - r + 12.0, ly + 4.0, w - r + 32.0, ly + 4.0, w - r + 38.0, ly + 8.0, svg_escape(&rep.strategy), rep.slope, rep.slope_robust
        ));
    }
    let ly = t + 16.0 * reports.len() as f64;
    s.push_str(&format!("<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"#777\" stroke-dasharray=\"6 4\"/><text x=\"{:.1}\" y=\"{:.1}\" {font}>slope −1 (Monte Carlo)</text>\n", w - r + 12.0, ly + 4.0, w - r + 32.0, ly + 4.0, w - r + 38.0, ly + 8.0));
    s.push_str("</svg>\n");
    s
}

/// The table rows of one budget's reports.
fn table(s: &mut String, reports: &[StrategyReport]) {
    s.push_str("| strategy | spp | seeds | relMSE mean | median | 95% interval | robust | worst 0.1% share | heavy-tailed | time (s) | efficiency 1/(relMSE·t) | bias ± SE (est., ref.) | slope (mean, robust) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in reports {
        let ci = |c: Option<[f64; 2]>| c.map_or("–".to_string(), |[a, b]| format!("{a:.2e} – {b:.2e}"));
        let bias = format!(
            "{:+.2e} ± {:.1e}, {}{}",
            r.bias.bias,
            r.bias.se_estimate,
            r.bias.se_reference.map_or("unknown".to_string(), |s| format!("{s:.1e}")),
            if r.bias.significant { " **biased**" } else { "" }
        );
        s.push_str(&format!(
            "| {} | {} | {} | {:.3e} | {:.3e} | {} | {:.3e} | {:.1}% | {} | {:.2} | {:.3e} ({}) | {} | {:.2}, {:.2} |\n",
            r.strategy,
            r.spp,
            r.seeds,
            r.rel_mse,
            r.rel_mse_median,
            ci(r.rel_mse_ci95),
            r.rel_mse_robust,
            100.0 * r.tail_share,
            if r.heavy_tailed { "yes" } else { "no" },
            r.time_s,
            r.efficiency,
            ci(r.efficiency_ci95),
            bias,
            r.slope,
            r.slope_robust
        ));
    }
}

/// `report.md`: the summary's sentences, the table of each budget, then the pictures.
pub fn markdown(path: &Path, rep: &Report) -> Result<()> {
    let mut s = format!(
        "# relight compare\n\nScene `{}`, probe `{}`, {}×{}, {} seeds per strategy. Reference: `{}` ({}).\n\n",
        rep.scene, rep.probe, rep.width, rep.height, rep.seeds, rep.reference, rep.reference_source
    );
    for line in &rep.conclusions.summary {
        s.push_str(&format!("- {line}\n"));
    }
    s.push_str(&format!("\n## Equal samples: {} spp\n\n", rep.spp));
    table(&mut s, &rep.strategies);
    if let Some(t) = rep.equal_time_s {
        s.push_str(&format!("\n## Equal time: {t:.2} s per render\n\n"));
        table(&mut s, &rep.strategies_equal_time);
    }
    s.push_str(&format!(
        "\nrelMSE: mean over pixels of the relative squared error, mean_c (x − r)² / (r² + {}). Each figure is over {} independent seeds: the mean, the median and a 95% interval of the geometric mean (a t-interval on log relMSE). *Robust*: the median over seeds of the relMSE with each pixel's error winsorised at the 99.9th percentile; strategies are ranked by it. *Worst 0.1% share*: the part of the squared error carried by the worst 0.1% of pixels; over 10% is *heavy-tailed* (Gaussian noise puts 1.3% there). *Bias*: the image mean's difference from the reference's, reported only beyond 6 combined standard errors.\n\n![grid](grid.png)\n\n*Top: the reference and each strategy's render (seed 0). Bottom: its relative error, with the worst 0.1% of pixels in magenta.*\n\n![convergence](convergence.svg)\n\n*Relative MSE against samples per pixel (mean over seeds, band: 95% interval), with each strategy's fitted slope; an unbiased Monte Carlo estimator converges with slope −1 (dashed).*\n",
        rep.rel_mse_eps, rep.seeds
    ));
    write_bytes_atomic(path, s.as_bytes())
}
