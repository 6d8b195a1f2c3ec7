//! The comparison's outputs: a labelled grid PNG (every strategy next to the reference at one
//! exposure, with a false-colour relative-error map under each), the convergence plot as PNG
//! and SVG, `report.json` and `report.md`.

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
    /// `"spp"` or `"time"`.
    pub budget: String,
    /// The budget's value (spp, or seconds).
    pub budget_value: f64,
    /// The reference file.
    pub reference: String,
    /// How the reference was made.
    pub reference_source: String,
    /// ε of the relative MSE.
    pub rel_mse_eps: f64,
    /// One entry per strategy.
    pub strategies: Vec<StrategyReport>,
}

const TILE_LABEL: usize = 28;

/// The labelled grid: row 1 the reference and each strategy, row 2 the error maps
/// (|x - r| / (r + 0.05), mean over channels, 0 → dark, ≥ 1 → yellow).
pub fn grid_png(
    path: &Path,
    reference: &Image,
    images: &[(String, &Image, f64)],
    exposure: f32,
    tm: Tonemap,
) -> Result<()> {
    let (w, h) = (reference.width, reference.height);
    let cols = images.len() + 1;
    let cw = w.max(160);
    let mut c = Canvas::new(cols * (cw + 8) + 8, 2 * (h + TILE_LABEL) + 24, [255, 255, 255]);
    let put = |c: &mut Canvas, img: &Image, col: usize, row: usize| {
        let rgb = encode_srgb8(img, exposure, tm);
        c.blit(&rgb, w, h, 8 + col * (cw + 8), TILE_LABEL + row * (h + TILE_LABEL));
    };
    put(&mut c, reference, 0, 0);
    c.text(8, 8, "reference", 2, [0, 0, 0]);
    for (i, (name, img, rel)) in images.iter().enumerate() {
        let col = i + 1;
        put(&mut c, img, col, 0);
        let x = (8 + col * (cw + 8)) as i64;
        c.text(x, 8, name, 2, [0, 0, 0]);
        c.text(x, (TILE_LABEL + h + 10) as i64, &format!("relMSE {rel:.2e}"), 1, [0, 0, 0]);
        let mut err = Vec::with_capacity(w * h * 3);
        for (a, b) in img.pixels.iter().zip(&reference.pixels) {
            let e = ((*a - *b).abs() / (b.abs() + glam::Vec3::splat(0.05))).element_sum() / 3.0;
            err.extend_from_slice(&false_colour(e));
        }
        c.blit(&err, w, h, 8 + col * (cw + 8), 2 * TILE_LABEL + h);
    }
    c.text(8, (2 * TILE_LABEL + h + h / 2) as i64, "rel. error", 1, [0, 0, 0]);
    c.text(8, (2 * TILE_LABEL + h + h / 2 + 12) as i64, "0 .. 1+", 1, [0, 0, 0]);
    write_png_rgb8(path, c.w, c.h, &c.px)
}

