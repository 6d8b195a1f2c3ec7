//! The environment light: a cube-map probe in which every texel is a light, sampled in
//! proportion to its power.
//!
//! Weights are `luminance(L_i) · Δω_i` over all `6 n²` texels, laid out as one grid of `6n`
//! rows (face-major: row = face · n + y) by `n` columns, sampled with a marginal/conditional
//! distribution or alias tables. A chosen texel is sampled uniformly in its face coordinates
//! `(a, b)`, so the pdf in solid angle at the chosen point is exact:
//!
//! `p(ω) = P(texel) / (2/n)² · (1 + a² + b²)^{3/2}`
//!
//! since `dω = da db / (1 + a² + b²)^{3/2}` on a cube face. Radiance is looked up as the
//! texel's constant value (piecewise-constant reconstruction), the function that is sampled,
//! so the distribution is positive wherever the radiance is and MIS weights are exact.
//!
//! Optional MIS compensation (Karlík, Šik, Vévoda, Skřivan, Křivánek 2019, "MIS
//! Compensation: Optimizing Sampling Techniques in Multiple Importance Sampling", as used by
//! pbrt-v4's `ImageInfiniteLight`): weights `max(0, luminance - mean) · Δω`, which leaves the
//! dim texels to BSDF sampling. That distribution is zero where radiance is positive, so it
//! is unbiased only inside MIS with a technique that covers the whole sphere.
//!
//! Optional per-normal distributions ([`super::env_bins`]): light sampling at a surface that
//! only reflects draws from the cosine-weighted distribution of its normal's bin ([`Facing`]),
//! a defensive mixture with the plain one.
//!
//! Rotation about +Y and an intensity scale are applied on the fly, without rebuilding.

use super::env_bins::{normal_bin, NormalBins, DEFENSIVE, NORMAL_BINS};
use crate::cube::{cube_dir_to_face, cube_face_to_dir, texel_coord, texel_pdf_factor};
use crate::image::luminance;
use crate::intdiv::DivU32;
use crate::probe::mapping::rotate_y;
use crate::probe::CubeMap;
use crate::sampling::alias::AliasTable;
use crate::sampling::distrib::Distribution2D;
use glam::{Vec2, Vec3};

/// Memory an environment light takes per cube texel at most, beyond the cube map itself: the
/// texel weights (4 B), the texel sampler (pmf and CDF or alias entries, 12 B), the normal
/// bins' per-cell texel distributions (12 B) and a cleaned copy of the cube when it holds
/// NaN, infinite or negative texels (12 B), rounded up.
pub const ENV_BYTES_PER_TEXEL: u64 = 48;

/// How the environment light is built.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EnvLightOptions {
    /// Use MIS-compensated weights (only unbiased together with BSDF sampling under MIS).
    pub compensated: bool,
    /// Use alias tables (O(1)) instead of inverse-CDF binary search for the discrete choice:
    /// faster per sample, but they send neighbouring numbers to unrelated texels, so stratified
    /// (Sobol) numbers lose their stratification; `relight render` uses the CDF.
    pub alias: bool,
    /// Rotation about +Y in degrees (counter-clockwise seen from above).
    pub rotate_y_deg: f32,
    /// Radiance scale (1 = as in the file).
    pub intensity: f32,
    /// Also build the cosine-weighted distributions per normal bin ([`EnvLight::facing`]).
    pub normal_bins: bool,
}

/// Which distribution light sampling draws from at a surface: the plain one ([`Facing::ANY`])
/// or that of a bin of normals, possibly mixed with that of a bin of mirror directions
/// ([`EnvLight::facing`], [`EnvLight::facing_lobe`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Facing {
    /// Cosine-set bin of the normal (`u32::MAX`: the plain distribution).
    n: u32,
    /// Lobe-set bin of the mirror direction.
    r: u32,
    /// Weight of the lobe set in the mixture.
    w: f32,
}

impl Facing {
    /// The distribution over the whole sphere (for surfaces that transmit, and for lights
    /// built without normal bins).
    pub const ANY: Facing = Facing { n: u32::MAX, r: 0, w: 0.0 };
}

