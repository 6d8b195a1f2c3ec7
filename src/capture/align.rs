//! Aligning hand-held brackets by median threshold bitmaps (Ward 2003, "Fast, Robust Image
//! Registration for Compositing High Dynamic Range Photographs from Hand-Held Exposures",
//! Journal of Graphics Tools 8(2)).
//!
//! Thresholding each frame at its own median grey gives nearly the same bitmap whatever the
//! exposure and the response, so frames can be compared bit for bit: the shift that
//! minimises the XOR of two bitmaps, ignoring pixels within ±4 codes of the median (noise), is
//! found coarse to fine over an image pyramid, ±1 pixel per level, which reaches
//! ±(2^levels − 1) pixels. Translation only, in whole pixels.

use super::frames::Frame;

/// A whole-pixel shift: the frame's pixel `(x + dx, y + dy)` shows what the reference frame
/// shows at `(x, y)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Shift {
    /// Horizontal, pixels (positive: right).
    pub dx: i32,
    /// Vertical, pixels (positive: down).
    pub dy: i32,
}

impl Shift {
    /// The index of the frame's pixel that lines up with the reference's `(x, y)`, clamped
    /// to the frame (the border repeats where a shifted frame has no pixel).
    #[inline]
    pub fn source(&self, x: usize, y: usize, w: usize, h: usize) -> usize {
        let sx = (x as i64 + self.dx as i64).clamp(0, w as i64 - 1) as usize;
        let sy = (y as i64 + self.dy as i64).clamp(0, h as i64 - 1) as usize;
        sy * w + sx
    }
}

/// Codes within this distance of the median are left out of the comparison (Ward's noise
/// exclusion).
const EXCLUSION: u8 = 4;

/// A grey image of 8-bit levels.
struct Grey {
    w: usize,
    h: usize,
    v: Vec<u8>,
}

impl Grey {
    /// Ward's grey, `(54 R + 183 G + 19 B) / 256`.
    fn of(f: &Frame) -> Grey {
        let v = (0..f.width * f.height)
            .map(|i| {
                let g = 54.0 * f.level(i, 0) + 183.0 * f.level(i, 1) + 19.0 * f.level(i, 2);
                (g / 256.0).round().clamp(0.0, 255.0) as u8
            })
            .collect();
        Grey { w: f.width, h: f.height, v }
    }

    /// Half the size, by 2×2 means.
    fn half(&self) -> Grey {
        let (w, h) = (self.w / 2, self.h / 2);
        let mut v = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                let at = |dx: usize, dy: usize| self.v[(2 * y + dy) * self.w + 2 * x + dx] as u32;
                v.push(((at(0, 0) + at(1, 0) + at(0, 1) + at(1, 1) + 2) / 4) as u8);
            }
        }
        Grey { w, h, v }
    }

    /// The threshold bitmap (above the median) and the exclusion bitmap (far from it).
    fn bitmaps(&self) -> (Vec<bool>, Vec<bool>) {
        let mut hist = [0usize; 256];
        self.v.iter().for_each(|&g| hist[g as usize] += 1);
        let (mut acc, mut median) = (0usize, 0u8);
        for (g, &n) in hist.iter().enumerate() {
            acc += n;
            if 2 * acc >= self.v.len() {
                median = g as u8;
                break;
            }
        }
        let tb = self.v.iter().map(|&g| g > median).collect();
        let eb = self.v.iter().map(|&g| g.abs_diff(median) > EXCLUSION).collect();
        (tb, eb)
    }
}

/// The pyramid of a frame, finest first, down to `levels` halvings or about 16 pixels.
fn pyramid(f: &Frame, levels: usize) -> Vec<Grey> {
    let mut p = vec![Grey::of(f)];
    while p.len() <= levels {
        let last = &p[p.len() - 1];
        if last.w.min(last.h) < 32 {
            break;
        }
        p.push(last.half());
    }
    p
}

/// The share of mismatched bits between the reference's bitmaps and the frame's read at `s`,
/// over the pixels the two overlap in (a count alone would favour large shifts, which
/// compare fewer pixels).
fn mismatch(r: &(Vec<bool>, Vec<bool>), f: &(Vec<bool>, Vec<bool>), w: usize, h: usize, s: Shift) -> f64 {
    let (mut n, mut overlap) = (0usize, 0usize);
    for y in 0..h {
        let sy = y as i64 + s.dy as i64;
        if sy < 0 || sy >= h as i64 {
            continue;
        }
        for x in 0..w {
            let sx = x as i64 + s.dx as i64;
            if sx < 0 || sx >= w as i64 {
                continue;
            }
            let (i, j) = (y * w + x, sy as usize * w + sx as usize);
            n += ((r.0[i] != f.0[j]) && r.1[i] && f.1[j]) as usize;
            overlap += 1;
        }
    }
    n as f64 / overlap.max(1) as f64
}

/// The shift of each frame against frame `reference` (whose own shift is zero), searched up
/// to ±(2^levels − 1) pixels.
pub fn align(frames: &[Frame], reference: usize, levels: usize) -> Vec<Shift> {
    let rp = pyramid(&frames[reference], levels);
    let rb: Vec<_> = rp.iter().map(Grey::bitmaps).collect();
    frames
        .iter()
        .enumerate()
        .map(|(k, f)| {
            if k == reference {
                return Shift::default();
            }
            let fp = pyramid(f, levels);
            let mut s = Shift::default();
            for l in (0..rp.len().min(fp.len())).rev() {
                let fb = fp[l].bitmaps();
                let c = Shift { dx: 2 * s.dx, dy: 2 * s.dy };
                let (w, h) = (rp[l].w, rp[l].h);
                let mut best = (f64::INFINITY, c);
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let t = Shift { dx: c.dx + dx, dy: c.dy + dy };
                        let m = mismatch(&rb[l], &fb, w, h, t);
                        if m < best.0 {
                            best = (m, t);
                        }
                    }
                }
                s = best.1;
            }
            s
        })
        .collect()
}