fn plot_ranges(reports: &[StrategyReport]) -> (f64, f64, f64, f64) {
    let pts = reports.iter().flat_map(|r| r.convergence.iter()).filter(|p| p.rel_mse > 0.0);
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in pts {
        x0 = x0.min((p.spp as f64).log10());
        x1 = x1.max((p.spp as f64).log10());
        y0 = y0.min(p.rel_mse.log10());
        y1 = y1.max(p.rel_mse.log10());
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if y1 <= y0 {
        y1 = y0 + 1.0;
    }
    (x0.floor(), x1.ceil(), y0.floor(), y1.ceil())
}

/// The log–log convergence plot (relative MSE against spp) as PNG and SVG.
pub fn convergence_plots(png: &Path, svg: &Path, reports: &[StrategyReport]) -> Result<()> {
    let (x0, x1, y0, y1) = plot_ranges(reports);
    let (w, h, l, r, t, b) = (720.0, 480.0, 80.0, 200.0, 30.0, 50.0);
    let px = |x: f64| l + (x - x0) / (x1 - x0) * (w - l - r);
    let py = |y: f64| t + (y1 - y) / (y1 - y0) * (h - t - b);
    // PNG.
    let mut c = Canvas::new(w as usize, h as usize, [255, 255, 255]);
    let grey = [200, 200, 200];
    let mut e = x0;
    while e <= x1 + 1e-9 {
        c.line(px(e), t, px(e), h - b, 1, grey);
        c.text(px(e) as i64 - 12, (h - b + 8.0) as i64, &format!("1e{}", e as i64), 1, [0, 0, 0]);
        e += 1.0;
    }
    let mut e = y0;
    while e <= y1 + 1e-9 {
        c.line(l, py(e), w - r, py(e), 1, grey);
        c.text(8, py(e) as i64 - 4, &format!("1e{}", e as i64), 1, [0, 0, 0]);
        e += 1.0;
    }
    c.line(l, h - b, w - r, h - b, 1, [0, 0, 0]);
    c.line(l, t, l, h - b, 1, [0, 0, 0]);
    c.text((w / 2.0 - 60.0) as i64, (h - 20.0) as i64, "samples per pixel", 1, [0, 0, 0]);
    c.text(8, 8, "relative MSE", 1, [0, 0, 0]);
    let mut svg_lines = String::new();
    for (i, rep) in reports.iter().enumerate() {
        let col = PALETTE[i % PALETTE.len()];
        let pts: Vec<(f64, f64)> = rep
            .convergence
            .iter()
            .filter(|p| p.rel_mse > 0.0)
            .map(|p| (px((p.spp as f64).log10()), py(p.rel_mse.log10())))
            .collect();
        for s in pts.windows(2) {
            c.line(s[0].0, s[0].1, s[1].0, s[1].1, 2, col);
        }
        for p in &pts {
            c.line(p.0 - 2.0, p.1, p.0 + 2.0, p.1, 3, col);
        }
        let ly = t + 16.0 * i as f64;
        c.line(w - r + 12.0, ly + 4.0, w - r + 32.0, ly + 4.0, 2, col);
        c.text((w - r + 38.0) as i64, ly as i64, &format!("{} {:.2}", rep.strategy, rep.slope), 1, [0, 0, 0]);
        let hex = format!("#{:02x}{:02x}{:02x}", col[0], col[1], col[2]);
        let poly: Vec<String> = pts.iter().map(|p| format!("{:.1},{:.1}", p.0, p.1)).collect();
        svg_lines.push_str(&format!(
            "<polyline fill=\"none\" stroke=\"{hex}\" stroke-width=\"2\" points=\"{}\"/>\n",
            poly.join(" ")
        ));
        svg_lines.push_str(&format!(
            "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{hex}\" stroke-width=\"2\"/><text x=\"{:.1}\" y=\"{:.1}\" font-family=\"sans-serif\" font-size=\"12\">{} (slope {:.2})</text>\n",
            w - r + 12.0, ly + 4.0, w - r + 32.0, ly + 4.0, w - r + 38.0, ly + 8.0, svg_escape(&rep.strategy), rep.slope
        ));
    }
    write_png_rgb8(png, c.w, c.h, &c.px)?;
    let mut s = format!("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n");
    let mut e = x0;
    while e <= x1 + 1e-9 {
        s.push_str(&format!("<line x1=\"{0:.1}\" y1=\"{t}\" x2=\"{0:.1}\" y2=\"{1}\" stroke=\"#ccc\"/><text x=\"{0:.1}\" y=\"{2}\" font-family=\"sans-serif\" font-size=\"12\" text-anchor=\"middle\">1e{3}</text>\n", px(e), h - b, h - b + 18.0, e as i64));
        e += 1.0;
    }
    let mut e = y0;
    while e <= y1 + 1e-9 {
        s.push_str(&format!("<line x1=\"{l}\" y1=\"{0:.1}\" x2=\"{1}\" y2=\"{0:.1}\" stroke=\"#ccc\"/><text x=\"{2}\" y=\"{3:.1}\" font-family=\"sans-serif\" font-size=\"12\" text-anchor=\"end\">1e{4}</text>\n", py(e), w - r, l - 6.0, py(e) + 4.0, e as i64));
        e += 1.0;
    }
    s.push_str(&format!("<text x=\"{}\" y=\"{}\" font-family=\"sans-serif\" font-size=\"13\" text-anchor=\"middle\">samples per pixel</text>\n", (l + w - r) / 2.0, h - 10.0));
    s.push_str(&format!("<text x=\"14\" y=\"{}\" font-family=\"sans-serif\" font-size=\"13\" transform=\"rotate(-90 14 {})\" text-anchor=\"middle\">relative MSE</text>\n", h / 2.0, h / 2.0));
    s.push_str(&svg_lines);
    s.push_str("</svg>\n");
    write_bytes_atomic(svg, s.as_bytes())
}

/// `report.md`: a table a person reads, with the grid and the plot embedded.
pub fn markdown(path: &Path, rep: &Report) -> Result<()> {
    let mut s = format!(
        "# relight compare\n\nScene `{}`, probe `{}`, {}×{}, budget: {} = {}. Reference: `{}` ({}).\n\n![grid](grid.png)\n\n![convergence](convergence.svg)\n\n",
        rep.scene, rep.probe, rep.width, rep.height, rep.budget, rep.budget_value, rep.reference, rep.reference_source
    );
    s.push_str("| strategy | spp | time (s) | Msamples/s | RMSE | relMSE | MAE | bias ± SE | pixel variance | efficiency 1/(relMSE·t) | slope |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in &rep.strategies {
        s.push_str(&format!(
            "| {} | {} | {:.2} | {:.2} | {:.4e} | {:.4e} | {:.4e} | {:+.2e} ± {:.1e} | {:.3e} | {:.3e} | {:.2} |\n",
            r.strategy,
            r.spp,
            r.time_s,
            r.samples_per_s / 1e6,
            r.errors.rmse,
            r.errors.rel_mse,
            r.errors.mae,
            r.bias,
            r.mean_se,
            r.pixel_variance,
            r.efficiency,
            r.slope
        ));
    }
    s.push_str(&format!("\nrelMSE = mean over pixels and channels of (x - r)² / (r² + {}). Images: one EXR per strategy beside this file.\n", rep.rel_mse_eps));
    write_bytes_atomic(path, s.as_bytes())
}
