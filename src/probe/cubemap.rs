//! The in-memory cube map at the centre of the probe module: six `n × n` faces oriented as in
//! [`super::mapping::FACES`], with exact texel solid angles and bilinear lookups that are
//! continuous across face edges (each face keeps a one-texel border copied from its neighbours).

use crate::cube::{cube_dir_to_face, cube_face_to_dir, texel_coord};

/// The exact solid angle of every texel of an `n × n` face, from the `(n + 1)²` corner values
/// of `F(a, b) = atan2(a b, sqrt(a² + b² + 1))`: texel `(x, y)` subtends
/// `F(a1,b1) - F(a0,b1) - F(a1,b0) + F(a0,b0)` (the same as
/// [`super::mapping::cube_texel_solid_angle`], with each corner evaluated once).
fn solid_angle_table(n: usize) -> Vec<f32> {
    let c = |i: usize| 2.0 * i as f64 / n as f64 - 1.0;
    let m = n + 1;
    let mut f = vec![0.0f64; m * m];
    for j in 0..m {
        let b = c(j);
        for i in 0..m {
            let a = c(i);
            f[j * m + i] = (a * b).atan2((a * a + b * b + 1.0).sqrt());
        }
    }
    let mut out = Vec::with_capacity(n * n);
    for y in 0..n {
        for x in 0..n {
            let v = f[(y + 1) * m + x + 1] - f[(y + 1) * m + x] - f[y * m + x + 1] + f[y * m + x];
            out.push(v as f32);
        }
    }
    out
}
use glam::Vec3;

/// A cube map of linear RGB radiance.
#[derive(Clone, Debug)]
pub struct CubeMap {
    n: usize,
    texels: Vec<Vec3>,
    padded: Vec<Vec3>,
    solid_angle: Vec<f32>,
}

impl CubeMap {
    /// A cube map from `6 n²` texels in face order, row-major within a face.
    pub fn new(n: usize, texels: Vec<Vec3>) -> Self {
        assert!(n > 0 && texels.len() == 6 * n * n, "CubeMap::new: bad size");
        let solid_angle = solid_angle_table(n);
        let mut c = CubeMap { n, texels, padded: Vec::new(), solid_angle };
        c.rebuild_border();
        c
    }

    /// A cube map whose texel `(face, x, y)` is `f(face, x, y)`.
    pub fn from_fn(n: usize, f: impl Fn(usize, usize, usize) -> Vec3 + Sync) -> Self {
        use rayon::prelude::*;
        let texels: Vec<Vec3> = (0..6 * n * n)
            .into_par_iter()
            .map(|i| {
                let (face, r) = (i / (n * n), i % (n * n));
                f(face, r % n, r / n)
            })
            .collect();
        CubeMap::new(n, texels)
    }

    /// A constant cube map.
    pub fn constant(n: usize, c: Vec3) -> Self {
        CubeMap::new(n, vec![c; 6 * n * n])
    }

    /// Face size in texels.
    pub fn size(&self) -> usize {
        self.n
    }

    /// All `6 n²` texels, face-major.
    pub fn texels(&self) -> &[Vec3] {
        &self.texels
    }

    /// Index of texel `(face, x, y)` in [`Self::texels`].
    #[inline]
    pub fn index(&self, face: usize, x: usize, y: usize) -> usize {
        (face * self.n + y) * self.n + x
    }

    /// Texel `(face, x, y)`.
    #[inline]
    pub fn texel(&self, face: usize, x: usize, y: usize) -> Vec3 {
        self.texels[self.index(face, x, y)]
    }

    /// The solid angles of one face's texels, row-major (the same for every face).
    pub fn solid_angles(&self) -> &[f32] {
        &self.solid_angle
    }

    /// Exact solid angle of texel `(x, y)` (the same on every face).
    #[inline]
    pub fn texel_solid_angle(&self, x: usize, y: usize) -> f32 {
        self.solid_angle[y * self.n + x]
    }

    /// The face coordinates `(a, b)` of the centre of texel `(x, y)`.
    #[inline]
    pub fn texel_center_ab(&self, x: usize, y: usize) -> (f32, f32) {
        let n = self.n as f32;
        (2.0 * (x as f32 + 0.5) / n - 1.0, 2.0 * (y as f32 + 0.5) / n - 1.0)
    }

    /// The unit direction through the centre of texel `(face, x, y)`.
    #[inline]
    pub fn texel_dir(&self, face: usize, x: usize, y: usize) -> Vec3 {
        let (a, b) = self.texel_center_ab(x, y);
        cube_face_to_dir(face, a, b).normalize()
    }

    /// The texel `(face, x, y)` containing direction `d`.
    #[inline]
    pub fn texel_of(&self, d: Vec3) -> (usize, usize, usize) {
        let (f, a, b) = cube_dir_to_face(d);
        (f, texel_coord(a, self.n), texel_coord(b, self.n))
    }

    /// The value of the texel containing `d` (piecewise-constant reconstruction).
    #[inline]
    pub(crate) fn lookup_nearest(&self, d: Vec3) -> Vec3 {
        let (f, x, y) = self.texel_of(d);
        self.texel(f, x, y)
    }

