//! Drawing for reports: 8-bit RGB canvases, an 8×8 bitmap font (public-domain `font8x8`
//! glyphs, so no system font is needed), lines, a false-colour map, and SVG text.

/// An 8-bit RGB canvas.
pub struct Canvas {
    /// Width.
    pub w: usize,
    /// Height.
    pub h: usize,
    /// Pixels, RGB, row-major.
    pub px: Vec<u8>,
}

impl Canvas {
    /// A canvas filled with `bg`.
    pub fn new(w: usize, h: usize, bg: [u8; 3]) -> Canvas {
        Canvas { w, h, px: bg.iter().copied().cycle().take(w * h * 3).collect() }
    }

    /// Sets a pixel (ignored outside).
    #[inline]
    pub fn set(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h {
            let i = (y as usize * self.w + x as usize) * 3;
            self.px[i..i + 3].copy_from_slice(&c);
        }
    }

    /// Copies an RGB8 image of `w × h` to `(x0, y0)`.
    pub(crate) fn blit(&mut self, rgb: &[u8], w: usize, h: usize, x0: usize, y0: usize) {
        for y in 0..h {
            for x in 0..w {
                let i = (y * w + x) * 3;
                self.set((x0 + x) as i64, (y0 + y) as i64, [rgb[i], rgb[i + 1], rgb[i + 2]]);
            }
        }
    }

    /// Draws ASCII text with the 8×8 font scaled by `scale`, top-left at `(x, y)`.
    pub fn text(&mut self, x: i64, y: i64, s: &str, scale: i64, c: [u8; 3]) {
        for (k, ch) in s.chars().enumerate() {
            let g = font8x8::legacy::BASIC_LEGACY[if (ch as u32) < 128 { ch as usize } else { b'?' as usize }];
            for (row, bits) in g.iter().enumerate() {
                for col in 0..8 {
                    if bits >> col & 1 == 1 {
                        for dy in 0..scale {
                            for dx in 0..scale {
                                self.set(x + (k as i64 * 8 + col) * scale + dx, y + row as i64 * scale + dy, c);
                            }
                        }
                    }
                }
            }
        }
    }

    /// A line from `(x0, y0)` to `(x1, y1)`, `thick` pixels wide (DDA).
    pub fn line(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, thick: i64, c: [u8; 3]) {
        let n = ((x1 - x0).abs().max((y1 - y0).abs()).ceil() as usize).max(1);
        for i in 0..=n {
            let t = i as f64 / n as f64;
            let (x, y) = ((x0 + (x1 - x0) * t).round() as i64, (y0 + (y1 - y0) * t).round() as i64);
            for dy in -(thick / 2)..=(thick / 2) {
                for dx in -(thick / 2)..=(thick / 2) {
                    self.set(x + dx, y + dy, c);
                }
            }
        }
    }
}

/// A perceptually ordered false-colour map (a coarse viridis approximation) of `t` in [0, 1].
pub(crate) fn false_colour(t: f32) -> [u8; 3] {
    const STOPS: [[f32; 3]; 5] = [
        [0.267, 0.005, 0.329],
        [0.230, 0.322, 0.546],
        [0.128, 0.567, 0.551],
        [0.369, 0.789, 0.383],
        [0.993, 0.906, 0.144],
    ];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 1.0 } * 4.0;
    let i = (t as usize).min(3);
    let f = t - i as f32;
    let c: Vec<u8> = (0..3).map(|k| ((STOPS[i][k] * (1.0 - f) + STOPS[i + 1][k] * f) * 255.0 + 0.5) as u8).collect();
    [c[0], c[1], c[2]]
}

/// Distinct line colours for plots.
pub const PALETTE: [[u8; 3]; 7] =
    [[228, 26, 28], [55, 126, 184], [77, 175, 74], [152, 78, 163], [255, 127, 0], [166, 86, 40], [0, 0, 0]];

/// Escapes text for SVG.
pub(crate) fn svg_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}