impl EnvLightOptions {
    /// Plain weights, inverse-CDF sampling, no rotation, intensity 1.
    pub fn new() -> Self {
        EnvLightOptions { intensity: 1.0, ..Default::default() }
    }
}

/// A sampled environment direction.
#[derive(Clone, Copy, Debug)]
pub struct EnvSample {
    /// Unit direction towards the environment (world space).
    pub dir: Vec3,
    /// Radiance arriving from `dir`.
    pub radiance: Vec3,
    /// Pdf of `dir` in solid angle.
    pub pdf: f32,
}

/// One texel of the flat alias table: Walker's threshold and alias (a column of the same
/// row), plus the texel's joint pmf, so that the discrete choice touches one or two bins.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C)]
struct EnvBin {
    q: f32,
    alias: u32,
    pmf: f32,
}

/// Alias tables over the `6n × n` texel grid: one over rows, one per row, all rows in one
/// flat array (Vose's method with reused scratch buffers).
#[derive(Clone, Debug)]
struct FlatAlias {
    n: usize,
    rows: AliasTable,
    bins: Vec<EnvBin>,
    /// The joint pmf again, 4 bytes a texel, for `pdf` lookups (cache-friendlier than the bins).
    pmf: Vec<f32>,
}

impl FlatAlias {
    fn new(weights: &[f32], n: usize) -> FlatAlias {
        use rayon::prelude::*;
        let row_sums: Vec<f32> =
            weights.par_chunks(n).map(|r| r.iter().map(|&w| w as f64).sum::<f64>() as f32).collect();
        let rows = AliasTable::new(&row_sums);
        let mut bins = vec![EnvBin::default(); weights.len()];
        let mut pmf = vec![0f32; weights.len()];
        // One row per task: Vose's method with two index stacks in one scratch buffer (small
        // indices from the front, large from the back), scaled weights in f32.
        bins.par_chunks_mut(n).zip(pmf.par_chunks_mut(n)).zip(weights.par_chunks(n)).enumerate().for_each_init(
            || (vec![0f32; n], vec![0u32; n]),
            |(scaled, stack), (r, ((b, pm), w))| {
                let sum = row_sums[r] as f64;
                let pr = rows.pmf(r);
                if sum <= 0.0 {
                    for i in 0..n {
                        b[i] = EnvBin { q: 1.0, alias: i as u32, pmf: 0.0 };
                        pm[i] = 0.0;
                    }
                    return;
                }
                let k = (n as f64 / sum) as f32;
                let inv = (1.0 / sum) as f32;
                let (mut ns, mut nl) = (0usize, n);
                for i in 0..n {
                    scaled[i] = w[i] * k;
                    let p = pr * (w[i] * inv);
                    pm[i] = p;
                    b[i] = EnvBin { q: 1.0, alias: i as u32, pmf: p };
                    if scaled[i] < 1.0 {
                        stack[ns] = i as u32;
                        ns += 1;
                    } else {
                        nl -= 1;
                        stack[nl] = i as u32;
                    }
                }
                while ns > 0 && nl < n {
                    ns -= 1;
                    let sm = stack[ns] as usize;
                    let lg = stack[nl] as usize;
                    b[sm].q = scaled[sm];
                    b[sm].alias = lg as u32;
                    scaled[lg] = (scaled[lg] + scaled[sm]) - 1.0;
                    if scaled[lg] < 1.0 {
                        // The large one becomes small: move it from the large stack's top
                        // to the small stack.
                        nl += 1;
                        stack[ns] = lg as u32;
                        ns += 1;
                    }
                }
                // Leftovers (rounding) keep q = 1 and themselves, as initialised.
            },
        );
        FlatAlias { n, rows, bins, pmf }
    }

    /// The row, its remapped `u.y`, the column and `u.x`'s fraction within it: the bin that
    /// [`Self::sample`] reads first.
    #[inline(always)]
    fn first_bin(&self, u: Vec2) -> (usize, f32, usize, f32) {
        let crate::sampling::distrib::DiscreteSample { index: row, u_remapped: ry, .. } = self.rows.sample(u.y);
        let x = u.x * self.n as f32;
        let col = (x as usize).min(self.n - 1);
        (row, ry, col, x - col as f32)
    }