    /// Bilinear lookup, continuous across face edges.
    #[inline]
    pub fn lookup(&self, d: Vec3) -> Vec3 {
        let (f, a, b) = cube_dir_to_face(d);
        let n = self.n;
        let p = n + 2;
        // Padded coordinates, shifted by half a texel so that texel i of the face (padded index
        // i + 1) sits at integer position i + 1; the range is [0.5, n + 0.5].
        let px = ((a + 1.0) * 0.5 * n as f32 + 0.5).clamp(0.0, n as f32 + 0.999);
        let py = ((b + 1.0) * 0.5 * n as f32 + 0.5).clamp(0.0, n as f32 + 0.999);
        let (x0, y0) = (px as usize, py as usize);
        let (x0, y0) = (x0.min(n), y0.min(n));
        let (fx, fy) = (px - x0 as f32, py - y0 as f32);
        let base = f * p * p;
        let t = |x: usize, y: usize| self.padded[base + y * p + x];
        let top = t(x0, y0).lerp(t(x0 + 1, y0), fx);
        let bot = t(x0, y0 + 1).lerp(t(x0 + 1, y0 + 1), fx);
        top.lerp(bot, fy)
    }

    /// Total power `∫ L dω` per channel (exact texel solid angles, summed in f64).
    pub fn power(&self) -> [f64; 3] {
        let mut acc = [0.0f64; 3];
        let nn = self.n * self.n;
        for (i, t) in self.texels.iter().enumerate() {
            let w = self.solid_angle[i % nn] as f64;
            for c in 0..3 {
                acc[c] += t[c] as f64 * w;
            }
        }
        acc
    }

    /// Applies `f` to every texel (and refreshes the borders).
    pub fn map(&mut self, f: impl Fn(Vec3) -> Vec3) {
        for t in &mut self.texels {
            *t = f(*t);
        }
        self.rebuild_border();
    }

    /// Fills the one-texel border of every face from the neighbouring faces: a border texel
    /// copies the neighbour's texel that its (extrapolated) centre direction falls in, which is
    /// the neighbour's edge texel adjacent across the edge; border corners average the three
    /// texels that meet at the cube corner.
    fn rebuild_border(&mut self) {
        let n = self.n;
        let p = n + 2;
        let mut padded = vec![Vec3::ZERO; 6 * p * p];
        for f in 0..6 {
            for py in 0..p {
                for px in 0..p {
                    let inside_x = (1..=n).contains(&px);
                    let inside_y = (1..=n).contains(&py);
                    let v = if inside_x && inside_y {
                        self.texel(f, px - 1, py - 1)
                    } else if inside_x || inside_y {
                        let a = 2.0 * (px as f32 - 0.5) / n as f32 - 1.0;
                        let b = 2.0 * (py as f32 - 0.5) / n as f32 - 1.0;
                        let (g, x, y) = self.texel_of(cube_face_to_dir(f, a, b));
                        self.texel(g, x, y)
                    } else {
                        Vec3::ZERO // corners: filled below
                    };
                    padded[(f * p + py) * p + px] = v;
                }
            }
            for (cx, cy, dx, dy) in
                [(0, 0, 1, 1), (p - 1, 0, p - 2, 1), (0, p - 1, 1, p - 2), (p - 1, p - 1, p - 2, p - 2)]
            {
                let at = |x: usize, y: usize| padded[(f * p + y) * p + x];
                let v = (at(dx, dy) + at(cx, dy) + at(dx, cy)) / 3.0;
                padded[(f * p + cy) * p + cx] = v;
            }
        }
        self.padded = padded;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solid_angle_table_matches_the_per_texel_formula() {
        let n = 37;
        let t = solid_angle_table(n);
        for y in 0..n {
            for x in 0..n {
                let e = crate::probe::mapping::cube_texel_solid_angle(n, x, y);
                assert!((t[y * n + x] as f64 - e).abs() < 1e-7 * e.max(1e-3), "({x},{y})");
            }
        }
    }

    #[test]
    fn texel_of_inverts_texel_dir() {
        let c = CubeMap::constant(7, Vec3::ONE);
        for f in 0..6 {
            for y in 0..7 {
                for x in 0..7 {
                    assert_eq!(c.texel_of(c.texel_dir(f, x, y)), (f, x, y));
                }
            }
        }
    }

    #[test]
    fn bilinear_reproduces_texel_centres_and_is_continuous_on_edges() {
        // A smooth function of direction: lookups at texel centres return the texel, and the
        // two sides of every face edge agree.
        let g = |d: Vec3| Vec3::new(1.0 + d.x, 1.0 + 0.5 * d.y, 2.0 + d.z * d.x);
        let n = 32;
        let c = CubeMap::from_fn(n, |f, x, y| g(CubeMap::constant(n, Vec3::ZERO).texel_dir(f, x, y)));
        for f in 0..6 {
            for (x, y) in [(3, 4), (10, 20), (31, 0)] {
                assert!((c.lookup(c.texel_dir(f, x, y)) - c.texel(f, x, y)).length() < 1e-5);
            }
        }
        // Directions on a face edge, nudged to either side.
        let mut rng = crate::sampling::rng::Rng::new(5);
        let mut worst = 0.0f32;
        for _ in 0..20000 {
            let d = crate::sampling::warp::uniform_sphere(rng.next_vec2());
            let (f, a, b) = cube_dir_to_face(d);
            // Project onto the nearest edge of the face.
            let (a2, b2) = if a.abs() > b.abs() { (a.signum(), b) } else { (a, b.signum()) };
            let e = cube_face_to_dir(f, a2, b2).normalize();
            let t = if a.abs() > b.abs() {
                crate::probe::mapping::FACES[f].right * a.signum()
            } else {
                crate::probe::mapping::FACES[f].down * b.signum()
            };
            let inside = (e - 1e-4 * t).normalize();
            let outside = (e + 1e-4 * t).normalize();
            worst = worst.max((c.lookup(inside) - c.lookup(outside)).length());
        }
        // Continuity: the jump across an edge is of the order of the nudge (1e-4 rad), far below
        // one texel's variation (2/32 rad · |∇g| ≈ 0.1).
        assert!(worst < 2e-3, "edge discontinuity {worst}");
    }
}
