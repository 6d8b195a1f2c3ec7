//! The glTF 2.0 material as a BSDF, in a local shading frame where +Z is the shading normal
//! and `wo` (towards the viewer) has `z > 0`.
//!
//! **Core** (glTF spec Appendix B, with KHR_materials_specular and KHR_materials_ior):
//!
//! `f = (1 - m) · [ (1 - s·max(F_d)) · base/π + s · F_d · D · V ] + m · F_m · D · V`
//!
//! with `D` the GGX distribution, `V = G₂ / (4 |n·l| |n·v|)` the height-correlated Smith
//! visibility (Heitz 2014), `F_d = f0_d + (1 - f0_d)(1 - v·h)⁵` (dielectric, `f0_d =
//! min(((ior-1)/(ior+1))² · specularColor, 1)`), `F_m = base + (1 - base)(1 - v·h)⁵` (metal),
//! `s` the specular factor, `m` metallic and `α = roughness²`.
//!
//! **Layers** ([`Layers`], only when a material uses them; the core path is unchanged
//! otherwise):
//! - *KHR_materials_transmission*: a fraction `t` of the dielectric is a rough dielectric
//!   interface (Walter et al. 2007) with the exact Fresnel factor `F(η)`: reflection
//!   `k·F·D·V` and refraction `(1 - k̂F)·base·D·G₂·|wi·h||wo·h| / ((wi·h + wo·h/η)² |wi·n||wo·n|) / η²`
//!   (radiance transport, pbrt-v4 §9.7), `k = min(s·specularColor, 1)`, `k̂ = max(k)`. Thin-walled
//!   (no KHR_materials_volume): the refracted lobe is the reflected one mirrored through the
//!   surface, so light passes straight through a smooth sheet.
//! - *KHR_materials_sheen*: `f = sheenColor · D_charlie · V_charlie + f_base · (1 - max(sheenColor) ·
//!   max(E(μo), E(μi)))`, the extension's albedo scaling in its symmetric (`min`) form.
//! - *KHR_materials_clearcoat*: `f = c · F_c(wo·h) · D_c · V_c + f_below · (1 - c · max(F_c(nc·wo),
//!   F_c(nc·wi)))`, GGX on the coat normal `nc` with `α_c = clearcoatRoughness²` and Schlick
//!   `F_c` with `f0 = 0.04` (ior 1.5): the extension's `fresnel_coat`, made symmetric like
//!   sheen's scaling so that the coated BRDF stays reciprocal.
//!
//! Sampling is a mixture of one strategy per lobe (cosine hemisphere for diffuse and sheen,
//! GGX visible normals for the specular, coat and dielectric lobes, the latter choosing
//! reflection or refraction by `k̂F`), and [`Bsdf::pdf`] is the exact mixture pdf, so MIS
//! weights are right.
//!
//! Each lobe's eval, pdf and sampling live in one file: the core BRDF in `base.rs`, the
//! dielectric interface in `dielectric.rs`, the coat in `coat.rs`, the sheen in [`sheen`], the
//! shared GGX terms in [`microfacet`] and [`fresnel`]; this file holds the layering.

mod base;
mod coat;
mod dielectric;
pub mod fresnel;
pub mod microfacet;
pub mod sheen;

use crate::sampling::warp::{cosine_hemisphere, orthonormal_basis};
use base::LobeSelect;
pub use base::MIN_P_SPEC;
use glam::{Vec2, Vec3};
pub use microfacet::sample_vndf;
use std::f32::consts::FRAC_1_PI;

/// Smallest α: keeps the near-mirror lobe finite in f32.
pub const MIN_ALPHA: f32 = 2e-3;

/// GGX α below which a core BSDF's glossy lobe is a caustic caster ([`Bsdf::caster_alpha`]):
/// roughness ≈ 0.32.
pub const CAUSTIC_ALPHA: f32 = 0.1;

/// How many times wider than a caster's lobe a receiver's must be ([`Bsdf::receives_from`]).
pub const CAUSTIC_RATIO: f32 = 4.0;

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
    /// How [`Bsdf::p_spec`] chooses between the GGX and diffuse lobes.
    select: LobeSelect,
    /// The PBR-next layers; `None` for a core material.
    layers: Option<LayerData>,
}

