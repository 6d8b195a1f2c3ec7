//! The core glTF BRDF (glTF 2.0 Appendix B, with KHR_materials_specular and
//! KHR_materials_ior): a diffuse lobe and a GGX specular lobe on the dielectric part, a GGX
//! lobe with coloured Schlick Fresnel on the metal part, their evaluation, the exact pdf of
//! their sampling mixture, and how that mixture chooses between the two lobes.
//!
//! `f = (1 − m)·[(1 − s·max F_d)·base/π + s·F_d·D·V] + m·F_m·D·V`, written out in
//! [`crate::bsdf`].

use super::{lum, max3, microfacet, sample_vndf, Bsdf};
use crate::sampling::warp::cosine_hemisphere;
use glam::{Vec2, Vec3};
use std::f32::consts::FRAC_1_PI;

/// The least probability of sampling the GGX lobe of a BSDF that has both lobes
/// ([`Bsdf::p_spec`]). Measured over 200 seeds at 1 spp (relMSE, mean): the plane and sphere
/// 0.0363 / 0.0344 / 0.0330 / 0.0330 / 0.0329 with floors 0.1 / 0.2 / 0.3 / 0.4 / 0.5, the
/// demo 0.124 → 0.098 from 0.1 to 0.3 (its caustic fireflies), for the same time
/// (`docs/design.md`, "BSDF sampling").
pub const MIN_P_SPEC: f32 = 0.3;

/// The lobe-selection weights of the core BSDF: the GGX lobe is sampled with probability
/// `w_spec / (w_spec + w_diff)`, clamped to [[`MIN_P_SPEC`], 0.9], with
///
/// `w_spec = m + (1 − m)·s·max(lum F(cos θo), 0.04·s)`, `w_diff = (1 − m)·lum(base)·(1 − s·max₃ F0)`,
///
/// where `F(cos θo) = F0 + (1 − F0)(1 − cos θo)⁵` is Schlick's Fresnel at the outgoing
/// direction: the specular lobe's albedo grows towards 1 at grazing angles. The diffuse weight
/// stays at its normal-incidence value because the glTF BRDF's diffuse term is damped by
/// `F(v·h)` at each direction pair's half vector, which stays small for the diffuse lobe's
/// directions whatever `wo` is. With a weight fixed at normal incidence (0.14 for a glossy red
/// plastic), specular samples at grazing angles were weighted up to 6× and made fireflies
/// (Mitsuba 3's principled and rough-plastic BSDFs also pick lobes by Fresnel at `wo`). The
/// probability depends on `wo` only, so the pdf over `wi` still integrates to 1.
///
/// The floor, [`MIN_P_SPEC`], is for the integrator: the weights above are those that best
/// estimate the albedo by BSDF sampling alone, but under MIS the light samples already cover
/// the diffuse lobe's direct light, and what BSDF sampling adds is mostly the glossy lobe's
/// narrow reflection of bright light, which light sampling finds poorly. At 0.1 a glossy red
/// plastic took 14% GGX samples at normal incidence.
#[derive(Clone, Copy, Debug)]
pub(super) enum LobeSelect {
    /// A fixed probability (one lobe only, metals, or no lobe at all).
    Fixed(f32),
    /// Weights that depend on `cos θo`.
    Fresnel {
        /// `m`, the metal part's weight.
        metal: f32,
        /// `(1 − m)·s`.
        spec: f32,
        /// `0.04·s`, the floor of `lum F`.
        floor: f32,
        /// `lum(F0)`.
        f0_lum: f32,
        /// `w_diff`.
        diff: f32,
    },
}

impl LobeSelect {
    /// The selection of the core BSDF of clamped parameters: base colour `base`, metallic
    /// `m`, specular factor `s` and dielectric F0 `f0`.
    pub(super) fn new(base: Vec3, m: f32, s: f32, f0: Vec3) -> LobeSelect {
        // The specular weight is largest at grazing incidence (F = 1), the diffuse one is
        // constant: a lobe whose largest weight is zero is never sampled. At normal incidence
        // (F = F0) the probability is the one this BSDF used for every direction before.
        let w_spec_max = m + (1.0 - m) * s;
        let w_diff = (1.0 - m) * lum(base) * (1.0 - s * max3(f0));
        if m >= 1.0 {
            LobeSelect::Fixed(1.0)
        } else if w_diff <= 0.0 && w_spec_max <= 0.0 {
            LobeSelect::Fixed(0.5)
        } else if w_diff <= 0.0 {
            LobeSelect::Fixed(1.0)
        } else if w_spec_max <= 0.0 {
            LobeSelect::Fixed(0.0)
        } else {
            LobeSelect::Fresnel { metal: m, spec: (1.0 - m) * s, floor: 0.04 * s, f0_lum: lum(f0), diff: w_diff }
        }
    }
}