    /// Chooses a texel: `(col, row, bin, remapped u)`.
    #[inline]
    fn sample(&self, u: Vec2) -> (usize, usize, &EnvBin, Vec2) {
        let (row, ry, col, f) = self.first_bin(u);
        let f = f.clamp(0.0, crate::sampling::rng::ONE_MINUS_EPSILON);
        let b = &self.bins[row * self.n + col];
        if f < b.q {
            (col, row, b, Vec2::new((f / b.q).min(crate::sampling::rng::ONE_MINUS_EPSILON), ry))
        } else {
            let a = b.alias as usize;
            let rx = ((f - b.q) / (1.0 - b.q)).clamp(0.0, crate::sampling::rng::ONE_MINUS_EPSILON);
            (a, row, &self.bins[row * self.n + a], Vec2::new(rx, ry))
        }
    }
}

#[derive(Clone, Debug)]
enum TexelSampler {
    Cdf(Distribution2D),
    Alias(FlatAlias),
}

impl TexelSampler {
    #[inline]
    fn pmf(&self, col: usize, row: usize) -> f32 {
        match self {
            TexelSampler::Cdf(d) => d.pmf(col, row),
            TexelSampler::Alias(a) => a.pmf[row * a.n + col],
        }
    }
    fn is_zero(&self) -> bool {
        match self {
            TexelSampler::Cdf(d) => d.is_zero(),
            TexelSampler::Alias(a) => a.rows.is_zero(),
        }
    }
}

/// The environment light.
#[derive(Clone, Debug)]
pub struct EnvLight {
    cube: std::sync::Arc<CubeMap>,
    n: usize,
    /// Division by `n` (row of texels → face and texel row).
    n_div: DivU32,
    sampler: TexelSampler,
    rot_deg: f32,
    scale: f32,
    power: Vec3,
    black: bool,
    bins: Option<NormalBins>,
}

impl EnvLight {
    /// Builds the light from a cube map (copied). Texels that are NaN, infinite or negative
    /// are treated as black (the loader already sanitises, but the builder does not rely on it).
    pub fn new(cube: &CubeMap, opts: EnvLightOptions) -> Self {
        Self::from_shared(std::sync::Arc::new(cube.clone()), opts)
    }

    /// Builds the light from a shared cube map without copying it (unless it holds NaN,
    /// infinite or negative texels, which are then replaced by 0 in a private copy).
    pub fn from_shared(cube: std::sync::Arc<CubeMap>, opts: EnvLightOptions) -> Self {
        use rayon::prelude::*;
        let (cube, weights, power, total) = match Self::weights(&cube) {
            Some((w, p, t)) => (cube, w, p, t),
            None => {
                // Rare path: NaN, infinite or negative texels. Clean a private copy.
                let ok = |x: f32| if x.is_finite() && x >= 0.0 { x } else { 0.0 };
                let t = cube.texels().iter().map(|c| Vec3::new(ok(c.x), ok(c.y), ok(c.z))).collect();
                let clean = std::sync::Arc::new(CubeMap::new(cube.size(), t));
                let (w, p, t) = Self::weights(&clean).unwrap_or_default();
                (clean, w, p, t)
            }
        };
        let n = cube.size();
        let nn = n * n;
        let sa = cube.solid_angles();
        let texels = cube.texels();
        let mut weights = weights;
        if opts.compensated && total > 0.0 {
            // Subtract the solid-angle-weighted mean luminance, total / 4π.
            let mean = (total / (4.0 * std::f64::consts::PI)) as f32;
            let mut comp = vec![0f32; texels.len()];
            comp.par_chunks_mut(nn).zip(texels.par_chunks(nn)).for_each(|(w, t)| {
                for ((w, t), sa) in w.iter_mut().zip(t).zip(sa) {
                    *w = (luminance(*t) - mean).max(0.0) * sa;
                }
            });
            if comp.iter().any(|&w| w > 0.0) {
                weights = comp;
            }
        }
        let sampler = if opts.alias {
            TexelSampler::Alias(FlatAlias::new(&weights, n))
        } else {
            TexelSampler::Cdf(Distribution2D::from_weights(weights, n, 6 * n))
        };
        let black = sampler.is_zero();
        // The per-normal tables refine the light's own distribution (compensated or not).
        let bins =
            if opts.normal_bins && !black { NormalBins::new(n, |f, x, y| sampler.pmf(x, f * n + y)) } else { None };
        EnvLight {
            cube,
            n,
            n_div: DivU32::new((n as u32).max(1)),
            sampler,
            rot_deg: opts.rotate_y_deg,
            scale: if opts.intensity.is_finite() { opts.intensity.max(0.0) } else { 1.0 },
            power: power.as_vec3(),
            black,
            bins,
        }
    }

