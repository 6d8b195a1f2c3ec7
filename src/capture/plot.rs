//! Plots of a response curve, PNG and SVG: code value across, exposure in stops up
//! (`log₂ f⁻¹(Z)`, 0 at code 128), one line per channel, as Debevec & Malik's figure 2 shows
//! it with the axes swapped.

use super::response::{Response, LEVELS};
use crate::compare::draw::Canvas;
use crate::Result;
use std::path::Path;

const COLOURS: [[u8; 3]; 3] = [[220, 40, 40], [30, 160, 60], [40, 80, 220]];

/// Writes the curves of `r` to `png` and `svg`.
pub fn plot_response(r: &Response, png: &Path, svg: &Path) -> Result<()> {
    let stops = |v: f64| v / std::f64::consts::LN_2;
    let finite = r.g.iter().flatten().copied().map(stops).filter(|v| v.is_finite());
    let (lo, hi) = finite.fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(v), b.max(v)));
    let (y0, y1) = (lo.floor().min(-1.0), hi.ceil().max(1.0));
    let (w, h, l, r_m, t, b) = (640.0, 420.0, 60.0, 20.0, 30.0, 50.0);
    let px = |z: f64| l + z / (LEVELS - 1) as f64 * (w - l - r_m);
    let py = |v: f64| t + (y1 - v) / (y1 - y0) * (h - t - b);
    let mut c = Canvas::new(w as usize, h as usize, [255, 255, 255]);
    let mut svg_s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    let grey = [210, 210, 210];
    let step = ((y1 - y0) / 10.0).ceil().max(1.0);
    let mut v = y0;
    while v <= y1 + 1e-9 {
        c.line(l, py(v), w - r_m, py(v), 1, grey);
        c.text(8, py(v) as i64 - 4, &format!("{v:+.0}"), 1, [0, 0, 0]);
        svg_s.push_str(&format!(
            "<line x1=\"{l}\" y1=\"{0:.1}\" x2=\"{1}\" y2=\"{0:.1}\" stroke=\"#ddd\"/><text x=\"8\" y=\"{2:.1}\" font-family=\"sans-serif\" font-size=\"12\">{v:+.0}</text>\n",
            py(v), w - r_m, py(v) + 4.0
        ));
        v += step;
    }
    for z in (0..=256).step_by(32).map(|z: usize| z.min(255)) {
        c.line(px(z as f64), t, px(z as f64), h - b, 1, grey);
        c.text(px(z as f64) as i64 - 8, (h - b + 8.0) as i64, &z.to_string(), 1, [0, 0, 0]);
        svg_s.push_str(&format!(
            "<line x1=\"{0:.1}\" y1=\"{t}\" x2=\"{0:.1}\" y2=\"{1}\" stroke=\"#ddd\"/><text x=\"{0:.1}\" y=\"{2}\" font-family=\"sans-serif\" font-size=\"12\" text-anchor=\"middle\">{z}</text>\n",
            px(z as f64), h - b, h - b + 18.0
        ));
    }
    let title = format!("response ({}): exposure in stops against code value", r.method);
    c.text(l as i64, 10, &title, 1, [0, 0, 0]);
    svg_s.push_str(&format!(
        "<text x=\"{l}\" y=\"20\" font-family=\"sans-serif\" font-size=\"14\">{}</text>\n",
        crate::compare::draw::svg_escape(&title)
    ));
    for (ch, g) in r.g.iter().enumerate() {
        let col = COLOURS[ch];
        let pts: Vec<(f64, f64)> =
            g.iter().enumerate().map(|(z, &v)| (px(z as f64), py(stops(v).clamp(y0, y1)))).collect();
        for s in pts.windows(2) {
            c.line(s[0].0, s[0].1, s[1].0, s[1].1, 2, col);
        }
        let poly: Vec<String> = pts.iter().map(|p| format!("{:.1},{:.1}", p.0, p.1)).collect();
        svg_s.push_str(&format!(
            "<polyline fill=\"none\" stroke=\"#{:02x}{:02x}{:02x}\" stroke-width=\"2\" points=\"{}\"/>\n",
            col[0],
            col[1],
            col[2],
            poly.join(" ")
        ));
    }
    svg_s.push_str("</svg>\n");
    crate::image::ldr::write_png_rgb8(png, c.w, c.h, &c.px)?;
    crate::image::atomic::write_bytes_atomic(svg, svg_s.as_bytes())
}
