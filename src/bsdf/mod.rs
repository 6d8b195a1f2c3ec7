//! The glTF 2.0 metallic-roughness BRDF (glTF spec Appendix B, with KHR_materials_specular),
//! in a local shading frame where +Z is the shading normal:
//!
//! `f = (1 - m) · [ (1 - s·max(F_d)) · base/π + s · F_d · D · V ] + m · F_m · D · V`
//!
//! with `D` the GGX distribution, `V = G₂ / (4 |n·l| |n·v|)` the height-correlated Smith
//! visibility (Heitz 2014), `F_d = f0_d + (1 - f0_d)(1 - v·h)⁵` (dielectric, `f0_d =
//! min(((ior-1)/(ior+1))² · specularColor, 1)`), `F_m = base + (1 - base)(1 - v·h)⁵` (metal),
//! `s` the specular factor, `m` metallic and `α = roughness²`.
//!
//! Sampling is a mixture of the cosine-weighted hemisphere and GGX visible-normal sampling
//! (Heitz 2018), and [`Bsdf::pdf`] is the exact mixture pdf, so MIS weights are right.

use crate::sampling::warp::cosine_hemisphere;
use glam::{Vec2, Vec3};
use std::f32::consts::{FRAC_1_PI, PI};

/// Smallest α: keeps the near-mirror lobe finite in f32.
pub const MIN_ALPHA: f32 = 2e-3;

/// An evaluated material at a shading point.
#[derive(Clone, Copy, Debug)]
pub struct Bsdf {
    /// Base colour (linear).
    pub base: Vec3,
    /// Metallic in [0, 1].
    pub metallic: f32,
    /// GGX α = roughness².
    pub alpha: f32,
    /// Specular factor (KHR_materials_specular).
    pub specular: f32,
    /// Dielectric F0 colour.
    pub f0: Vec3,
    /// Probability of sampling the GGX lobe.
    pub p_spec: f32,
}

/// A sampled direction.
#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    /// Incident direction (local frame, towards the light).
    pub wi: Vec3,
    /// BSDF value `f(wo, wi)` (without the cosine).
    pub f: Vec3,
    /// Pdf of `wi` in solid angle.
    pub pdf: f32,
}

#[inline]
fn max3(v: Vec3) -> f32 {
    v.max_element()
}

#[inline]
fn lum(v: Vec3) -> f32 {
    crate::image::luminance(v)
}

impl Bsdf {
    /// The BSDF of glTF parameters. `roughness` is perceptual (α = roughness²).
    pub fn new(base: Vec3, metallic: f32, roughness: f32, specular: f32, specular_color: Vec3, ior: f32) -> Bsdf {
        let m = metallic.clamp(0.0, 1.0);
        let r = roughness.clamp(0.0, 1.0);
        let alpha = (r * r).max(MIN_ALPHA);
        let s = specular.clamp(0.0, 1.0);
        let r0 = ((ior - 1.0) / (ior + 1.0)).powi(2);
        let f0 = (Vec3::splat(r0) * specular_color).min(Vec3::ONE);
        let base = base.clamp(Vec3::ZERO, Vec3::ONE);
        let w_spec = m + (1.0 - m) * s * lum(f0).max(0.04 * s);
        let w_diff = (1.0 - m) * lum(base) * (1.0 - s * max3(f0));
        let p_spec = if w_diff <= 0.0 && w_spec <= 0.0 {
            0.5
        } else if w_diff <= 0.0 {
            1.0
        } else if w_spec <= 0.0 || (s == 0.0 && m == 0.0) {
            0.0
        } else {
            (w_spec / (w_spec + w_diff)).clamp(0.1, 0.9)
        };
        let p_spec = if m >= 1.0 { 1.0 } else { p_spec };
        Bsdf { base, metallic: m, alpha, specular: s, f0, p_spec }
    }

    /// A white Lambertian BSDF of albedo `c` (metallic 0, specular 0).
    pub fn lambert(c: Vec3) -> Bsdf {
        Bsdf::new(c, 0.0, 1.0, 0.0, Vec3::ONE, 1.5)
    }

    /// GGX normal distribution `D(h) = α² / (π ((n·h)²(α² - 1) + 1)²)`.
    #[inline]
    pub fn d(&self, noh: f32) -> f32 {
        let a2 = self.alpha * self.alpha;
        let k = noh * noh * (a2 - 1.0) + 1.0;
        a2 / (PI * k * k)
    }