    /// Weights `luminance · Δω` of every texel, the power per channel and the total weight,
    /// one row of texels per task; `None` if any texel is NaN, infinite or negative.
    fn weights(cube: &CubeMap) -> Option<(Vec<f32>, glam::DVec3, f64)> {
        use rayon::prelude::*;
        let n = cube.size();
        let sa = cube.solid_angles();
        let mut weights = vec![0f32; 6 * n * n];
        let (power, total, bad) = weights
            .par_chunks_mut(n)
            .zip(cube.texels().par_chunks(n))
            .enumerate()
            .map(|(r, (w, t))| {
                let sa_row = &sa[(r % n) * n..(r % n + 1) * n];
                let (mut p, mut tot, mut bad) = (Vec3::ZERO, 0.0f32, false);
                for i in 0..n {
                    let c = t[i];
                    bad |= !(c.is_finite() && c.min_element() >= 0.0);
                    p += c * sa_row[i];
                    w[i] = luminance(c) * sa_row[i];
                    tot += w[i];
                }
                (p.as_dvec3(), tot as f64, bad)
            })
            .reduce(|| (glam::DVec3::ZERO, 0.0, false), |a, b| (a.0 + b.0, a.1 + b.1, a.2 | b.2));
        (!bad).then_some((weights, power, total))
    }

    /// Changes rotation and intensity without rebuilding the distribution.
    pub fn set_transform(&mut self, rotate_y_deg: f32, intensity: f32) {
        self.rot_deg = rotate_y_deg;
        self.scale = intensity.max(0.0);
    }

    /// The radiance scale ([`EnvLightOptions::intensity`]).
    pub fn intensity(&self) -> f32 {
        self.scale
    }

    /// True if the environment is black everywhere: `sample` then returns `None`.
    pub fn is_black(&self) -> bool {
        self.black || self.scale == 0.0
    }

    /// Total power `∫ L dω` per channel (after the intensity scale).
    pub fn power(&self) -> Vec3 {
        self.power * self.scale
    }

    /// Face size of the underlying cube map.
    pub fn size(&self) -> usize {
        self.n
    }

    #[inline]
    fn to_local(&self, d: Vec3) -> Vec3 {
        if self.rot_deg != 0.0 {
            rotate_y(d, -self.rot_deg)
        } else {
            d
        }
    }

    #[inline]
    fn to_world(&self, d: Vec3) -> Vec3 {
        if self.rot_deg != 0.0 {
            rotate_y(d, self.rot_deg)
        } else {
            d
        }
    }

    /// Radiance arriving from world direction `d` (unit): the value of the texel it falls in.
    #[inline]
    pub fn radiance(&self, d: Vec3) -> Vec3 {
        self.cube.lookup_nearest(self.to_local(d)) * self.scale
    }

    /// [`Self::radiance`] and [`Self::pdf`] of direction `d` (unit) together, locating the
    /// texel once.
    #[inline]
    pub(crate) fn radiance_pdf(&self, d: Vec3) -> (Vec3, f32) {
        self.radiance_pdf_facing(d, Facing::ANY)
    }

    /// [`Self::radiance`] and [`Self::pdf_facing`] of direction `d` (unit) together.
    #[inline]
    pub fn radiance_pdf_facing(&self, d: Vec3, facing: Facing) -> (Vec3, f32) {
        let (face, x, y, jac) = self.texel_of(self.to_local(d));
        let rgb = self.cube.texel(face, x, y) * self.scale;
        let pdf = if self.is_black() { 0.0 } else { self.pmf_facing(facing, face, x, y) * jac };
        (rgb, pdf)
    }

