//! Ray acceleration: an `obvhs` CWBVH over all world-space triangles, with a watertight
//! triangle test (Woop et al. 2013). Intersection data (three vertices, in BVH primitive
//! order) is kept apart from shading data, so traversal touches only what it needs.

use glam::{Vec2, Vec3, Vec3A};
use obvhs::aabb::Aabb;
use obvhs::cwbvh::CwBvh;
use obvhs::ray::{Ray, RayHit};
use obvhs::triangle::Triangle;
use obvhs::Boundable;

/// A triangle for intersection, stored by coordinate (structure of arrays): `x` holds the x
/// of vertices 0, 1, 2, and so on, so one SIMD operation transforms all three vertices.
#[derive(Clone, Copy, Debug)]
#[repr(C)]
pub struct TriGeom {
    /// x of vertices 0, 1, 2.
    pub x: Vec3A,
    /// y of vertices 0, 1, 2.
    pub y: Vec3A,
    /// z of vertices 0, 1, 2.
    pub z: Vec3A,
}

impl TriGeom {
    /// From three vertices.
    pub fn new(p: [Vec3; 3]) -> TriGeom {
        TriGeom {
            x: Vec3A::new(p[0].x, p[1].x, p[2].x),
            y: Vec3A::new(p[0].y, p[1].y, p[2].y),
            z: Vec3A::new(p[0].z, p[1].z, p[2].z),
        }
    }
}

/// A ray prepared for the watertight triangle test of Woop, Benthin and Wald 2013
/// ("Watertight Ray/Triangle Intersection", JCGT 2(1)): the axis `kz` where the direction is
/// largest becomes the ray's "z", `kx`, `ky` the others (swapped when `d[kz] < 0` to keep the
/// winding), and the shear `S = (d[kx]/d[kz], d[ky]/d[kz], 1/d[kz])` maps the ray onto +z.
#[derive(Clone, Copy, Debug)]
pub struct ShearedRay {
    o: Vec3A,
    k: [u8; 3],
    s: Vec3A,
}

impl ShearedRay {
    /// Precomputes the permutation and shear of a ray (origin `o`, direction `d`).
    #[inline]
    pub fn new(o: Vec3A, d: Vec3A) -> ShearedRay {
        let a = d.abs();
        let kz = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let dz = d[kz];
        ShearedRay { o, k: [kx as u8, ky as u8, kz as u8], s: Vec3A::new(d[kx] / dz, d[ky] / dz, 1.0 / dz) }
    }
}

/// One of three values by a per-ray index (predictable: the same for every triangle a ray
/// meets).
#[inline(always)]
fn pick(k: u8, x: Vec3A, y: Vec3A, z: Vec3A) -> Vec3A {
    match k {
        0 => x,
        1 => y,
        _ => z,
    }
}

