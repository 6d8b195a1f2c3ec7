//! What a camera sample records for the data passes ([`crate::render::aov`]).

use super::shading::Surface;
use super::World;
use crate::render::aov::DataSample;
use glam::Vec3;

/// Most sharp bounces the albedo and normal follow past the first hit (a glass sphere takes
/// two, a pane two; mirrors facing each other stop here).
const MAX_SHARP: u32 = 8;

impl World {
    /// The data-pass record of a camera ray along unit `d` that hit `sf` at distance `t`.
    /// Albedo and normal are those of the first surface past the sharp chain from the hit
    /// ([`crate::bsdf::Bsdf::sharp_turn`]), the albedo tinted by the chain; a chain that ends
    /// in the environment records its tint and the last surface's normal.
    pub(crate) fn data_at(&self, first: &Surface, d: Vec3, t: f32, forward: Vec3) -> DataSample {
        let (position, depth) = (first.p, t * d.dot(forward));
        let (mut d, mut tint) = (d, Vec3::ONE);
        let mut owned: Option<Surface> = None;
        let mut albedo = None;
        for _ in 0..MAX_SHARP {
            let sf = owned.as_ref().unwrap_or(first);
            let wo_l = sf.to_local(-d);
            let turn = if sf.unlit || wo_l.z <= 0.0 { None } else { sf.bsdf.sharp_turn(wo_l) };
            let Some((wi_l, t)) = turn else { break };
            let wi = sf.to_world(wi_l).normalize_or_zero();
            let o = self.offset(sf.p, sf.ng, wi);
            let Some(next) = self.accel.closest(o, wi, 0.0, f32::INFINITY, |t, u, v| self.accept(t, u, v)) else {
                albedo = Some(tint * t);
                break;
            };
            tint *= t;
            d = wi;
            owned = Some(self.surface(next.tri, next.uv, -d));
        }
        let sf = owned.as_ref().unwrap_or(first);
        let own = if sf.unlit { sf.emission.min(Vec3::ONE) } else { sf.bsdf.base };
        DataSample { albedo: albedo.unwrap_or(tint * own), normal: sf.n, position, depth, hit: 1.0 }
    }
}
