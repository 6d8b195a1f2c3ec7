//! The clearcoat lobe (KHR_materials_clearcoat): a GGX layer with f0 0.04 on its own normal
//! (the coat normal map, else the vertex normal), its eval, pdf and sampling, and the
//! Fresnel-weighted attenuation it puts on the layers below (the extension's layering:
//! `f = base · (1 − c·F_c) + c · f_coat`, with `F_c` the larger of the two directions'
//! Schlick terms, so that the sum never exceeds what the coat lets through).

use super::{fresnel, microfacet, sample_vndf};
use glam::{Vec2, Vec3};

/// Reflectance of the coat at normal incidence (ior 1.5), fixed by the extension.
pub const COAT_F0: f32 = 0.04;

/// A clearcoat at a shading point, in the shading frame.
#[derive(Clone, Copy, Debug)]
pub(super) struct Coat {
    /// Weight (clearcoat factor × texture), in [0, 1].
    pub weight: f32,
    /// GGX α of the coat.
    pub alpha: f32,
    /// The coat's own frame `[t, b, n]` in the shading frame.
    pub frame: [Vec3; 3],
}

impl Coat {
    /// A direction in the coat's frame.
    #[inline]
    fn in_frame(&self, w: Vec3) -> Vec3 {
        let [ct, cb, nc] = self.frame;
        Vec3::new(w.dot(ct), w.dot(cb), w.dot(nc))
    }

    /// The layers below seen through the coat, `below`, and the coat's own reflection where
    /// both directions are above it (`up`: `wi` above the shading surface).
    #[inline]
    pub(crate) fn eval_over(&self, below: Vec3, wo: Vec3, wi: Vec3, up: bool) -> Vec3 {
        let [ct, cb, nc] = self.frame;
        let (co, ci) = (wo.dot(nc), wi.dot(nc));
        let fc = fresnel::schlick1(COAT_F0, co.abs()).max(fresnel::schlick1(COAT_F0, ci.abs()));
        let mut f = below * (1.0 - self.weight * fc);
        if co > 0.0 && ci > 0.0 && up {
            let to = Vec3::new(wo.dot(ct), wo.dot(cb), co);
            let ti = Vec3::new(wi.dot(ct), wi.dot(cb), ci);
            let h = (to + ti).normalize();
            let fh = fresnel::schlick1(COAT_F0, to.dot(h));
            f += Vec3::splat(
                self.weight * fh * microfacet::d(self.alpha, h.z) * microfacet::vis(self.alpha, ti.z, to.z),
            );
        }
        f
    }

    /// The pdf of [`Self::sample`] at `wi` (above the shading surface); `None` where `wi` is
    /// below the coat, which never samples there.
    #[inline]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> Option<f32> {
        let (to, ti) = (self.in_frame(wo), self.in_frame(wi));
        (ti.z > 0.0).then(|| microfacet::pdf_reflect(self.alpha, to, ti))
    }

    /// A direction reflected off the coat's visible normals (Heitz 2018), or `None` below the
    /// coat or the shading surface: the coat is defined above the shading surface only.
    #[inline]
    pub fn sample(&self, wo: Vec3, u: Vec2) -> Option<Vec3> {
        let [ct, cb, nc] = self.frame;
        let to = self.in_frame(wo);
        if to.z <= 0.0 {
            return None;
        }
        let h = sample_vndf(to, self.alpha, u);
        let ti = microfacet::reflect(to, h);
        Some(ct * ti.x + cb * ti.y + nc * ti.z).filter(|w| ti.z > 0.0 && w.z > 0.0)
    }
}
