//! Mirror balls in photographs: finding the ball's circle, cropping the photo to it (which
//! is a mirror-ball map, `probe::mapping`'s `sphere`), and merging two views of the ball
//! taken from different sides.
//!
//! Pixel coordinates: `x` from the image's left edge, `y` from its top edge, in pixels, so
//! the pixel `(i, j)` covers `[i, i+1) × [j, j+1)` and its centre is `(i + ½, j + ½)`.
//!
//! **Finding the ball** ([`find_ball`]): the gradient of the log luminance (Sobel), thinned
//! to its ridge along the gradient with sub-pixel positions (a parabola through the three
//! magnitudes), gives edge points with a direction. RANSAC over triples of edge points
//! proposes circles; a circle's score is the number of edge points within 1.5 pixels of it
//! whose gradient points along its radius (within about 25°), so straight edges and texture
//! vote little. The best circle is refined by Gauss–Newton on the geometric distance of its
//! inliers, twice with the inlier band narrowed to 1 pixel.

use crate::image::Image;
use crate::probe::cubemap::CubeMap;
use crate::probe::source::{bilinear, Source};
use crate::sampling::rng::Rng;
use crate::{Error, Result};
use glam::{Quat, Vec2, Vec3};
use std::path::Path;

/// A circle in pixel coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Circle {
    /// Centre, x.
    pub cx: f64,
    /// Centre, y.
    pub cy: f64,
    /// Radius.
    pub r: f64,
}

impl Circle {
    /// Parses `CX,CY,R` (pixels).
    pub fn parse(s: &str) -> Result<Circle> {
        let v: Vec<f64> = s.split(',').filter_map(|t| t.trim().parse().ok()).collect();
        match v[..] {
            [cx, cy, r] if cx.is_finite() && cy.is_finite() && r.is_finite() && r > 0.0 => Ok(Circle { cx, cy, r }),
            _ => Err(Error::Invalid(format!("--ball: {s:?} is not `auto` or CX,CY,R in pixels (R > 0)"))),
        }
    }

    /// An error unless the circle lies inside a `w`×`h` image (half a pixel of slack).
    pub fn check_inside(&self, path: &Path, w: usize, h: usize) -> Result<()> {
        let inside = self.cx - self.r >= -0.5
            && self.cy - self.r >= -0.5
            && self.cx + self.r <= w as f64 + 0.5
            && self.cy + self.r <= h as f64 + 0.5;
        if inside {
            Ok(())
        } else {
            Err(Error::format(
                path,
                format!(
                    "the ball's circle ({:.1}, {:.1}) radius {:.1} is not inside the {w}×{h} image",
                    self.cx, self.cy, self.r
                ),
            ))
        }
    }
}

/// An edge point: sub-pixel position and unit gradient direction.
#[derive(Clone, Copy, Debug)]
struct Edge {
    p: Vec2,
    g: Vec2,
}

/// The edge points of `img`: ridges of the log-luminance gradient above the 90th percentile
/// of its magnitude.
fn edges(img: &Image) -> Vec<Edge> {
    let (w, h) = (img.width, img.height);
    let l: Vec<f32> = img.pixels.iter().map(|&p| (crate::image::luminance(p).max(0.0) + 1e-4).ln()).collect();
    let at = |x: usize, y: usize| l[y * w + x];
    let mut grad = vec![Vec2::ZERO; w * h];
    for y in 1..h.saturating_sub(1) {
        for x in 1..w.saturating_sub(1) {
            let gx = at(x + 1, y - 1) + 2.0 * at(x + 1, y) + at(x + 1, y + 1)
                - at(x - 1, y - 1)
                - 2.0 * at(x - 1, y)
                - at(x - 1, y + 1);
            let gy = at(x - 1, y + 1) + 2.0 * at(x, y + 1) + at(x + 1, y + 1)
                - at(x - 1, y - 1)
                - 2.0 * at(x, y - 1)
                - at(x + 1, y - 1);
            grad[y * w + x] = Vec2::new(gx, gy) / 8.0;
        }
    }
    let mut mags: Vec<f32> = grad.iter().map(|g| g.length()).filter(|&m| m > 0.0).collect();
    if mags.is_empty() {
        return Vec::new();
    }
    let k = mags.len() * 9 / 10;
    let (_, &mut threshold, _) = mags.select_nth_unstable_by(k, f32::total_cmp);
    let mag = |x: i64, y: i64| {
        if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
            0.0
        } else {
            grad[y as usize * w + x as usize].length()
        }
    };
    let mut out = Vec::new();
    for y in 1..h.saturating_sub(1) {
        for x in 1..w.saturating_sub(1) {
            let g = grad[y * w + x];
            let m = g.length();
            if m < threshold || m <= 0.0 {
                continue;
            }
            let d = g / m;
            // The neighbours along the gradient, to the nearest of the 8 directions.
            let (sx, sy) = (d.x.round() as i64, d.y.round() as i64);
            let (a, b) = (mag(x as i64 - sx, y as i64 - sy), mag(x as i64 + sx, y as i64 + sy));
            if m < a || m < b {
                continue;
            }
            let den = a - 2.0 * m + b;
            let off = if den < 0.0 { (0.5 * (a - b) / den).clamp(-0.5, 0.5) } else { 0.0 };
            let step = Vec2::new(sx as f32, sy as f32);
            let p = Vec2::new(x as f32 + 0.5, y as f32 + 0.5) + step * off;
            out.push(Edge { p, g: d });
        }
    }
    out
}

