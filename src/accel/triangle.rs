//! The watertight ray/triangle test of Woop, Benthin and Wald 2013 ("Watertight Ray/Triangle
//! Intersection", JCGT 2(1)), one triangle at a time ([`TriGeom`], the reference) and four at a
//! time in SIMD lanes ([`Tri4`], what traversal uses). Both evaluate exactly the same float
//! operations per triangle, so they agree bit for bit and both are watertight.

use glam::{BVec4A, Vec3, Vec3A, Vec4};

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

/// A ray prepared for the watertight triangle test: the axis `kz` where the direction is
/// largest becomes the ray's "z", `kx`, `ky` the others (swapped when `d[kz] < 0` to keep the
/// winding), and the shear `S = (d[kx]/d[kz], d[ky]/d[kz], 1/d[kz])` maps the ray onto +z
/// (Woop et al. 2013, §3 and Listing 1).
#[derive(Clone, Copy, Debug)]
pub struct ShearedRay {
    pub(super) o: Vec3A,
    pub(super) k: [u8; 3],
    pub(super) s: Vec3A,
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

/// A [`ShearedRay`] prepared for [`Tri4::intersect`] once per ray rather than once per block:
/// its permutation as indices, and its origin (in the permuted axes `kx, ky, kz`) and shear in
/// every lane.
#[derive(Clone, Copy, Debug)]
pub struct Tri4Ray {
    k: [usize; 3],
    o: [Vec4; 3],
    s: [Vec4; 3],
}

impl Tri4Ray {
    /// The lanes of `r`.
    #[inline]
    pub fn new(r: &ShearedRay) -> Tri4Ray {
        let k = r.k.map(usize::from);
        Tri4Ray {
            k,
            o: k.map(|a| Vec4::splat(r.o[a])),
            s: [Vec4::splat(r.s.x), Vec4::splat(r.s.y), Vec4::splat(r.s.z)],
        }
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

/// `p q − s t` in f64, rounded to f32: the paper's fallback for edge functions that come out
/// exactly zero in f32 (§3.3), which decides rays through edges and vertices consistently.
#[inline(never)]
pub(super) fn edge_f64(p: f32, q: f32, s: f32, t: f32) -> f32 {
    (p as f64 * q as f64 - s as f64 * t as f64) as f32
}

impl TriGeom {
    /// The watertight test: vertices relative to the origin, sheared so the ray is the +z
    /// axis; the 2D edge functions `U, V, W` decide the hit, exactly consistently for the two
    /// triangles sharing an edge (they compute the same products with opposite signs), so no
    /// ray passes between them. Edge functions that come out exactly 0 are recomputed in f64.
    /// Returns the hit distance in `(tmin, tmax)` and the barycentrics `(V, W)/det` of
    /// vertices 1 and 2.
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
        // (U, V, W) = (Cx By - Cy Bx, Ax Cy - Ay Cx, Bx Ay - By Ax).
        let mut u = x.z * y.y - y.z * x.y;
        let mut v = x.x * y.z - y.x * x.z;
        let mut w = x.y * y.x - y.y * x.x;
        if u == 0.0 || v == 0.0 || w == 0.0 {
            u = edge_f64(x.z, y.y, y.z, x.y);
            v = edge_f64(x.x, y.z, y.x, x.z);
            w = edge_f64(x.y, y.x, y.y, x.x);
        }
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            return None;
        }
        let det = u + v + w;
        if det == 0.0 {
            return None;
        }
        let z = Vec3A::splat(r.s.z) * pz;
        let t = (u * z.x + v * z.y + w * z.z) / det;
        (t > tmin && t < tmax).then_some((t, v / det, w / det))
    }
}

/// Four triangles in SIMD lanes: `v[3 j + a]` holds axis `a` of vertex `j` of the four
/// triangles. Unused lanes hold NaN vertices, which every comparison rejects. A block does not
/// store which triangles it holds: the BVH numbers the triangles in block order (lane `l` of
/// block `b` is triangle `4 b + l`). 144 bytes.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
pub struct Tri4 {
    pub(super) v: [Vec4; 9],
}

impl Tri4 {
    /// Up to four triangles, in lanes 0, 1, ….
    pub fn new(tris: &[[Vec3; 3]]) -> Tri4 {
        debug_assert!(!tris.is_empty() && tris.len() <= 4);
        let mut v = [Vec4::NAN; 9];
        for (lane, p) in tris.iter().enumerate() {
            for (j, q) in p.iter().enumerate() {
                for a in 0..3 {
                    v[3 * j + a][lane] = q[a];
                }
            }
        }
        Tri4 { v }
    }

    /// The watertight test for the four lanes, with the same per-lane float operations as
    /// [`TriGeom::intersect`], for the ray `r` prepared once ([`Tri4Ray::new`]). Returns the
    /// bitmask of lanes hit in `(tmin, tmax)`, and `t`, `V/det`, `W/det` per lane.
    #[inline(always)]
    pub fn intersect(&self, r: &Tri4Ray, tmin: f32, tmax: f32) -> (u32, Vec4, Vec4, Vec4) {
        let [kx, ky, kz] = r.k;
        let [okx, oky, okz] = r.o;
        let [sx, sy, sz] = r.s;
        let v = &self.v;
        // Vertices relative to the origin in the ray's permuted axes, then sheared.
        let az = v[kz] - okz;
        let bz = v[3 + kz] - okz;
        let cz = v[6 + kz] - okz;
        let ax = (v[kx] - okx) - sx * az;
        let ay = (v[ky] - oky) - sy * az;
        let bx = (v[3 + kx] - okx) - sx * bz;
        let by = (v[3 + ky] - oky) - sy * bz;
        let cx = (v[6 + kx] - okx) - sx * cz;
        let cy = (v[6 + ky] - oky) - sy * cz;
        let mut u = cx * by - cy * bx;
        let mut vv = ax * cy - ay * cx;
        let mut w = bx * ay - by * ax;
        let zero = Vec4::ZERO;
        let zmask = (u.cmpeq(zero) | vv.cmpeq(zero) | w.cmpeq(zero)).bitmask();
        if zmask != 0 {
            for lane in 0..4 {
                if zmask & (1 << lane) != 0 {
                    u[lane] = edge_f64(cx[lane], by[lane], cy[lane], bx[lane]);
                    vv[lane] = edge_f64(ax[lane], cy[lane], ay[lane], cx[lane]);
                    w[lane] = edge_f64(bx[lane], ay[lane], by[lane], ax[lane]);
                }
            }
        }
        let neg: BVec4A = u.cmplt(zero) | vv.cmplt(zero) | w.cmplt(zero);
        let pos: BVec4A = u.cmpgt(zero) | vv.cmpgt(zero) | w.cmpgt(zero);
        let det = u + vv + w;
        let t = (u * (sz * az) + vv * (sz * bz) + w * (sz * cz)) / det;
        let hit = !(neg & pos) & det.cmpne(zero) & t.cmpgt(Vec4::splat(tmin)) & t.cmplt(Vec4::splat(tmax));
        (hit.bitmask(), t, vv / det, w / det)
    }
}