impl TriGeom {
    /// The watertight test (Woop et al. 2013, §3): vertices relative to the origin, sheared so
    /// the ray is the +z axis; the 2D edge functions `U, V, W` decide the hit, exactly
    /// consistently for the two triangles sharing an edge (they compute the same products with
    /// opposite signs), so no ray passes between them. Edge functions that come out exactly 0
    /// are recomputed in f64 (the paper's fallback). Returns the hit distance in `(tmin, tmax)`
    /// and the barycentrics `(V, W)/det` of vertices 1 and 2.
    #[inline(always)]
    pub fn intersect(&self, r: &ShearedRay, tmin: f32, tmax: f32) -> Option<(f32, f32, f32)> {
        // Vertices relative to the origin, one lane per vertex.
        let dx = self.x - Vec3A::splat(r.o.x);
        let dy = self.y - Vec3A::splat(r.o.y);
        let dz = self.z - Vec3A::splat(r.o.z);
        let [kx, ky, kz] = r.k;
        let pz = pick(kz, dx, dy, dz);
        // Sheared coordinates: X = (Ax, Bx, Cx), Y = (Ay, By, Cy).
        let x = pick(kx, dx, dy, dz) - Vec3A::splat(r.s.x) * pz;
        let y = pick(ky, dx, dy, dz) - Vec3A::splat(r.s.y) * pz;
        // (U, V, W) = (Cx By - Cy Bx, Ax Cy - Ay Cx, Bx Ay - By Ax) = Y × X.
        let mut uvw = y.cross(x);
        if uvw.x == 0.0 || uvw.y == 0.0 || uvw.z == 0.0 {
            let f = |p: f32, q: f32, s: f32, t: f32| (p as f64 * q as f64 - s as f64 * t as f64) as f32;
            uvw = Vec3A::new(f(x.z, y.y, y.z, x.y), f(x.x, y.z, y.x, x.z), f(x.y, y.x, y.y, x.x));
        }
        let (u, v, w) = (uvw.x, uvw.y, uvw.z);
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            return None;
        }
        let det = u + v + w;
        if det == 0.0 {
            return None;
        }
        let z = Vec3A::splat(r.s.z) * pz;
        let inv = 1.0 / det;
        let t = uvw.dot(z) * inv;
        (t > tmin && t < tmax).then_some((t, v * inv, w * inv))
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
///
/// The scene is stored scaled by a power of two `2^k` that puts its largest coordinate near
/// 2^16: obvhs's traversal clamps every box's entry distance to at least 1e-4 (`EPSILON` in
/// `cwbvh/node.rs`), which would cull surfaces closer than 1e-4 scene units to the ray origin
/// (light leaking through contacts and thin gaps; found by the crack test in
/// `examples/raybench.rs`). Scaling by a power of two is exact in floating point: every
/// coordinate, edge function and hit distance scales exactly, and 1e-4 becomes far below a
/// coordinate's rounding error.
pub struct Accel {
    bvh: CwBvh,
    tris: Vec<TriGeom>,
    /// Original triangle index of each BVH-ordered triangle.
    order: Vec<u32>,
    /// `2^k` and `2^-k`.
    scale: f32,
    inv_scale: f32,
}

/// A triangle's box, padded, as the BVH builder's primitive.
struct PaddedBox(Aabb);

impl Boundable for PaddedBox {
    fn aabb(&self) -> Aabb {
        self.0
    }
}

/// The power of two that brings the largest finite coordinate magnitude `m` near 2^16.
fn scale_for(m: f32) -> (f32, f32) {
    if !(m.is_finite() && m > 0.0) {
        return (1.0, 1.0);
    }
    let k = (16 - m.log2().ceil() as i32).clamp(-60, 60);
    (2f32.powi(k), 2f32.powi(-k))
}

impl Accel {
    /// Builds the BVH over `positions` (one `[v0, v1, v2]` per triangle).
    pub fn build(positions: &[[Vec3; 3]]) -> Accel {
        if positions.is_empty() {
            return Accel { bvh: CwBvh::default(), tris: Vec::new(), order: Vec::new(), scale: 1.0, inv_scale: 1.0 };
        }
        let m =
            positions.iter().flatten().map(|p| p.abs().max_element()).filter(|x| x.is_finite()).fold(0.0f32, f32::max);
        let (scale, inv_scale) = scale_for(m);
        // Boxes padded by 2^-20 of the scene's magnitude (8 ulps at the largest coordinate):
        // obvhs's slab test rounds, so a ray through a vertex or an edge lying exactly on a box
        // face could otherwise see the box as missed (found by the vertex rays of
        // tests/accel.rs).
        let pad = Vec3A::splat(m * scale * (1.0 / (1 << 20) as f32));
        let boxes: Vec<PaddedBox> = positions
            .iter()
            .map(|p| {
                let t = Triangle { v0: (p[0] * scale).into(), v1: (p[1] * scale).into(), v2: (p[2] * scale).into() };
                let b = t.aabb();
                PaddedBox(Aabb::new(b.min - pad, b.max + pad))
            })
            .collect();
        let bvh = obvhs::cwbvh::builder::build_cwbvh(
            &boxes,
            obvhs::BvhBuildParams::medium_build(),
            &mut std::time::Duration::default(),
        );
        let order: Vec<u32> = bvh.primitive_indices.clone();
        let geoms = order.iter().map(|&i| TriGeom::new(positions[i as usize].map(|v| v * scale))).collect();
        Accel { bvh, tris: geoms, order, scale, inv_scale }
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
        let (o, tmin, tmax) = (o * self.scale, tmin * self.scale, tmax * self.scale);
        let ray = Ray::new(o.into(), d.into(), tmin, tmax);
        let sr = ShearedRay::new(o.into(), d.into());
        let mut rh = RayHit::none();
        let mut best = Hit { t: f32::INFINITY, tri: 0, uv: Vec2::ZERO };
        let found = self.bvh.ray_traverse(ray, &mut rh, |r, id| match self.tris[id].intersect(&sr, r.tmin, r.tmax) {
            Some((t, u, v)) if accept(self.order[id], u, v) => {
                if t < best.t {
                    best = Hit { t, tri: self.order[id], uv: Vec2::new(u, v) };
                }
                t
            }
            _ => f32::INFINITY,
        });
        best.t *= self.inv_scale;
        (found && best.t.is_finite()).then_some(best)
    }

    /// True if anything (accepted by `accept`) blocks `o + t d` for `t` in `(tmin, tmax)`.
    #[inline]
    pub fn occluded(&self, o: Vec3, d: Vec3, tmin: f32, tmax: f32, accept: impl Fn(u32, f32, f32) -> bool) -> bool {
        if self.tris.is_empty() {
            return false;
        }
        let (o, tmin, tmax) = (o * self.scale, tmin * self.scale, tmax * self.scale);
        let ray = Ray::new(o.into(), d.into(), tmin, tmax);
        let sr = ShearedRay::new(o.into(), d.into());
        !self.bvh.ray_traverse_miss(ray, |r, id| match self.tris[id].intersect(&sr, r.tmin, r.tmax) {
            Some((t, u, v)) if accept(self.order[id], u, v) => t,
            _ => f32::INFINITY,
        })
    }
}