/// The circle through three points, if they are not collinear.
fn circle3(a: Vec2, b: Vec2, c: Vec2) -> Option<Circle> {
    let (a, b, c) = (a.as_dvec2(), b.as_dvec2(), c.as_dvec2());
    let d = 2.0 * (a.x * (b.y - c.y) + b.x * (c.y - a.y) + c.x * (a.y - b.y));
    if d.abs() < 1e-9 {
        return None;
    }
    let (a2, b2, c2) = (a.length_squared(), b.length_squared(), c.length_squared());
    let cx = (a2 * (b.y - c.y) + b2 * (c.y - a.y) + c2 * (a.y - b.y)) / d;
    let cy = (a2 * (c.x - b.x) + b2 * (a.x - c.x) + c2 * (b.x - a.x)) / d;
    let r = ((a.x - cx).powi(2) + (a.y - cy).powi(2)).sqrt();
    Some(Circle { cx, cy, r })
}

/// True if edge `e` lies within `band` pixels of `c` with its gradient along the radius.
fn supports(c: &Circle, e: &Edge, band: f64) -> bool {
    let v = e.p.as_dvec2() - glam::DVec2::new(c.cx, c.cy);
    let dist = v.length();
    if (dist - c.r).abs() > band || dist < 1e-9 {
        return false;
    }
    (v / dist).dot(e.g.as_dvec2()).abs() > 0.9
}

/// Gauss–Newton on `Σ (|p − c| − r)²` over the edges that support `c` within `band`.
fn refine(c: Circle, edges: &[Edge], band: f64) -> Circle {
    let mut c = c;
    for _ in 0..10 {
        let (mut jtj, mut jtr) = (nalgebra::Matrix3::<f64>::zeros(), nalgebra::Vector3::<f64>::zeros());
        for e in edges.iter().filter(|e| supports(&c, e, band)) {
            let (dx, dy) = (e.p.x as f64 - c.cx, e.p.y as f64 - c.cy);
            let d = (dx * dx + dy * dy).sqrt();
            let j = nalgebra::Vector3::new(-dx / d, -dy / d, -1.0);
            jtj += j * j.transpose();
            jtr += j * (d - c.r);
        }
        let Some(step) = jtj.lu().solve(&(-jtr)) else { break };
        c = Circle { cx: c.cx + step[0], cy: c.cy + step[1], r: c.r + step[2] };
        if step.norm() < 1e-4 {
            break;
        }
    }
    c
}

