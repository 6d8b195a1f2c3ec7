//! The rough dielectric interface of KHR_materials_transmission (Walter et al. 2007,
//! "Microfacet Models for Refraction through Rough Surfaces"; pbrt-v4 §9.7): GGX reflection
//! `k·F·D·V` with the exact Fresnel factor `F(η)`, and refraction
//! `(1 − k̂F)·base·D·G₂·|wi·h||wo·h| / ((wi·h + wo·h/η)² |wi·n||wo·n|) / η²` (radiance
//! transport), with `k = min(s·specularColor, 1)` and `k̂ = max(k)`. A thin wall (no
//! KHR_materials_volume) refracts into the reflected lobe mirrored through the surface, so light
//! passes straight through a smooth sheet. Sampling picks reflection or refraction by `k̂F` at
//! a visible normal.
//!
//! The interface shares the base lobe's GGX α; each method takes it.

use super::{fresnel, microfacet, sample_vndf};
use glam::{Vec2, Vec3};

/// The dielectric interface at a shading point.
#[derive(Clone, Copy, Debug)]
pub(super) struct Interface {
    /// Its share of the material: transmission × (1 − metallic).
    pub weight: f32,
    /// Thin-walled.
    pub thin: bool,
    /// Index below over index above (never 1: the half vector needs a contrast).
    pub eta: f32,
    /// Specular tint `k` and its maximum `k̂`.
    pub k: Vec3,
    pub kmax: f32,
}

impl Interface {
    /// The interface of weight `weight`, relative index `eta` (replaced by 1.5 when not
    /// positive and finite) and tint `k`.
    pub fn new(weight: f32, thin: bool, eta: f32, k: Vec3) -> Interface {
        // η = 1 has no interface: keep a hair of contrast so the half vector stays defined.
        let mut eta = if eta.is_finite() && eta > 0.0 { eta } else { 1.5 };
        if (eta - 1.0).abs() < 1e-3 {
            eta = if eta >= 1.0 { 1.001 } else { 1.0 / 1.001 };
        }
        Interface { weight, thin, eta, k, kmax: k.max_element() }
    }

    /// The transmission half vector `h = ±normalize(wo + η wi)` facing +Z, or `None` when a
    /// microfacet cannot refract `wo` into `wi` (it would face away from either).
    #[inline]
    fn refraction_half(&self, wo: Vec3, wi: Vec3) -> Option<Vec3> {
        let h = (wo + wi * self.eta).normalize_or_zero();
        let h = if h.z < 0.0 { -h } else { h };
        (h.z > 0.0 && wo.dot(h) > 0.0 && wi.dot(h) < 0.0).then_some(h)
    }

    /// The reflection `weight·k·F·D·V` for `wi` above the surface.
    #[inline]
    pub(crate) fn eval_reflect(&self, alpha: f32, wo: Vec3, wi: Vec3) -> Vec3 {
        let h = (wo + wi).normalize();
        let fr = fresnel::dielectric(wo.dot(h), self.eta);
        self.weight * self.k * fr * microfacet::d(alpha, h.z) * microfacet::vis(alpha, wi.z, wo.z)
    }

    /// The transmission for `wi` below the surface, of colour `base`.
    #[inline]
    pub(crate) fn eval_transmit(&self, alpha: f32, base: Vec3, wo: Vec3, wi: Vec3) -> Vec3 {
        if self.thin {
            let wr = Vec3::new(wi.x, wi.y, -wi.z);
            let h = (wo + wr).normalize();
            let fr = fresnel::dielectric(wo.dot(h), self.eta);
            self.weight * (1.0 - self.kmax * fr) * base * microfacet::d(alpha, h.z) * microfacet::vis(alpha, wr.z, wo.z)
        } else if let Some(h) = self.refraction_half(wo, wi) {
            let (oh, ih) = (wo.dot(h), wi.dot(h));
            let fr = fresnel::dielectric(oh, self.eta);
            let den = ih + oh / self.eta;
            let g2 = 4.0 * microfacet::vis(alpha, wi.z, wo.z) * wi.z.abs() * wo.z;
            let ft = microfacet::d(alpha, h.z) * g2 * (ih * oh).abs()
                / (den * den * wi.z.abs() * wo.z)
                / (self.eta * self.eta);
            self.weight * (1.0 - self.kmax * fr) * base * ft
        } else {
            Vec3::ZERO
        }
    }

    /// `q` times the pdf of [`Self::sample`] at `wi` (`q` the probability of choosing the
    /// interface, multiplied in first so that the mixture's sum is rounded as it always was).
    #[inline]
    pub fn pdf(&self, q: f32, alpha: f32, wo: Vec3, wi: Vec3) -> f32 {
        if wi.z > 0.0 {
            let h = (wo + wi).normalize();
            let pr = self.kmax * fresnel::dielectric(wo.dot(h), self.eta);
            q * pr * microfacet::pdf_reflect(alpha, wo, wi)
        } else if self.thin {
            let wr = Vec3::new(wi.x, wi.y, -wi.z);
            let h = (wo + wr).normalize();
            let pt = 1.0 - self.kmax * fresnel::dielectric(wo.dot(h), self.eta);
            q * pt * microfacet::pdf_reflect(alpha, wo, wr)
        } else if let Some(h) = self.refraction_half(wo, wi) {
            let (oh, ih) = (wo.dot(h), wi.dot(h));
            let pt = 1.0 - self.kmax * fresnel::dielectric(oh, self.eta);
            let den = ih + oh / self.eta;
            let dwh_dwi = ih.abs() / (den * den);
            q * pt * microfacet::pdf_vndf(alpha, wo, h) * dwh_dwi
        } else {
            0.0
        }
    }

    /// A visible normal from `u`, then reflection when `uc < k̂F` and refraction otherwise;
    /// `None` when the direction is on the wrong side (or totally internally reflected).
    #[inline]
    pub fn sample(&self, alpha: f32, wo: Vec3, uc: f32, u: Vec2) -> Option<Vec3> {
        let h = sample_vndf(wo, alpha, u);
        let fr = fresnel::dielectric(wo.dot(h), self.eta);
        let r = microfacet::reflect(wo, h);
        if uc < self.kmax * fr {
            (r.z > 0.0).then_some(r)
        } else if self.thin {
            (r.z > 0.0).then(|| Vec3::new(r.x, r.y, -r.z))
        } else {
            fresnel::refract(wo, h, self.eta).filter(|w| w.z < 0.0)
        }
    }
}
