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
//! Rotation about +Y and an intensity scale are applied on the fly, without rebuilding.

use crate::image::luminance;
use crate::probe::mapping::{cube_dir_to_face, cube_face_to_dir, rotate_y};
use crate::probe::CubeMap;
use crate::sampling::alias::AliasTable2D;
use crate::sampling::distrib::Distribution2D;
use glam::{Vec2, Vec3};

/// How the environment light is built.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EnvLightOptions {
    /// Use MIS-compensated weights (only unbiased together with BSDF sampling under MIS).
    pub compensated: bool,
    /// Use alias tables (O(1)) instead of inverse-CDF binary search for the discrete choice.
    pub alias: bool,
    /// Rotation about +Y in degrees (counter-clockwise seen from above).
    pub rotate_y_deg: f32,
    /// Radiance scale (1 = as in the file).
    pub intensity: f32,
}

impl EnvLightOptions {
    /// Plain weights, inverse-CDF sampling, no rotation, intensity 1.
    pub fn new() -> Self {
        EnvLightOptions {
            intensity: 1.0,
            ..Default::default()
        }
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

#[derive(Clone, Debug)]
enum TexelSampler {
    Cdf(Distribution2D),
    Alias(AliasTable2D),
}

impl TexelSampler {
    #[inline]
    fn sample(&self, u: Vec2) -> (usize, usize, f32, Vec2) {
        match self {
            TexelSampler::Cdf(d) => d.sample_discrete(u),
            TexelSampler::Alias(a) => a.sample_discrete(u),
        }
    }
    #[inline]
    fn pmf(&self, col: usize, row: usize) -> f32 {
        match self {
            TexelSampler::Cdf(d) => d.pmf(col, row),
            TexelSampler::Alias(a) => a.pmf(col, row),
        }
    }
    fn is_zero(&self) -> bool {
        match self {
            TexelSampler::Cdf(d) => d.is_zero(),
            TexelSampler::Alias(a) => a.is_zero(),
        }
    }
}

/// The environment light.
#[derive(Clone, Debug)]
pub struct EnvLight {
    cube: CubeMap,
    n: usize,
    sampler: TexelSampler,
    rot_deg: f32,
    scale: f32,
    power: Vec3,
    black: bool,
}

impl EnvLight {
    /// Builds the light from a cube map. Texels that are NaN, infinite or negative are treated
    /// as black (the loader already sanitises, but the builder does not rely on it).
    pub fn new(cube: &CubeMap, opts: EnvLightOptions) -> Self {
        let n = cube.size();
        let clean = |c: Vec3| {
            let f = |x: f32| if x.is_finite() && x > 0.0 { x } else { 0.0 };
            Vec3::new(f(c.x), f(c.y), f(c.z))
        };
        let texels: Vec<Vec3> = cube.texels().iter().map(|&c| clean(c)).collect();
        let cube = CubeMap::new(n, texels);
        let mut power = glam::DVec3::ZERO;
        let mut weights = vec![0f32; 6 * n * n];
        let nn = n * n;
        for (i, t) in cube.texels().iter().enumerate() {
            let dw = cube.texel_solid_angle(i % n, (i % nn) / n);
            power += t.as_dvec3() * dw as f64;
            weights[i] = luminance(*t) * dw;
        }
        let total: f64 = weights.iter().map(|&w| w as f64).sum();
        if opts.compensated && total > 0.0 {
            // Subtract the solid-angle-weighted mean luminance, total / 4π.
            let mean = (total / (4.0 * std::f64::consts::PI)) as f32;
            let comp: Vec<f32> = cube
                .texels()
                .iter()
                .enumerate()
                .map(|(i, t)| {
                    (luminance(*t) - mean).max(0.0) * cube.texel_solid_angle(i % n, (i % nn) / n)
                })
                .collect();
            if comp.iter().any(|&w| w > 0.0) {
                weights = comp;
            }
        }
        let sampler = if opts.alias {
            TexelSampler::Alias(AliasTable2D::new(&weights, n, 6 * n))
        } else {
            TexelSampler::Cdf(Distribution2D::new(&weights, n, 6 * n))
        };
        let black = sampler.is_zero();
        EnvLight {
            cube,
            n,
            sampler,
            rot_deg: opts.rotate_y_deg,
            scale: if opts.intensity.is_finite() {
                opts.intensity.max(0.0)
            } else {
                1.0
            },
            power: power.as_vec3(),
            black,
        }
    }

    /// Changes rotation and intensity without rebuilding the distribution.
    pub fn set_transform(&mut self, rotate_y_deg: f32, intensity: f32) {
        self.rot_deg = rotate_y_deg;
        self.scale = intensity.max(0.0);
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

    /// Bilinearly filtered radiance from `d`, for display (camera rays that miss); lighting
    /// uses [`Self::radiance`], the function that is sampled.
    #[inline]
    pub fn radiance_smooth(&self, d: Vec3) -> Vec3 {
        self.cube.lookup(self.to_local(d)) * self.scale
    }

    /// Samples a direction with probability proportional to the texel weights; `None` when the
    /// environment is black.
    #[inline]
    pub fn sample(&self, u: Vec2) -> Option<EnvSample> {
        if self.is_black() {
            return None;
        }
        let (x, row, pmf, r) = self.sampler.sample(u);
        if pmf <= 0.0 {
            return None;
        }
        let (face, y) = (row / self.n, row % self.n);
        let nf = self.n as f32;
        let a = 2.0 * (x as f32 + r.x) / nf - 1.0;
        let b = 2.0 * (y as f32 + r.y) / nf - 1.0;
        let dir = self.to_world(cube_face_to_dir(face, a, b).normalize());
        // Pdf and radiance are evaluated from the final direction, exactly as `pdf` and
        // `radiance` do, so that a point within rounding of a texel edge (or moved across one by
        // the rotation) gets the values of the texel it is attributed to: `pdf(s.dir) == s.pdf`.
        let local = self.to_local(dir);
        let pdf = self.pdf_local(local);
        if pdf <= 0.0 {
            return None;
        }
        Some(EnvSample {
            dir,
            radiance: self.cube.lookup_nearest(local) * self.scale,
            pdf,
        })
    }

    /// Pdf in solid angle with which [`Self::sample`] picks world direction `d` (unit).
    #[inline]
    pub fn pdf(&self, d: Vec3) -> f32 {
        if self.is_black() {
            return 0.0;
        }
        self.pdf_local(self.to_local(d))
    }

    #[inline]
    fn pdf_local(&self, local: Vec3) -> f32 {
        let (face, a, b) = cube_dir_to_face(local);
        let nf = self.n as f32;
        let x = (((a + 1.0) * 0.5 * nf) as usize).min(self.n - 1);
        let y = (((b + 1.0) * 0.5 * nf) as usize).min(self.n - 1);
        let q = 1.0 + a * a + b * b;
        self.sampler.pmf(x, face * self.n + y) * 0.25 * nf * nf * q * q.sqrt()
    }
}
