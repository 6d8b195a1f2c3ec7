//! The material at a hit as a BSDF: interpolated attributes, textured factors (glTF 2.0 §3.9.2
//! and the PBR-next extensions), normal mapping and the shading frame.

use super::World;
use crate::bsdf::{Bsdf, Layers};
use crate::sampling::warp::orthonormal_basis;
use crate::scene::{Material, TexRef};
use glam::{Vec2, Vec3, Vec4};

/// Material `m`'s base colour at a point: its factor × the vertex colour `col` × its texture,
/// read through `tex` (glTF 2.0 §3.9.2).
#[inline]
pub(super) fn base_colour(m: &Material, col: Vec4, tex: &impl Fn(&TexRef) -> Vec4) -> Vec3 {
    let base = m.base_color.truncate() * col.truncate();
    match &m.base_color_tex {
        Some(t) => base * tex(t).truncate(),
        None => base,
    }
}

/// Material `m`'s emission at a point: its emissive factor × its texture, read through `tex`.
#[inline]
pub(super) fn emission(m: &Material, tex: &impl Fn(&TexRef) -> Vec4) -> Vec3 {
    match &m.emissive_tex {
        Some(t) => m.emissive * tex(t).truncate(),
        None => m.emissive,
    }
}

/// Material `m`'s metallic and roughness factors at a point, each × its channel of the
/// metallic-roughness texture (B and G), read through `tex` (glTF 2.0 §3.9.2).
#[inline]
pub(super) fn metallic_roughness(m: &Material, tex: &impl Fn(&TexRef) -> Vec4) -> (f32, f32) {
    match &m.metallic_roughness_tex {
        Some(t) => {
            let c = tex(t);
            (m.metallic * c.z, m.roughness * c.y)
        }
        None => (m.metallic, m.roughness),
    }
}

/// Material `m`'s transmission factor at a point, × the R channel of its texture
/// (KHR_materials_transmission), read through `tex`.
#[inline]
pub(super) fn transmission(m: &Material, tex: &impl Fn(&TexRef) -> Vec4) -> f32 {
    match &m.transmission_tex {
        Some(t) if m.transmission > 0.0 => m.transmission * tex(t).x,
        _ => m.transmission,
    }
}

/// A surface point with its material evaluated.
#[derive(Clone)]
pub(crate) struct Surface {
    pub(crate) p: Vec3,
    pub(crate) ng: Vec3,
    /// Shading frame: tangent, bitangent, normal (facing `wo`).
    pub(crate) t: Vec3,
    pub(crate) b: Vec3,
    pub(crate) n: Vec3,
    pub(crate) emission: Vec3,
    pub(crate) bsdf: Bsdf,
    /// Whether the ray hit the front face (the side the geometric normal points to).
    pub(crate) front: bool,
    /// KHR_materials_unlit: shows `emission` and reflects nothing.
    pub(crate) unlit: bool,
    /// Absorption coefficient of the volume behind this surface, if it bounds one.
    pub(crate) volume: Option<Vec3>,
}

impl Surface {
    #[inline]
    pub(crate) fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.t), v.dot(self.b), v.dot(self.n))
    }

    #[inline]
    pub(crate) fn to_world(&self, v: Vec3) -> Vec3 {
        self.t * v.x + self.b * v.y + self.n * v.z
    }

    /// Whether world direction `wi` (local `wi_l`) leaves on a side the BSDF allows, with the
    /// geometric and shading normals agreeing (no light leaks through the shading normal).
    #[inline]
    pub(crate) fn side_ok(&self, wi: Vec3, wi_l: Vec3) -> bool {
        let g = wi.dot(self.ng);
        (g > 0.0 && wi_l.z > 0.0) || (g < 0.0 && wi_l.z < 0.0 && self.bsdf.transmits())
    }

    /// The absorption coefficient of the medium a ray leaving in `wi` travels through, given
    /// the medium `current` of the ray that arrived: crossing into a volume enters it,
    /// crossing out of one leaves it (to the outside, σ = 0), reflection stays.
    #[inline]
    pub(crate) fn medium_after(&self, wi: Vec3, current: Vec3) -> Vec3 {
        match self.volume {
            Some(sigma) if wi.dot(self.ng) < 0.0 => {
                if self.front {
                    sigma
                } else {
                    Vec3::ZERO
                }
            }
            _ => current,
        }
    }
}

/// Beer–Lambert transmittance `exp(-σ d)` per channel (1 where σ = 0, also for d = ∞).
#[inline]
pub(super) fn transmittance(sigma: Vec3, d: f32) -> Vec3 {
    let tr = |s: f32| if s > 0.0 { (-s * d).exp() } else { 1.0 };
    Vec3::new(tr(sigma.x), tr(sigma.y), tr(sigma.z))
}

/// The value at barycentric weights `w` of per-vertex values `a`: `a₀w₀ + a₁w₁ + a₂w₂`.
#[inline(always)]
pub(super) fn bary<T: Copy + std::ops::Mul<f32, Output = T> + std::ops::Add<Output = T>>(a: [T; 3], w: Vec3) -> T {
    a[0] * w.x + a[1] * w.y + a[2] * w.z
}