impl Bsdf {
    /// Probability of sampling the GGX lobe rather than the diffuse one, for an outgoing
    /// direction at `cos θo = cos_o` (see `LobeSelect`).
    #[inline]
    pub fn p_spec(&self, cos_o: f32) -> f32 {
        match self.select {
            LobeSelect::Fixed(p) => p,
            LobeSelect::Fresnel { metal, spec, floor, f0_lum, diff } => {
                let c5 = (1.0 - cos_o.clamp(0.0, 1.0)).powi(5);
                let w_spec = metal + spec * (f0_lum + (1.0 - f0_lum) * c5).max(floor);
                (w_spec / (w_spec + diff)).clamp(MIN_P_SPEC, 0.9)
            }
        }
    }

    /// True when the core BSDF samples only its GGX lobe (metals, and dielectrics with no
    /// diffuse weight): [`Self::p_spec`] is 1 for every direction.
    #[inline]
    pub(crate) fn only_glossy(&self) -> bool {
        matches!(self.select, LobeSelect::Fixed(p) if p >= 1.0)
    }

    /// True for a core BSDF with neither a metal nor a specular weight (`m = s = 0`, a base
    /// colour that is not black): the Lambertian `base / π`, sampled by its cosine alone.
    #[inline]
    pub(crate) fn only_diffuse(&self) -> bool {
        self.layers.is_none() && matches!(self.select, LobeSelect::Fixed(p) if p <= 0.0)
    }

    /// The core BRDF split into its dielectric and metal parts (both directions above).
    #[inline]
    pub(super) fn core_parts(&self, wo: Vec3, wi: Vec3) -> (Vec3, Vec3) {
        let (fd, fm, dv) = self.core_terms(wo, wi);
        let diel = self.base * FRAC_1_PI * (1.0 - self.specular * max3(fd)) + self.specular * fd * dv;
        (diel, fm * dv)
    }

    /// The core BRDF's shared terms: the dielectric and metal Fresnel factors at the half
    /// vector (Schlick) and `D · V`.
    #[inline]
    fn core_terms(&self, wo: Vec3, wi: Vec3) -> (Vec3, Vec3, f32) {
        let h = (wo + wi).normalize();
        let voh = wo.dot(h).clamp(0.0, 1.0);
        let schlick = (1.0 - voh).powi(5);
        let dv = self.d(h.z) * self.vis(wi.z, wo.z);
        let fd = self.f0 + (Vec3::ONE - self.f0) * schlick;
        let fm = self.base + (Vec3::ONE - self.base) * schlick;
        (fd, fm, dv)
    }