/// The parameters of the layered extensions at a shading point (all off by default).
#[derive(Clone, Copy, Debug)]
pub struct Layers {
    /// KHR_materials_transmission factor × texture.
    pub transmission: f32,
    /// Thin-walled (no KHR_materials_volume, or thickness 0).
    pub thin: bool,
    /// Index below the surface over index above it (the side of `wo`): `ior` when entering
    /// a volume, `1/ior` when leaving it; `ior` for thin walls.
    pub eta: f32,
    /// KHR_materials_clearcoat factor × texture.
    pub clearcoat: f32,
    /// Clearcoat roughness (perceptual; α = r²).
    pub clearcoat_roughness: f32,
    /// Clearcoat normal in the local frame (unit, `z > 0`).
    pub clearcoat_normal: Vec3,
    /// KHR_materials_sheen colour (linear).
    pub sheen_color: Vec3,
    /// Sheen roughness (the Charlie α directly, as the extension defines it).
    pub sheen_roughness: f32,
}

impl Default for Layers {
    fn default() -> Self {
        Layers {
            transmission: 0.0,
            thin: true,
            eta: 1.5,
            clearcoat: 0.0,
            clearcoat_roughness: 0.0,
            clearcoat_normal: Vec3::Z,
            sheen_color: Vec3::ZERO,
            sheen_roughness: 0.0,
        }
    }
}

impl Layers {
    /// True if no layer is active (the BSDF is the core one).
    pub fn is_empty(&self) -> bool {
        self.transmission <= 0.0 && self.clearcoat <= 0.0 && self.sheen_color.max_element() <= 0.0
    }
}

/// Derived per-point data of the layers.
#[derive(Clone, Copy, Debug)]
struct LayerData {
    /// The dielectric interface (weight 0 without transmission).
    glass: dielectric::Interface,
    coat: coat::Coat,
    sheen: sheen::Sheen,
    /// Lobe probabilities: coat, sheen, dielectric interface, and the opaque base (split
    /// between the GGX and diffuse lobes by [`Bsdf::p_spec`]).
    q: [f32; 4],
}