impl World {
    /// Evaluates the material at a hit, with normals turned towards `wo`.
    pub(crate) fn surface(&self, tri: u32, uv: Vec2, wo: Vec3) -> Surface {
        let mesh = &self.scene.mesh;
        let vi = mesh.tri(tri).v;
        let pos = vi.map(|k| mesh.position(k));
        let m = self.material(tri);
        let w = Vec3::new(1.0 - uv.x - uv.y, uv.x, uv.y);
        let p = bary(pos, w);
        let mut ng = (pos[1] - pos[0]).cross(pos[2] - pos[0]).normalize();
        let front = ng.dot(wo) >= 0.0;
        let n_vertex = bary(vi.map(|k| mesh.normal(k)), w).normalize_or(ng);
        let uv0 = vi.map(|k| mesh.uv(k));
        let tuv = bary(uv0, w);
        let tuv1 = bary(vi.map(|k| mesh.uv_set(1, k)), w);
        let col: Vec4 = bary(vi.map(|k| mesh.color(k)), w);
        let tex =
            |t: &TexRef| self.scene.textures[t.texture as usize].sample(t.uv(if t.texcoord == 1 { tuv1 } else { tuv }));
        // A tangent-space normal map applied around `n`. Tangent frame: the mesh's own
        // tangents when it has them (glTF: B = (N × T) · w), otherwise the triangle's UV
        // gradients (T = ∂p/∂u, B = -∂p/∂v, since glTF's V grows downwards while the normal
        // map's +Y points up the texture).
        let map_normal = |n: Vec3, t: &TexRef, scale: f32| -> Vec3 {
            let tw: Vec4 = bary(vi.map(|k| mesh.tangent(k)), w);
            let frame = if tw.truncate().length_squared() > 1e-12 {
                let tg = (tw.truncate() - n * n.dot(tw.truncate())).normalize_or_zero();
                Some((tg, n.cross(tg) * if tw.w < 0.0 { -1.0 } else { 1.0 }))
            } else {
                let (e1, e2) = (pos[1] - pos[0], pos[2] - pos[0]);
                let (d1, d2) = (uv0[1] - uv0[0], uv0[2] - uv0[0]);
                let det = d1.x * d2.y - d2.x * d1.y;
                (det.abs() > 1e-12).then(|| {
                    let tg = ((e1 * d2.y - e2 * d1.y) / det).normalize_or_zero();
                    let bt = ((e2 * d1.x - e1 * d2.x) / det).normalize_or_zero();
                    (tg, -bt)
                })
            };
            match frame {
                Some((tg, bt)) => {
                    let c = tex(t).truncate() * 2.0 - Vec3::ONE;
                    (tg * (c.x * scale) + bt * (c.y * scale) + n * c.z).normalize_or(n)
                }
                None => n,
            }
        };
        let mut n = match &m.normal_tex {
            Some((t, scale)) => map_normal(n_vertex, t, *scale),
            None => n_vertex,
        };
        let flip = if front { 1.0 } else { -1.0 };
        ng *= flip;
        n *= flip;
        if n.dot(ng) <= 0.0 {
            n = ng;
        }
        let (t, b) = orthonormal_basis(n);
        let base = base_colour(m, col, &tex);
        let visible_side = front || m.double_sided;
        if m.unlit {
            let emission = if visible_side { base } else { Vec3::ZERO };
            let bsdf = Bsdf::lambert(Vec3::ZERO);
            return Surface { p, ng, t, b, n, emission, bsdf, front, unlit: true, volume: None };
        }
        let (metallic, rough) = metallic_roughness(m, &tex);
        let emission = if visible_side { emission(m, &tex) } else { Vec3::ZERO };
        let (mut specular, mut specular_color) = (m.specular, m.specular_color);
        if let Some(t) = &m.specular_tex {
            specular *= tex(t).w;
        }
        if let Some(t) = &m.specular_color_tex {
            specular_color *= tex(t).truncate();
        }
        let mut bsdf = Bsdf::new(base, metallic, rough, specular, specular_color, m.ior);
        let mut volume = None;
        if m.transmission > 0.0 || m.clearcoat > 0.0 || m.sheen_color.max_element() > 0.0 {
            let mut l = Layers { transmission: transmission(m, &tex), ..Layers::default() };
            l.thin = !m.has_volume();
            l.eta = if l.thin || front { m.ior } else { 1.0 / m.ior };
            if !l.thin {
                volume = Some(m.absorption());
            }
            if m.clearcoat > 0.0 {
                l.clearcoat = m.clearcoat;
                if let Some(t) = &m.clearcoat_tex {
                    l.clearcoat *= tex(t).x;
                }
                l.clearcoat_roughness = m.clearcoat_roughness;
                if let Some(t) = &m.clearcoat_roughness_tex {
                    l.clearcoat_roughness *= tex(t).y;
                }
                // Without its own normal map the coat follows the vertex normal, not the base
                // layer's normal map (KHR_materials_clearcoat).
                let nc = match &m.clearcoat_normal_tex {
                    Some((t, scale)) => map_normal(n_vertex, t, *scale),
                    None => n_vertex,
                } * flip;
                l.clearcoat_normal = Vec3::new(nc.dot(t), nc.dot(b), nc.dot(n));
            }
            l.sheen_color = m.sheen_color;
            if let Some(t) = &m.sheen_color_tex {
                l.sheen_color *= tex(t).truncate();
            }
            l.sheen_roughness = m.sheen_roughness;
            if let Some(t) = &m.sheen_roughness_tex {
                l.sheen_roughness *= tex(t).w;
            }
            bsdf = bsdf.with_layers(&l, specular_color);
        }
        Surface { p, ng, t, b, n, emission, bsdf, front, unlit: false, volume }
    }
}