    /// The core BRDF `f(wo, wi)`: zero unless both directions are above the surface.
    #[inline]
    pub(super) fn eval_core(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Vec3::ZERO;
        }
        if self.only_diffuse() {
            // What the general form gives with m = s = 0, to the bit (its GGX terms are finite
            // and multiplied by 0), without computing them: a Lambertian ground's every light
            // sample and BSDF sample evaluates here.
            return self.base * FRAC_1_PI;
        }
        let (diel, metal) = self.core_parts(wo, wi);
        (1.0 - self.metallic) * diel + self.metallic * metal
    }

    /// [`Self::eval_core`] and the diffuse lobe's part of it ([`Self::eval_diffuse`]) from one
    /// evaluation of the shared terms; the first is [`Self::eval_core`]'s value to the bit.
    #[inline]
    pub(super) fn eval_core_split(&self, wo: Vec3, wi: Vec3) -> (Vec3, Vec3) {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return (Vec3::ZERO, Vec3::ZERO);
        }
        if self.only_diffuse() {
            let f = self.base * FRAC_1_PI;
            return (f, f);
        }
        let (fd, fm, dv) = self.core_terms(wo, wi);
        let diel = self.base * FRAC_1_PI * (1.0 - self.specular * max3(fd)) + self.specular * fd * dv;
        let f = (1.0 - self.metallic) * diel + self.metallic * (fm * dv);
        (f, (1.0 - self.metallic) * self.base * FRAC_1_PI * (1.0 - self.specular * max3(fd)))
    }

    /// The core BRDF without its GGX part (both directions above): the diffuse lobe
    /// `(1 − m)·(base/π)·(1 − s·max F_d)`, [`Self::eval`] minus [`Self::eval_glossy`] in one
    /// evaluation.
    #[inline]
    pub(crate) fn eval_diffuse(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if wo.z <= 0.0 || wi.z <= 0.0 || self.layers.is_some() {
            return Vec3::ZERO;
        }
        if self.only_diffuse() {
            return self.base * FRAC_1_PI;
        }
        let (fd, _, _) = self.core_terms(wo, wi);
        (1.0 - self.metallic) * self.base * FRAC_1_PI * (1.0 - self.specular * max3(fd))
    }

    /// The GGX part of the core BRDF (both directions above): `(1 − m)·s·F_d·D·V + m·F_m·D·V`,
    /// the part [`Self::caster_alpha`] names; [`Self::eval`] minus it is the diffuse lobe.
    #[inline]
    pub fn eval_glossy(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if wo.z <= 0.0 || wi.z <= 0.0 || self.layers.is_some() {
            return Vec3::ZERO;
        }
        let (fd, fm, dv) = self.core_terms(wo, wi);
        ((1.0 - self.metallic) * self.specular * fd + self.metallic * fm) * dv
    }

    /// The pdf of [`Self::sample_core`] at `wi`, with the GGX lobe chosen with probability
    /// `p_spec`.
    #[inline]
    pub(super) fn pdf_core(&self, wo: Vec3, wi: Vec3, p_spec: f32) -> f32 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return 0.0;
        }
        let ps = if p_spec > 0.0 { p_spec * microfacet::pdf_reflect(self.alpha, wo, wi) } else { 0.0 };
        let pd = if p_spec < 1.0 { (1.0 - p_spec) * wi.z * FRAC_1_PI } else { 0.0 };
        ps + pd
    }

    /// A direction from the GGX lobe (probability `p_spec`) or the diffuse lobe. The lobe is
    /// chosen by `u.x`, and the part of `u.x` the choice used is rescaled back to [0, 1) for the
    /// direction: GGX when `u.x < p`, with `u.x / p`, else the diffuse lobe with
    /// `(u.x − p)/(1 − p)`. Each lobe's directions then come from the points of the pixel's
    /// stratified 2D set that fall in its slab of the square, so the lobe choice is stratified
    /// with them (an independent number can give 3 of 4 samples to one lobe where
    /// stratification gives 2 and 2). The distribution is the same; only how the numbers are
    /// spent changes (plane and sphere at 16 spp, relMSE over 8 seeds: 0.0109 → 0.0095, lower
    /// on every seed).
    #[inline]
    pub(super) fn sample_core(&self, wo: Vec3, u: Vec2, p_spec: f32) -> Option<Vec3> {
        use crate::sampling::rng::ONE_MINUS_EPSILON;
        if u.x < p_spec {
            let u = Vec2::new((u.x / p_spec).min(ONE_MINUS_EPSILON), u.y);
            let h = sample_vndf(wo, self.alpha, u);
            let wi = microfacet::reflect(wo, h);
            (wi.z > 0.0).then_some(wi)
        } else {
            Some(cosine_hemisphere(Vec2::new(((u.x - p_spec) / (1.0 - p_spec)).min(ONE_MINUS_EPSILON), u.y)))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bsdf::Layers;
    use crate::sampling::rng::Rng;
    use crate::sampling::warp::uniform_hemisphere;

    #[test]
    fn a_lambertian_evaluates_as_the_general_form_to_the_bit() {
        // The shortcut for m = s = 0 must give what the core BRDF's general form gives, for any
        // base colour, roughness and IOR, and apply to nothing else.
        let mut rng = Rng::new(9);
        let mut n = 0;
        for k in 0..200 {
            let base = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            let (rough, ior) = (rng.next_f32(), 1.0 + rng.next_f32());
            let b = Bsdf::new(base, 0.0, rough, 0.0, Vec3::ONE, ior);
            assert!(b.only_diffuse(), "case {k}");
            for _ in 0..20 {
                let (wo, wi) = (uniform_hemisphere(rng.next_vec2()), uniform_hemisphere(rng.next_vec2()));
                let (diel, metal) = b.core_parts(wo, wi);
                let general = (1.0 - b.metallic) * diel + b.metallic * metal;
                if !general.is_finite() {
                    continue;
                }
                assert_eq!(b.eval(wo, wi).to_array().map(f32::to_bits), general.to_array().map(f32::to_bits));
                let d = (1.0 - b.metallic) * b.base * FRAC_1_PI * (1.0 - b.specular * max3(b.core_terms(wo, wi).0));
                assert_eq!(b.eval_diffuse(wo, wi).to_array().map(f32::to_bits), d.to_array().map(f32::to_bits));
                n += 1;
            }
        }
        assert!(n > 3000, "{n} finite cases");
        for b in [
            Bsdf::new(Vec3::splat(0.5), 0.0, 0.5, 0.01, Vec3::ONE, 1.5),
            Bsdf::new(Vec3::splat(0.5), 0.01, 0.5, 0.0, Vec3::ONE, 1.5),
            Bsdf::new(Vec3::ZERO, 0.0, 0.5, 0.0, Vec3::ONE, 1.5),
            Bsdf::lambert(Vec3::splat(0.5))
                .with_layers(&Layers { sheen_color: Vec3::splat(0.5), ..Layers::default() }, Vec3::ONE),
        ] {
            assert!(!b.only_diffuse(), "{b:?}");
        }
    }
}
