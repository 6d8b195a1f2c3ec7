//! Ray acceleration: an `obvhs` CWBVH over all world-space triangles. Intersection data
//! (vertex + two edges, in BVH primitive order) is kept apart from shading data, so traversal
//! touches only what it needs.

use glam::{Vec2, Vec3, Vec3A};
use obvhs::cwbvh::CwBvh;
use obvhs::ray::{Ray, RayHit};
use obvhs::triangle::Triangle;

/// A triangle prepared for intersection: `p = v0 + u e1 + v e2`.
#[derive(Clone, Copy, Debug)]
#[repr(C)]
pub struct TriGeom {
    /// First vertex.
    pub v0: Vec3A,
    /// `v1 - v0`.
    pub e1: Vec3A,
    /// `v2 - v0`.
    pub e2: Vec3A,
}

impl TriGeom {
    /// Möller–Trumbore (1997): the hit distance in `(tmin, tmax)` with barycentrics `(u, v)` of
    /// vertices 1 and 2, or `None`.
    #[inline(always)]
    pub fn intersect(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> Option<(f32, f32, f32)> {
        let p = d.cross(self.e2);
        let det = self.e1.dot(p);
        if det.abs() < 1e-20 {
            return None;
        }
        let inv = 1.0 / det;
        let s = o - self.v0;
        let u = s.dot(p) * inv;
        if !(0.0..=1.0).contains(&u) {
            return None;
        }
        let q = s.cross(self.e1);
        let v = d.dot(q) * inv;
        if v < 0.0 || u + v > 1.0 {
            return None;
        }
        let t = self.e2.dot(q) * inv;
        (t > tmin && t < tmax).then_some((t, u, v))
    }
}

/// A closest hit.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    /// Distance along the ray.
    pub t: f32,
    /// Triangle index in the original scene order.
    pub tri: u32,
    /// Barycentrics of vertices 1 and 2.
    pub uv: Vec2,
}

/// The BVH and its triangles.
pub struct Accel {
    bvh: CwBvh,
    tris: Vec<TriGeom>,
    /// Original triangle index of each BVH-ordered triangle.
    order: Vec<u32>,
}

impl Accel {
    /// Builds the BVH over `positions` (one `[v0, v1, v2]` per triangle).
    pub fn build(positions: &[[Vec3; 3]]) -> Accel {
        if positions.is_empty() {
            return Accel { bvh: CwBvh::default(), tris: Vec::new(), order: Vec::new() };
        }
        let tris: Vec<Triangle> =
            positions.iter().map(|p| Triangle { v0: p[0].into(), v1: p[1].into(), v2: p[2].into() }).collect();
        let bvh = obvhs::cwbvh::builder::build_cwbvh_from_tris(
            &tris,
            obvhs::BvhBuildParams::medium_build(),
            &mut std::time::Duration::default(),
        );
        let order: Vec<u32> = bvh.primitive_indices.clone();
        let geoms = order
            .iter()
            .map(|&i| {
                let p = positions[i as usize];
                TriGeom { v0: p[0].into(), e1: (p[1] - p[0]).into(), e2: (p[2] - p[0]).into() }
            })
            .collect();
        Accel { bvh, tris: geoms, order }
    }

    /// Bytes held by the BVH nodes, its primitive indices and the intersection triangles.
    pub fn memory_bytes(&self) -> usize {
        self.bvh.nodes.len() * std::mem::size_of::<obvhs::cwbvh::node::CwBvhNode>()
            + self.bvh.primitive_indices.len() * 4
            + self.tris.len() * std::mem::size_of::<TriGeom>()
            + self.order.len() * 4
    }

    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.tris.len()
    }

    /// True if there are no triangles.
    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }

    /// Closest hit along `o + t d`, `t` in `(tmin, tmax)`. `accept(tri, u, v)` may reject a hit
    /// (alpha testing), in which case traversal goes on.
    #[inline]
    pub fn closest(
        &self,
        o: Vec3,
        d: Vec3,
        tmin: f32,
        tmax: f32,
        accept: impl Fn(u32, f32, f32) -> bool,
    ) -> Option<Hit> {
        if self.tris.is_empty() {
            return None;
        }
        let ray = Ray::new(o.into(), d.into(), tmin, tmax);
        let mut rh = RayHit::none();
        let mut best = Hit { t: f32::INFINITY, tri: 0, uv: Vec2::ZERO };
        let found = self.bvh.ray_traverse(ray, &mut rh, |r, id| {
            match self.tris[id].intersect(r.origin, r.direction, r.tmin, r.tmax) {
                Some((t, u, v)) if accept(self.order[id], u, v) => {
                    if t < best.t {
                        best = Hit { t, tri: self.order[id], uv: Vec2::new(u, v) };
                    }
                    t
                }
                _ => f32::INFINITY,
            }
        });
        (found && best.t.is_finite()).then_some(best)
    }

    /// True if anything (accepted by `accept`) blocks `o + t d` for `t` in `(tmin, tmax)`.
    #[inline]
    pub fn occluded(&self, o: Vec3, d: Vec3, tmin: f32, tmax: f32, accept: impl Fn(u32, f32, f32) -> bool) -> bool {
        if self.tris.is_empty() {
            return false;
        }
        let ray = Ray::new(o.into(), d.into(), tmin, tmax);
        !self.bvh.ray_traverse_miss(ray, |r, id| match self.tris[id].intersect(r.origin, r.direction, r.tmin, r.tmax) {
            Some((t, u, v)) if accept(self.order[id], u, v) => t,
            _ => f32::INFINITY,
        })
    }
}