/// Finds the mirror ball in `img`: the circle, of radius between 4% and 50% of the image's
/// smaller side and inside the image, that the most edge points support. An error naming
/// `path` when no circle is supported along at least a third of its circumference.
pub fn find_ball(img: &Image, path: &Path) -> Result<Circle> {
    let e = edges(img);
    let side = img.width.min(img.height) as f64;
    let (r_min, r_max) = (0.04 * side, 0.5 * side);
    let fail = || Error::format(path, "no mirror ball found: give its circle with --ball CX,CY,R");
    if e.len() < 3 {
        return Err(fail());
    }
    let mut rng = Rng::new(0x0ba1_1f17);
    let mut best: Option<(usize, Circle)> = None;
    let pick = |rng: &mut Rng| e[((rng.next_f32() * e.len() as f32) as usize).min(e.len() - 1)];
    for _ in 0..4000 {
        let (a, b, c) = (pick(&mut rng), pick(&mut rng), pick(&mut rng));
        let Some(circle) = circle3(a.p, b.p, c.p) else { continue };
        if !(r_min..=r_max).contains(&circle.r) || circle.check_inside(path, img.width, img.height).is_err() {
            continue;
        }
        if ![a, b, c].iter().all(|p| supports(&circle, p, 1.5)) {
            continue;
        }
        let score = e.iter().filter(|p| supports(&circle, p, 1.5)).count();
        if best.is_none_or(|(s, _)| score > s) {
            best = Some((score, circle));
        }
    }
    let (_, c) = best.ok_or_else(fail)?;
    let c = refine(refine(c, &e, 1.5), &e, 1.0);
    let support = e.iter().filter(|p| supports(&c, p, 1.0)).count() as f64;
    if support < (2.0 * std::f64::consts::PI * c.r) / 3.0 {
        return Err(fail());
    }
    c.check_inside(path, img.width, img.height)?;
    Ok(c)
}

/// The part of `img` inside `c`, resampled to a `size`×`size` mirror-ball map (2×2
/// supersampled bilinear; black outside the disk).
pub fn crop_ball(img: &Image, c: &Circle, size: usize) -> Image {
    let mut out = Image::new(size, size);
    for j in 0..size {
        for i in 0..size {
            let mut acc = Vec3::ZERO;
            let mut n = 0;
            for (sx, sy) in [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)] {
                let (u, v) = ((i as f64 + sx) / size as f64, (j as f64 + sy) / size as f64);
                let (s, t) = (2.0 * u - 1.0, 2.0 * v - 1.0);
                if s * s + t * t > 1.0 {
                    continue;
                }
                acc += bilinear(img, Vec2::new((c.cx + s * c.r) as f32, (c.cy + t * c.r) as f32), false);
                n += 1;
            }
            if n > 0 {
                out.pixels[j * size + i] = acc / n as f32;
            }
        }
    }
    out
}

/// How well a mirror-ball view seen along −Z samples direction `d` (in the view's frame):
/// `w = sin²θ · cos²(θ/2) = (1 − z²)(1 + z)/2`, with θ the angle from the camera axis
/// (+Z). It is 0 at the centre of the ball, which shows the camera and the photographer, and
/// at the rim, which smears everything behind the ball; largest near θ = 70°.
#[inline]
pub fn view_weight(d: Vec3) -> f32 {
    (1.0 - d.z * d.z).max(0.0) * (1.0 + d.z) * 0.5
}

/// Merges two mirror-ball maps of one place: `a` seen from the reference side, `b` after the
/// camera has moved `angle_deg` about the vertical axis (a right-handed rotation about +Y: at
/// 90°, view A's camera on +Z, view B's on +X, both looking at the ball). Each texel of the
/// `n`-sized cube map is the [`view_weight`]-weighted mean of the two views (2×2 supersampled).
pub fn merge_views(a: &Image, b: &Image, angle_deg: f32, n: usize) -> CubeMap {
    let (sa, sb) = (Source::Sphere(a), Source::Sphere(b));
    let to_b = Quat::from_rotation_y(-angle_deg.to_radians());
    CubeMap::from_fn(n, |f, x, y| {
        let mut acc = Vec3::ZERO;
        for (dx, dy) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
            let ab = |i: usize, o: f32| 2.0 * (i as f32 + 0.5 + o) / n as f32 - 1.0;
            let d = crate::cube::cube_face_to_dir(f, ab(x, dx), ab(y, dy)).normalize();
            let db = to_b * d;
            let (wa, wb) = (view_weight(d), view_weight(db));
            let (wa, wb) = if wa + wb > 1e-6 { (wa, wb) } else { (0.5, 0.5) };
            acc += (sa.lookup(d) * wa + sb.lookup(db) * wb) / (wa + wb);
        }
        acc * 0.25
    })
}