    /// Smith G1 for GGX: `2 n·v / (n·v + sqrt(α² + (1 - α²)(n·v)²))`.
    #[inline]
    pub fn g1(&self, nov: f32) -> f32 {
        let a2 = self.alpha * self.alpha;
        2.0 * nov / (nov + (a2 + (1.0 - a2) * nov * nov).sqrt())
    }

    /// Height-correlated Smith visibility `V = 0.5 / (n·l √(n·v²(1-α²)+α²) + n·v √(n·l²(1-α²)+α²))`.
    #[inline]
    pub fn vis(&self, nol: f32, nov: f32) -> f32 {
        let a2 = self.alpha * self.alpha;
        let gv = nol * (nov * nov * (1.0 - a2) + a2).sqrt();
        let gl = nov * (nol * nol * (1.0 - a2) + a2).sqrt();
        0.5 / (gv + gl)
    }

    /// `f(wo, wi)` (no cosine); zero unless both directions are above the surface.
    #[inline]
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Vec3::ZERO;
        }
        let h = (wo + wi).normalize();
        let voh = wo.dot(h).clamp(0.0, 1.0);
        let schlick = (1.0 - voh).powi(5);
        let dv = self.d(h.z) * self.vis(wi.z, wo.z);
        let fd = self.f0 + (Vec3::ONE - self.f0) * schlick;
        let diel = self.base * FRAC_1_PI * (1.0 - self.specular * max3(fd)) + self.specular * fd * dv;
        let fm = self.base + (Vec3::ONE - self.base) * schlick;
        (1.0 - self.metallic) * diel + self.metallic * fm * dv
    }

    /// Pdf of the GGX visible-normal strategy: `G1(wo) D(h) / (4 n·wo)`.
    #[inline]
    fn pdf_spec(&self, wo: Vec3, wi: Vec3) -> f32 {
        let h = (wo + wi).normalize();
        if h.z <= 0.0 || wo.dot(h) <= 0.0 {
            return 0.0;
        }
        self.g1(wo.z) * self.d(h.z) / (4.0 * wo.z)
    }

    /// Exact pdf of [`Self::sample`]: `p_spec · p_ggx + (1 - p_spec) · cos θ / π`.
    #[inline]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return 0.0;
        }
        let ps = if self.p_spec > 0.0 { self.p_spec * self.pdf_spec(wo, wi) } else { 0.0 };
        let pd = if self.p_spec < 1.0 { (1.0 - self.p_spec) * wi.z * FRAC_1_PI } else { 0.0 };
        ps + pd
    }

    /// Samples `wi`: the GGX lobe with probability `p_spec` (using `u_lobe`), else the cosine
    /// hemisphere; `None` below the surface.
    #[inline]
    pub fn sample(&self, wo: Vec3, u_lobe: f32, u: Vec2) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let wi = if u_lobe < self.p_spec {
            let h = sample_vndf(wo, self.alpha, u);
            let wi = 2.0 * wo.dot(h) * h - wo;
            if wi.z <= 0.0 {
                return None;
            }
            wi
        } else {
            cosine_hemisphere(u)
        };
        let pdf = self.pdf(wo, wi);
        if pdf <= 0.0 || !pdf.is_finite() {
            return None;
        }
        Some(BsdfSample { wi, f: self.eval(wo, wi), pdf })
    }
}

/// GGX visible-normal sampling (Heitz 2018, "Sampling the GGX Distribution of Visible
/// Normals", JCGT 7(4)), isotropic α; returns the microfacet normal.
#[inline]
pub fn sample_vndf(wo: Vec3, alpha: f32, u: Vec2) -> Vec3 {
    let vh = Vec3::new(alpha * wo.x, alpha * wo.y, wo.z).normalize();
    let lensq = vh.x * vh.x + vh.y * vh.y;
    let t1 = if lensq > 0.0 { Vec3::new(-vh.y, vh.x, 0.0) / lensq.sqrt() } else { Vec3::X };
    let t2 = vh.cross(t1);
    let r = u.x.sqrt();
    let phi = 2.0 * PI * u.y;
    let (sp, cp) = phi.sin_cos();
    let p1 = r * cp;
    let s = 0.5 * (1.0 + vh.z);
    let p2 = (1.0 - s) * (1.0 - p1 * p1).max(0.0).sqrt() + s * r * sp;
    let nh = p1 * t1 + p2 * t2 + (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt() * vh;
    Vec3::new(alpha * nh.x, alpha * nh.y, nh.z.max(1e-7)).normalize()
}