    /// The distribution to sample at a surface that only reflects, with unit shading normal
    /// `n` (world space, on the side light arrives from): its bin's, or [`Facing::ANY`] when
    /// the light has no normal bins.
    #[inline]
    pub fn facing(&self, n: Vec3) -> Facing {
        self.facing_lobe(n, n, 0.0)
    }

    /// [`Self::facing`], mixed with weight `w` (in [0, 1]) with the lobe set's distribution
    /// around mirror direction `r` (unit, world space): `max(0, r_b · ω)^16`-weighted, for the
    /// glossy part of a BSDF.
    #[inline]
    pub fn facing_lobe(&self, n: Vec3, r: Vec3, w: f32) -> Facing {
        match &self.bins {
            Some(_) => Facing {
                n: normal_bin(self.to_local(n)) as u32,
                r: if w > 0.0 { normal_bin(self.to_local(r)) as u32 } else { 0 },
                w: w.clamp(0.0, 1.0),
            },
            None => Facing::ANY,
        }
    }

    /// The pmf of texel `(face, x, y)` in distribution `facing`.
    #[inline(always)]
    fn pmf_facing(&self, facing: Facing, face: usize, x: usize, y: usize) -> f32 {
        let p = self.sampler.pmf(x, face * self.n + y);
        match (&self.bins, facing) {
            (Some(b), f) if f != Facing::ANY => p * b.factor_mix(f.n, f.r, f.w, face, x, y),
            _ => p,
        }
    }

    /// Starts loading what `radiance_pdf` of `d` will read, the texel's radiance and
    /// pmf (a cache hint, issued before tracing a ray that may escape towards `d`, so that the
    /// two cache misses overlap with traversal).
    #[inline(always)]
    pub fn prefetch(&self, d: Vec3) {
        let (face, x, y, _) = self.texel_of(self.to_local(d));
        let i = (face * self.n + y) * self.n + x;
        crate::mem::prefetch(self.cube.texels().as_ptr().wrapping_add(i));
        match &self.sampler {
            TexelSampler::Alias(a) => crate::mem::prefetch(a.pmf.as_ptr().wrapping_add(i)),
            TexelSampler::Cdf(c) => c.prefetch_pmf(x, face * self.n + y),
        }
    }

    /// Starts loading the alias bin that [`Self::sample`] of `u` will read first (a cache hint,
    /// issued a ray's traversal ahead of the light sample; nothing for a light built with CDFs).
    #[inline]
    pub(crate) fn prefetch_sample(&self, u: Vec2) {
        if let TexelSampler::Alias(a) = &self.sampler {
            let (row, _, col, _) = a.first_bin(u);
            let i = row * self.n + col;
            crate::mem::prefetch(a.bins.as_ptr().wrapping_add(i));
            // The bin's own texel, read when the bin is kept (an alias points at a brighter
            // texel of the same row, one that light sampling picks often and so finds cached).
            crate::mem::prefetch(self.cube.texels().as_ptr().wrapping_add(i));
        }
    }

    /// The texel containing local direction `d` and the Jacobian `dω → texel-area` factor
    /// that turns its pmf into a solid-angle pdf: `(n²/4)·(1 + a² + b²)^{3/2}` at face
    /// coordinates `(a, b)` (the cube-face solid-angle element, pbrt-v4 §12.5.3).
    #[inline(always)]
    fn texel_of(&self, d: Vec3) -> (usize, usize, usize, f32) {
        let (face, a, b) = cube_dir_to_face(d);
        let (x, y) = (texel_coord(a, self.n), texel_coord(b, self.n));
        (face, x, y, texel_pdf_factor(self.n as f32, a, b))
    }

    /// Bilinearly filtered radiance from `d`, for display (camera rays that miss); lighting
    /// uses [`Self::radiance`], the function that is sampled.
    #[inline]
    pub(crate) fn radiance_smooth(&self, d: Vec3) -> Vec3 {
        self.cube.lookup(self.to_local(d)) * self.scale
    }

    /// Samples a direction with probability proportional to the texel weights; `None` when the
    /// environment is black.
    #[inline]
    pub fn sample(&self, u: Vec2) -> Option<EnvSample> {
        self.sample_facing(Facing::ANY, 0.0, u)
    }