/// A sampled direction.
#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    /// Incident direction (local frame, towards the light); `z < 0` for transmission.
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
    /// The core BSDF of glTF parameters. `roughness` is perceptual (α = roughness²).
    pub fn new(base: Vec3, metallic: f32, roughness: f32, specular: f32, specular_color: Vec3, ior: f32) -> Bsdf {
        let m = metallic.clamp(0.0, 1.0);
        let r = roughness.clamp(0.0, 1.0);
        let alpha = (r * r).max(MIN_ALPHA);
        let s = specular.clamp(0.0, 1.0);
        let r0 = ((ior - 1.0) / (ior + 1.0)).powi(2);
        let f0 = (Vec3::splat(r0) * specular_color).min(Vec3::ONE);
        let base = base.clamp(Vec3::ZERO, Vec3::ONE);
        let select = LobeSelect::new(base, m, s, f0);
        Bsdf { base, metallic: m, alpha, specular: s, f0, select, layers: None }
    }

    /// A white Lambertian BSDF of albedo `c` (metallic 0, specular 0).
    pub fn lambert(c: Vec3) -> Bsdf {
        Bsdf::new(c, 0.0, 1.0, 0.0, Vec3::ONE, 1.5)
    }

    /// Adds the PBR-next layers; `specular_color` as given to [`Bsdf::new`]. A no-op when
    /// `l` is empty.
    pub fn with_layers(mut self, l: &Layers, specular_color: Vec3) -> Bsdf {
        if l.is_empty() {
            return self;
        }
        let trans = l.transmission.clamp(0.0, 1.0) * (1.0 - self.metallic);
        let k = (self.specular * specular_color.max(Vec3::ZERO)).min(Vec3::ONE);
        let coat = l.clearcoat.clamp(0.0, 1.0);
        let cr = l.clearcoat_roughness.clamp(0.0, 1.0);
        let nc = l.clearcoat_normal.normalize_or(Vec3::Z);
        let nc = if nc.z > 1e-4 { nc } else { Vec3::Z };
        let (ct, cb) = orthonormal_basis(nc);
        let sheen = l.sheen_color.clamp(Vec3::ZERO, Vec3::ONE);
        let sheen_max = max3(sheen);
        // Lobe probabilities: a fixed share for the coat and sheen lobes, the dielectric
        // interface in proportion to its weight, the rest split as in the core BSDF.
        let q_coat = 0.2 * coat;
        let q_sheen = 0.2 * sheen_max;
        let rest = 1.0 - q_coat - q_sheen;
        let q_glass = rest * trans;
        let opaque = rest * (1.0 - trans);
        self.layers = Some(LayerData {
            glass: dielectric::Interface::new(trans, l.thin, l.eta, k),
            coat: coat::Coat { weight: coat, alpha: (cr * cr).max(MIN_ALPHA), frame: [ct, cb, nc] },
            sheen: sheen::Sheen {
                color: sheen,
                max: sheen_max,
                alpha: l.sheen_roughness.clamp(sheen::MIN_ROUGHNESS, 1.0),
            },
            q: [q_coat, q_sheen, q_glass, opaque],
        });
        self
    }

    /// Where a **sharp** BSDF sends light seen along `wo` (local frame), for guides that look
    /// through mirrors and glass ([`crate::render::aov`]): a GGX lobe sharper than
    /// [`CAUSTIC_ALPHA`] that is mostly metal reflects `wo` about the normal, one that mostly
    /// transmits refracts it (a thin wall passes it straight through; total internal
    /// reflection mirrors it). Returns the direction and the tint (the base colour, which
    /// both tint by); `None` for every other BSDF.
    pub fn sharp_turn(&self, wo: Vec3) -> Option<(Vec3, Vec3)> {
        if self.alpha >= CAUSTIC_ALPHA {
            return None;
        }
        let mirror = Vec3::new(-wo.x, -wo.y, wo.z);
        match &self.layers {
            Some(l) if l.glass.weight > 0.5 => {
                let wi = if l.glass.thin { -wo } else { fresnel::refract(wo, Vec3::Z, l.glass.eta).unwrap_or(mirror) };
                Some((wi, self.base))
            }
            _ if self.metallic > 0.5 => Some((mirror, self.base)),
            _ => None,
        }
    }

    /// True if the BSDF transmits light (directions below the surface have `f > 0`).
    #[inline]
    pub fn transmits(&self) -> bool {
        matches!(self.layers, Some(l) if l.glass.weight > 0.0)
    }

    /// GGX normal distribution `D(h)` of the base specular lobe.
    #[inline]
    pub fn d(&self, noh: f32) -> f32 {
        microfacet::d(self.alpha, noh)
    }

    /// Smith G1 of the base specular lobe.
    #[inline]
    pub fn g1(&self, nov: f32) -> f32 {
        microfacet::g1(self.alpha, nov)
    }

    /// Height-correlated Smith visibility of the base specular lobe.
    #[inline]
    pub(crate) fn vis(&self, nol: f32, nov: f32) -> f32 {
        microfacet::vis(self.alpha, nol, nov)
    }

    /// `f(wo, wi)` (no cosine). Zero below the surface unless the BSDF transmits.
    #[inline]
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        match &self.layers {
            Some(l) => self.eval_layered(l, wo, wi),
            None => self.eval_core(wo, wi),
        }
    }

    /// The GGX α of this BSDF's glossy lobe when it is a **caustic caster**: a core BSDF (no
    /// layer) with a specular or metal lobe sharper than [`CAUSTIC_ALPHA`]. Light such a lobe
    /// reflects from the environment onto a rough surface seen by the camera is traced from
    /// the light ([`crate::integrator::caustics`]); `None` otherwise.
    #[inline]
    pub fn caster_alpha(&self) -> Option<f32> {
        (self.layers.is_none() && self.lobe_alpha() < CAUSTIC_ALPHA).then_some(self.alpha)
    }

    /// The GGX α of the glossy lobe, infinite for a BSDF without one (no specular or metal
    /// weight): how sharp a lobe a receiver of caustics has.
    #[inline]
    pub fn lobe_alpha(&self) -> f32 {
        let weight = self.metallic + (1.0 - self.metallic) * self.specular;
        if weight > 0.0 {
            self.alpha
        } else {
            f32::INFINITY
        }
    }

    /// True for a core BSDF that is no caster itself and whose lobes are at least
    /// [`CAUSTIC_RATIO`] times wider than a caster's of α `caster_alpha`: a surface on which
    /// the caustics' light paths from that caster end and connect to the camera
    /// ([`crate::integrator::caustics`]). A sharper surface sees the caster's reflections
    /// better by its own BSDF samples: with brushed steel (α = 0.0625) receiving from polished
    /// copper (α = 0.0025) the demo's relMSE at 1 spp rose 0.0508 → 0.0623 (64 seeds; photons
    /// that the steel's lobe sends to the camera became the fireflies).
    #[inline]
    pub fn receives_from(&self, caster_alpha: f32) -> bool {
        self.layers.is_none() && self.lobe_alpha() >= CAUSTIC_ALPHA.max(CAUSTIC_RATIO * caster_alpha)
    }

    /// Exact pdf of [`Self::sample`] in solid angle.
    #[inline]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        self.pdf_with(wo, wi, self.p_spec(wo.z))
    }

    /// [`Self::pdf`] with `p_spec(cos θo)` already computed (sampling needs it for the lobe
    /// choice too).
    #[inline]
    fn pdf_with(&self, wo: Vec3, wi: Vec3, p_spec: f32) -> f32 {
        match &self.layers {
            Some(l) => self.pdf_layered(l, wo, wi, p_spec),
            None => self.pdf_core(wo, wi, p_spec),
        }
    }

    /// Samples `wi`: a lobe, then a direction; `None` when the sampled direction is impossible
    /// (below the surface for a reflection lobe, total internal reflection for a refraction).
    /// The core BSDF chooses between its two lobes with `u.x`, stratified with the direction
    /// (`sample_core`); layered materials, which choose among up to five lobes, use
    /// `u_lobe`.
    #[inline]
    pub fn sample(&self, wo: Vec3, u_lobe: f32, u: Vec2) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let p_spec = self.p_spec(wo.z);
        let wi = match &self.layers {
            Some(l) => self.sample_layered(l, wo, u_lobe, u, p_spec)?,
            None => self.sample_core(wo, u, p_spec)?,
        };
        let pdf = self.pdf_with(wo, wi, p_spec);
        if pdf <= 0.0 || !pdf.is_finite() {
            return None;
        }
        Some(BsdfSample { wi, f: self.eval(wo, wi), pdf })
    }

    /// The diffuse lobe's share of [`Self::eval`] (seen through the layers above it): what
    /// light-path expressions call a `D` event, the rest being glossy (`G`) or specular (`S`)
    /// by [`Self::is_sharp`]. Zero where `wi` is below the surface.
    pub fn diffuse_part(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        let Some(l) = &self.layers else { return self.eval_diffuse(wo, wi) };
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Vec3::ZERO;
        }
        let fd = (wo + wi).normalize().dot(wo).clamp(0.0, 1.0);
        let schlick = self.f0 + (Vec3::ONE - self.f0) * (1.0 - fd).powi(5);
        let diffuse = (1.0 - self.metallic)
            * (1.0 - l.glass.weight)
            * self.base
            * FRAC_1_PI
            * (1.0 - self.specular * schlick.max_element());
        // Each layer is `below · attenuation + its own lobe`: linear in `below`, so the
        // diffuse share through it is the layer over the diffuse part minus the layer over
        // nothing.
        let (mut f, mut own) = (diffuse, Vec3::ZERO);
        if l.sheen.max > 0.0 {
            f = l.sheen.eval_over(f, wo, wi, true);
            own = l.sheen.eval_over(own, wo, wi, true);
        }
        if l.coat.weight > 0.0 {
            f = l.coat.eval_over(f, wo, wi, true);
            own = l.coat.eval_over(own, wo, wi, true);
        }
        (f - own).max(Vec3::ZERO)
    }

    /// [`Self::eval`] (to the bit) and [`Self::diffuse_part`] together, from one evaluation of
    /// the core's terms.
    #[inline]
    pub fn eval_split(&self, wo: Vec3, wi: Vec3) -> (Vec3, Vec3) {
        match &self.layers {
            None => self.eval_core_split(wo, wi),
            Some(_) => (self.eval(wo, wi), self.diffuse_part(wo, wi)),
        }
    }

    /// Whether the non-diffuse lobes count as specular (`S`) rather than glossy (`G`) for
    /// light-path expressions: GGX α below [`CAUSTIC_ALPHA`] (roughness 0.32), the threshold
    /// of the caustics and of the data passes' sharp chains.
    #[inline]
    pub fn is_sharp(&self) -> bool {
        self.alpha < CAUSTIC_ALPHA
    }

    /// The layered BSDF: the base (core BRDF and dielectric interface), then sheen, then
    /// the coat, each layer over the ones below.
    fn eval_layered(&self, l: &LayerData, wo: Vec3, wi: Vec3) -> Vec3 {
        if wo.z <= 0.0 || wi.z == 0.0 {
            return Vec3::ZERO;
        }
        let m = self.metallic;
        let up = wi.z > 0.0;
        let glass = &l.glass;
        let mut f = Vec3::ZERO;
        if up {
            let (diel, metal) = self.core_parts(wo, wi);
            f = (1.0 - m) * (1.0 - glass.weight) * diel + m * metal;
            if glass.weight > 0.0 {
                f += glass.eval_reflect(self.alpha, wo, wi);
            }
        } else if glass.weight > 0.0 {
            f = glass.eval_transmit(self.alpha, self.base, wo, wi);
        }
        if l.sheen.max > 0.0 {
            f = l.sheen.eval_over(f, wo, wi, up);
        }
        if l.coat.weight > 0.0 {
            f = l.coat.eval_over(f, wo, wi, up);
        }
        f
    }

    /// The pdf of [`Self::sample_layered`]: the lobes' pdfs weighted by their probabilities.
    fn pdf_layered(&self, l: &LayerData, wo: Vec3, wi: Vec3, p_spec: f32) -> f32 {
        if wo.z <= 0.0 || wi.z == 0.0 {
            return 0.0;
        }
        let [q_coat, q_sheen, q_glass, opaque] = l.q;
        let q_spec = opaque * p_spec;
        let q_diff = opaque - q_spec;
        let mut pdf = 0.0;
        if wi.z > 0.0 {
            if q_spec > 0.0 {
                pdf += q_spec * microfacet::pdf_reflect(self.alpha, wo, wi);
            }
            pdf += (q_diff + q_sheen) * wi.z * FRAC_1_PI;
            if q_coat > 0.0 {
                if let Some(p) = l.coat.pdf(wo, wi) {
                    pdf += q_coat * p;
                }
            }
        }
        if q_glass > 0.0 {
            pdf += l.glass.pdf(q_glass, self.alpha, wo, wi);
        }
        pdf
    }

    /// Chooses a lobe by `u_lobe` (coat, sheen, dielectric interface, GGX, diffuse) and samples
    /// it with `u`.
    fn sample_layered(&self, l: &LayerData, wo: Vec3, u_lobe: f32, u: Vec2, p_spec: f32) -> Option<Vec3> {
        let [q_coat, q_sheen, q_glass, opaque] = l.q;
        let q_spec = opaque * p_spec;
        let c1 = q_coat;
        let c2 = c1 + q_sheen;
        let c3 = c2 + q_glass;
        let c4 = c3 + q_spec;
        if u_lobe < c1 {
            l.coat.sample(wo, u)
        } else if u_lobe < c2 {
            Some(cosine_hemisphere(u))
        } else if u_lobe < c3 {
            // Reflect or refract by the interface's reflectance, reusing `u_lobe` rescaled.
            l.glass.sample(self.alpha, wo, (u_lobe - c2) / q_glass, u)
        } else if u_lobe < c4 {
            let h = sample_vndf(wo, self.alpha, u);
            let wi = microfacet::reflect(wo, h);
            (wi.z > 0.0).then_some(wi)
        } else {
            Some(cosine_hemisphere(u))
        }
    }
}
