//! Area lights: every emissive triangle, sampled by area within a triangle and chosen in
//! proportion to its emitted power `π · A · luminance(Le)` (× 2 if double-sided).

use crate::sampling::alias::AliasTable;
use crate::sampling::warp::uniform_triangle;
use crate::scene::Scene;
use glam::{Vec2, Vec3};

/// The emissive triangles of a scene.
#[derive(Clone, Debug)]
pub struct AreaLights {
    /// Scene triangle index of each light.
    pub tris: Vec<u32>,
    table: Option<AliasTable>,
    /// Light index of each scene triangle (u32::MAX when not emissive).
    light_of: Vec<u32>,
    area: Vec<f32>,
    /// Total emitted power (luminance × area × π).
    pub power: f64,
}

/// A point sampled on an area light.
#[derive(Clone, Copy, Debug)]
pub struct AreaSample {
    /// The point.
    pub p: Vec3,
    /// Unit geometric normal of the triangle.
    pub n: Vec3,
    /// The scene triangle.
    pub tri: u32,
    /// Barycentrics of vertices 1 and 2.
    pub uv: Vec2,
    /// Pdf in area measure (including the choice of the triangle).
    pub pdf_area: f32,
}

impl AreaLights {
    /// Collects the emissive triangles. `emission(tri)` is the triangle's emitted radiance
    /// estimate (factor × mean texture) used for the power-proportional choice.
    pub fn new(scene: &Scene) -> AreaLights {
        let mut tris = Vec::new();
        let mut weights = Vec::new();
        let mut area = Vec::new();
        let mut light_of = vec![u32::MAX; scene.mesh.len()];
        // Mean of each texture, computed once (a texture may serve thousands of triangles).
        let mut means: Vec<Option<glam::Vec3>> = vec![None; scene.textures.len()];
        for (i, (p, t)) in scene.mesh.triangles().zip(scene.mesh.tris()).enumerate() {
            let m = &scene.materials[t.material as usize];
            if !m.is_emissive() {
                continue;
            }
            let mut e = m.emissive;
            if let Some(t) = m.emissive_tex {
                let k = t.texture as usize;
                e *= *means[k].get_or_insert_with(|| scene.textures[k].mean().truncate());
            }
            let a = 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length();
            let w = std::f32::consts::PI * a * crate::image::luminance(e) * if m.double_sided { 2.0 } else { 1.0 };
            if !(w > 0.0 && w.is_finite()) {
                continue;
            }
            light_of[i] = tris.len() as u32;
            tris.push(i as u32);
            weights.push(w);
            area.push(a);
        }
        let power = weights.iter().map(|&w| w as f64).sum();
        let table = (!weights.is_empty()).then(|| AliasTable::new(&weights));
        AreaLights { tris, table, light_of, area, power }
    }

    /// True if there are no area lights.
    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }

    /// Samples a point on a light: triangle by power, point uniform by area.
    #[inline]
    pub fn sample(&self, scene: &Scene, u_sel: f32, u: Vec2) -> Option<AreaSample> {
        let table = self.table.as_ref()?;
        let crate::sampling::distrib::DiscreteSample { index: li, pmf, .. } = table.sample(u_sel);
        let tri = self.tris[li];
        let p = scene.mesh.positions(tri);
        let b = uniform_triangle(u);
        let (b1, b2) = (b.y, 1.0 - b.x - b.y);
        let pt = p[0] * b.x + p[1] * b.y + p[2] * (1.0 - b.x - b.y);
        let n = (p[1] - p[0]).cross(p[2] - p[0]).normalize();
        Some(AreaSample { p: pt, n, tri, uv: Vec2::new(b1, b2), pdf_area: pmf / self.area[li] })
    }

    /// Pdf in area measure of sampling a point on scene triangle `tri` (0 if not a light).
    #[inline]
    pub(crate) fn pdf_area(&self, tri: u32) -> f32 {
        match (self.light_of.get(tri as usize), &self.table) {
            (Some(&li), Some(t)) if li != u32::MAX => t.pmf(li as usize) / self.area[li as usize],
            _ => 0.0,
        }
    }
}