    /// Samples a direction from distribution `facing` ([`Self::facing`]); `v` chooses between
    /// the plain and the bin's cell distribution and the cell (unused for [`Facing::ANY`]),
    /// `u` the texel and the point in it. `None` when the environment is black.
    #[inline]
    pub fn sample_facing(&self, facing: Facing, v: f32, u: Vec2) -> Option<EnvSample> {
        if self.is_black() {
            return None;
        }
        let n = self.n;
        let bins = self.bins.as_ref().filter(|_| facing != Facing::ANY);
        // The texel, its plain pmf and the fractions left for the point within it. The bins give
        // the face and row directly; the whole sphere's distribution gives its row of the
        // 6n-row stack, which is split here.
        let (face, x, y, plain, r) = match bins {
            Some(b) if v >= DEFENSIVE => {
                // The rest of v chooses the set.
                let lobe = (v - DEFENSIVE) < facing.w * (1.0 - DEFENSIVE);
                let bin = if lobe { NORMAL_BINS as u32 + facing.r } else { facing.n };
                let (face, x, y, r) = b.sample(bin, u);
                (face, x, y, self.sampler.pmf(x, face * n + y), r)
            }
            _ => {
                let (x, row, plain, r) = match &self.sampler {
                    TexelSampler::Cdf(d) => {
                        let s = d.sample_discrete(u);
                        (s.col, s.row, s.pmf, s.u_remapped)
                    }
                    TexelSampler::Alias(a) => {
                        let (x, row, b, r) = a.sample(u);
                        (x, row, b.pmf, r)
                    }
                };
                let (face, y) = self.n_div.div_rem(row as u32);
                (face as usize, x, y as usize, plain, r)
            }
        };
        let pmf = match bins {
            Some(b) => plain * b.factor_mix(facing.n, facing.r, facing.w, face, x, y),
            None => plain,
        };
        if pmf <= 0.0 {
            return None;
        }
        let nf = n as f32;
        let a = 2.0 * (x as f32 + r.x) / nf - 1.0;
        let b = 2.0 * (y as f32 + r.y) / nf - 1.0;
        let dir = self.to_world(cube_face_to_dir(face, a, b).normalize());
        // Pdf and radiance are those of the texel the final direction falls in, exactly as
        // `pdf` and `radiance` compute them, so that a point within rounding of a texel edge (or
        // moved across one by the rotation) gets the values of the texel it is attributed to:
        // `pdf(s.dir) == s.pdf`. Almost always that is the sampled texel, found by arithmetic.
        // Fast path: with no rotation, a point at least 1e-3 of a texel inside its texel cannot be
        // moved across an edge by the rounding of normalize (a few ulp, below 1e-6 texels at
        // n = 4096), so the direction's texel is the sampled one and (a, b) are exact enough.
        let inside = |t: f32| (1e-3..=1.0 - 1e-3).contains(&t);
        let (jac, pmf, rgb) = if self.rot_deg == 0.0 && inside(r.x) && inside(r.y) {
            (texel_pdf_factor(nf, a, b), pmf, self.cube.texel(face, x, y))
        } else {
            let (f2, x2, y2, jac) = self.texel_of(self.to_local(dir));
            if (f2, x2, y2) == (face, x, y) {
                (jac, pmf, self.cube.texel(face, x, y))
            } else {
                (jac, self.pmf_facing(facing, f2, x2, y2), self.cube.texel(f2, x2, y2))
            }
        };
        let pdf = pmf * jac;
        if pdf <= 0.0 {
            return None;
        }
        Some(EnvSample { dir, radiance: rgb * self.scale, pdf })
    }

    /// Pdf in solid angle with which [`Self::sample`] picks world direction `d` (unit).
    #[inline]
    pub fn pdf(&self, d: Vec3) -> f32 {
        self.pdf_facing(d, Facing::ANY)
    }

    /// Pdf in solid angle with which [`Self::sample_facing`] with `facing` picks world
    /// direction `d` (unit).
    #[inline]
    pub fn pdf_facing(&self, d: Vec3, facing: Facing) -> f32 {
        if self.is_black() {
            return 0.0;
        }
        let (face, x, y, jac) = self.texel_of(self.to_local(d));
        self.pmf_facing(facing, face, x, y) * jac
    }
}
