//! Ray acceleration: an 8-wide BVH over all world-space triangles (topology from obvhs's PLOC
//! builder, collapsed and traversed here, see [`bvh`]) with the watertight triangle test of
//! Woop et al. 2013 ([`triangle`]). Intersection data (vertices in SIMD blocks, in BVH order)
//! is kept apart from shading data, so traversal touches only what it needs. Rays go one by
//! one; for camera rays through neighbouring pixels, eight at a time in a packet ([`packet`]);
//! or, for many incoherent rays, several in flight at once ([`stream`]); all with the same
//! hits.

pub mod bvh;
pub mod packet;
pub mod stream;
pub mod triangle;

pub use bvh::{Simd, MAX_TRIANGLES};
use glam::{Vec2, Vec3};
pub use packet::PACKET;
pub use stream::STREAM;
pub use triangle::{ShearedRay, Tri4, Tri4Ray, TriGeom};

/// A closest hit.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    /// Distance along the ray.
    pub t: f32,
    /// Triangle index, in the order [`Accel::build`] returns.
    pub tri: u32,
    /// Barycentrics of vertices 1 and 2.
    pub uv: Vec2,
}

impl Hit {
    /// The hit the traversal reports as `(t, triangle, V/det, W/det)`.
    #[inline(always)]
    fn from_raw((t, tri, u, v): bvh::RawHit) -> Hit {
        Hit { t, tri, uv: Vec2::new(u, v) }
    }
}

/// A ray `o + t d` over the distances `t` in `(tmin, tmax)`, for the stream queries.
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    /// Origin.
    pub o: Vec3,
    /// Direction (any length; distances are in its units).
    pub d: Vec3,
    /// Start of the distance interval (excluded).
    pub tmin: f32,
    /// End of the distance interval (excluded).
    pub tmax: f32,
}

impl Ray {
    /// The whole ray, `t` in `(0, ∞)`.
    pub fn new(o: Vec3, d: Vec3) -> Ray {
        Ray { o, d, tmin: 0.0, tmax: f32::INFINITY }
    }

    /// As the traversal takes it.
    #[inline(always)]
    fn raw(&self) -> bvh::RawRay {
        (self.o.into(), self.d.into(), self.tmin, self.tmax)
    }
}

/// The BVH and its triangles.
pub struct Accel {
    bvh: Option<bvh::Bvh>,
    len: usize,
}

impl Accel {
    /// Builds the BVH over `positions` (one `[v0, v1, v2]` per triangle, at most
    /// [`MAX_TRIANGLES`]). The BVH numbers the triangles in its own order, the one that lays
    /// them out in memory: it returns that order too, `order[i]` being the index in
    /// `positions` of the triangle that hits call `i`. Callers reorder their per-triangle data
    /// by it, so that no table maps one numbering to the other.
    ///
    /// # Panics
    /// With more than [`MAX_TRIANGLES`] triangles (scene import caps the count below it).
    pub fn build(positions: &[[Vec3; 3]]) -> (Accel, Vec<u32>) {
        if positions.is_empty() {
            return (Accel { bvh: None, len: 0 }, Vec::new());
        }
        let (bvh, order) = bvh::Bvh::build(positions);
        (Accel { bvh: Some(bvh), len: positions.len() }, order)
    }

    /// The instruction set of the box tests ([`Simd::detect`] unless changed).
    pub fn simd(&self) -> Simd {
        self.bvh.as_ref().map_or(Simd::detect(), |b| b.simd())
    }

    /// Chooses the instruction set of the box tests (for tests and benchmarks). Returns false,
    /// changing nothing, if the CPU lacks it.
    pub fn set_simd(&mut self, simd: Simd) -> bool {
        match &mut self.bvh {
            Some(b) => b.set_simd(simd),
            None => simd.available(),
        }
    }

    /// Bytes held by the BVH nodes and the intersection triangles.
    pub fn memory_bytes(&self) -> usize {
        self.bvh.as_ref().map_or(0, |b| b.memory_bytes())
    }

    /// Leaves, and how many of them run from one triangle block into the next.
    pub fn leaves(&self) -> (usize, usize) {
        self.bvh.as_ref().map_or((0, 0), |b| b.leaves())
    }

    /// Nodes, triangle blocks (four triangles each, at most) and node levels of the BVH.
    pub fn shape(&self) -> (usize, usize, usize) {
        self.bvh.as_ref().map_or((0, 0, 0), |b| b.shape())
    }

    /// Whether traversal prefetches the children a ray will visit (trees too big for the
    /// cache; never in [`Self::closest_coherent`]).
    pub fn prefetches(&self) -> bool {
        self.bvh.as_ref().is_some_and(|b| b.prefetches())
    }

    /// Whether [`Self::closest_stream`] and [`Self::occluded_stream`] interleave their rays
    /// (trees too big for the cache; in smaller ones they go one by one).
    pub fn interleaves(&self) -> bool {
        self.bvh.as_ref().is_some_and(|b| b.interleaves())
    }

    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True if there are no triangles.
    pub fn is_empty(&self) -> bool {
        self.len == 0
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
        let (t, tri, u, v) = self.bvh.as_ref()?.closest((o.into(), d.into()), (tmin, tmax), false, &accept)?;
        Some(Hit::from_raw((t, tri, u, v)))
    }

    /// The closest hit along the whole ray `o + t d`, `t > 0`, for one of a coherent batch of
    /// rays (camera rays through neighbouring pixels, in order): the same hit as
    /// [`Self::closest`], found without prefetching, which only costs such rays (their nodes
    /// are in cache from their neighbours).
    #[inline]
    pub fn closest_coherent(&self, o: Vec3, d: Vec3, accept: impl Fn(u32, f32, f32) -> bool) -> Option<Hit> {
        let (t, tri, u, v) = self.bvh.as_ref()?.closest((o.into(), d.into()), (0.0, f32::INFINITY), true, &accept)?;
        Some(Hit::from_raw((t, tri, u, v)))
    }

    /// The closest hits of a packet of up to [`PACKET`] coherent rays `(o, d)` (camera rays
    /// through neighbouring pixels), each in `(0, ∞)` like [`Self::closest_coherent`], into
    /// `out[i]` for ray `i`: traced together where the CPU has AVX and the rays share the
    /// triangle test's axis permutation ([`packet`]), else one by one. Either way each ray gets
    /// the distance [`Self::closest_coherent`] gives it, bit for bit, and the same triangle,
    /// except that of two triangles hit at exactly the same distance either may be named.
    /// Returns whether the rays went as one packet.
    ///
    /// # Panics
    /// If `rays` is empty or longer than [`PACKET`], or `out` is shorter than `rays`.
    pub fn closest_packet(
        &self,
        rays: &[(Vec3, Vec3)],
        accept: impl Fn(u32, f32, f32) -> bool,
        out: &mut [Option<Hit>],
    ) -> bool {
        assert!(!rays.is_empty() && rays.len() <= PACKET && out.len() >= rays.len(), "{} rays", rays.len());
        let Some(bvh) = &self.bvh else {
            out[..rays.len()].fill(None);
            return false;
        };
        let mut raw = [None; PACKET];
        let mut r = [(glam::Vec3A::ZERO, glam::Vec3A::ZERO); PACKET];
        for (a, &(o, d)) in r.iter_mut().zip(rays) {
            *a = (o.into(), d.into());
        }
        let packet = bvh.closest_packet(&r[..rays.len()], &accept, &mut raw);
        if !packet {
            for (h, &(o, d)) in raw.iter_mut().zip(&r[..rays.len()]) {
                *h = bvh.closest((o, d), (0.0, f32::INFINITY), true, &accept);
            }
        }
        for (h, raw) in out.iter_mut().zip(&raw[..rays.len()]) {
            *h = raw.map(Hit::from_raw);
        }
        packet
    }

    /// The closest accepted hits of many rays (incoherent ones: random rays, a batch of bounce
    /// rays), into `out[i]` for ray `i`: traced [`STREAM`] at a time, interleaved so that their
    /// waits for memory overlap ([`stream`]). Each gets what [`Self::closest`] finds for it, bit
    /// for bit. Only worth it for trees larger than the cache; coherent rays go faster in
    /// packets ([`Self::closest_packet`]).
    ///
    /// # Panics
    /// If `out` is shorter than `rays`.
    pub fn closest_stream(&self, rays: &[Ray], accept: impl Fn(u32, f32, f32) -> bool, out: &mut [Option<Hit>]) {
        assert!(out.len() >= rays.len(), "{} rays, {} answers", rays.len(), out.len());
        let Some(bvh) = &self.bvh else {
            out[..rays.len()].fill(None);
            return;
        };
        bvh.closest_stream(rays.len(), |i| rays[i].raw(), &accept, |i, h| out[i] = h.map(Hit::from_raw));
    }

    /// Whether each of many rays is occluded ([`Self::occluded`]), into `out[i]` for ray `i`:
    /// traced interleaved like [`Self::closest_stream`], with the same answers as one by one.
    ///
    /// # Panics
    /// If `out` is shorter than `rays`.
    pub fn occluded_stream(&self, rays: &[Ray], accept: impl Fn(u32, f32, f32) -> bool, out: &mut [bool]) {
        assert!(out.len() >= rays.len(), "{} rays, {} answers", rays.len(), out.len());
        let Some(bvh) = &self.bvh else {
            out[..rays.len()].fill(false);
            return;
        };
        bvh.occluded_stream(rays.len(), |i| rays[i].raw(), &accept, |i, o| out[i] = o);
    }

    /// True if anything (accepted by `accept`) blocks `o + t d` for `t` in `(tmin, tmax)`.
    #[inline]
    pub fn occluded(&self, o: Vec3, d: Vec3, tmin: f32, tmax: f32, accept: impl Fn(u32, f32, f32) -> bool) -> bool {
        self.bvh.as_ref().is_some_and(|b| b.occluded(o.into(), d.into(), tmin, tmax, &accept))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::rng::Rng;
    use glam::Vec3A;

    fn point(rng: &mut Rng, scale: f32) -> Vec3 {
        Vec3::new(rng.next_f32() - 0.5, rng.next_f32() - 0.5, rng.next_f32() - 0.5) * scale
    }

    fn dir(rng: &mut Rng) -> Vec3 {
        loop {
            let p = point(rng, 2.0);
            if p.length_squared() > 1e-4 && p.length_squared() <= 1.0 {
                return p.normalize();
            }
        }
    }

    /// A soup of random triangles of many sizes, with degenerate ones (a repeated vertex, three
    /// collinear vertices) and exact duplicates.
    fn soup(rng: &mut Rng, n: usize) -> Vec<[Vec3; 3]> {
        let mut tris = Vec::with_capacity(n);
        while tris.len() < n {
            let c = point(rng, 4.0);
            let s = 0.01 + rng.next_f32() * 0.6;
            let t = [c + point(rng, s), c + point(rng, s), c + point(rng, s)];
            match tris.len() % 50 {
                0 => tris.push([t[0], t[0], t[1]]),
                1 => tris.push([t[0], (t[0] + t[1]) * 0.5, t[1]]),
                2 if !tris.is_empty() => tris.push(tris[tris.len() - 1]),
                _ => tris.push(t),
            }
        }
        tris
    }

    /// The 4-wide test gives, lane by lane, bit for bit what the one-triangle reference gives:
    /// the same operations on the same numbers (so the watertightness argument carries over).
    #[test]
    fn tri4_agrees_with_the_scalar_test_bit_for_bit() {
        let mut rng = Rng::new(7);
        let tris = soup(&mut rng, 400);
        let mut hits = 0;
        for _ in 0..500 {
            let o = point(&mut rng, 6.0);
            // Aim at a vertex or an edge midpoint of some triangle half of the time.
            let d = if rng.next_f32() < 0.5 {
                let t = tris[(rng.next_u64() % tris.len() as u64) as usize];
                let target = if rng.next_f32() < 0.5 { t[0] } else { (t[1] + t[2]) * 0.5 };
                (target - o).normalize()
            } else {
                dir(&mut rng)
            };
            let sr = ShearedRay::new(Vec3A::from(o), Vec3A::from(d));
            for chunk in tris.chunks(4) {
                let block = Tri4::new(chunk);
                let (mask, t, u, v) = block.intersect(&Tri4Ray::new(&sr), 0.0, f32::INFINITY);
                for (lane, p) in chunk.iter().enumerate() {
                    let reference = TriGeom::new(*p).intersect(&sr, 0.0, f32::INFINITY);
                    let got = (mask & (1 << lane) != 0).then(|| (t[lane], u[lane], v[lane]));
                    let bits = |h: Option<(f32, f32, f32)>| h.map(|(a, b, c)| (a.to_bits(), b.to_bits(), c.to_bits()));
                    assert_eq!(bits(got), bits(reference), "ray {o} {d}, triangle {p:?}");
                    hits += reference.is_some() as usize;
                }
                for lane in chunk.len()..4 {
                    assert_eq!(mask & (1 << lane), 0, "an unused lane never hits");
                }
            }
        }
        assert!(hits > 150, "the test must exercise hits: {hits}");
    }

    /// Closest hit and occlusion through the BVH equal a brute-force loop over all triangles,
    /// with and without an `accept` that rejects every third triangle (alpha testing).
    /// The instruction sets this CPU can run; AVX must be among them on x86-64 machines that
    /// have it, so that both traversal paths are tested there.
    fn simd_variants() -> Vec<Simd> {
        let v: Vec<Simd> = [Simd::Sse, Simd::Avx].into_iter().filter(|s| s.available()).collect();
        if v.len() == 1 {
            eprintln!("note: this CPU has no AVX; only the SSE traversal is tested");
        }
        v
    }

    #[test]
    fn bvh_agrees_with_brute_force() {
        for simd in simd_variants() {
            bvh_agrees_with_brute_force_on(simd);
        }
    }

    fn bvh_agrees_with_brute_force_on(simd: Simd) {
        let mut rng = Rng::new(11);
        let tris = soup(&mut rng, 3000);
        let (mut accel, order) = Accel::build(&tris);
        assert!(accel.set_simd(simd));
        assert_eq!(accel.simd(), simd);
        assert_eq!(accel.len(), 3000);
        let mut seen = vec![false; tris.len()];
        order.iter().for_each(|&i| seen[i as usize] = true);
        assert!(seen.iter().all(|&s| s), "the BVH's order is a permutation");
        let (nodes, blocks, depth) = accel.shape();
        assert_eq!(blocks, 750, "every block is full");
        assert!(nodes > 100 && depth >= 4, "{nodes} {depth}");
        let (leaves, spanning) = accel.leaves();
        // Both kinds of leaf occur, so both paths of the leaf test are checked below.
        assert!(spanning > 0 && spanning < leaves, "{spanning} of {leaves} leaves run into a second block");
        let geoms: Vec<TriGeom> = tris.iter().map(|p| TriGeom::new(*p)).collect();
        let mut hits = 0;
        for i in 0..2000 {
            let o = point(&mut rng, 10.0);
            let d = dir(&mut rng);
            let tmax = if i % 3 == 0 { 2.0 + rng.next_f32() * 4.0 } else { f32::INFINITY };
            let sr = ShearedRay::new(Vec3A::from(o), Vec3A::from(d));
            for reject in [false, true] {
                let accept = |t: u32, _: f32, _: f32| !(reject && t.is_multiple_of(3));
                let brute = geoms
                    .iter()
                    .enumerate()
                    .filter_map(|(k, g)| g.intersect(&sr, 0.0, tmax).map(|h| (k as u32, h)))
                    .filter(|(k, h)| accept(*k, h.1, h.2))
                    .min_by(|a, b| a.1 .0.total_cmp(&b.1 .0));
                // The BVH names triangles in its own order.
                let accept_bvh = |t: u32, u: f32, v: f32| accept(order[t as usize], u, v);
                let got = accel.closest(o, d, 0.0, tmax, accept_bvh).map(|h| Hit { tri: order[h.tri as usize], ..h });
                match (got, brute) {
                    (None, None) => {}
                    (Some(h), Some((k, (t, _, _)))) => {
                        // Ties between overlapping triangles may pick either; the distance is
                        // the same and the triangle reported must really be hit there.
                        assert_eq!(h.t, t, "ray {i}");
                        let own = geoms[h.tri as usize].intersect(&sr, 0.0, tmax).map(|x| x.0);
                        assert_eq!(own, Some(t), "ray {i}: triangle {} vs {k}", h.tri);
                        assert!(accept(h.tri, 0.0, 0.0));
                        hits += 1;
                    }
                    (g, b) => panic!("{simd:?} ray {i} ({o}, {d}, tmax {tmax}): bvh {g:?}, brute force {b:?}"),
                }
                assert_eq!(accel.occluded(o, d, 0.0, tmax, accept_bvh), brute.is_some(), "{simd:?} ray {i} occlusion");
            }
        }
        assert!(hits > 200, "the test must exercise hits: {hits}");
    }

    /// The AVX and SSE box tests give the same hits bit for bit (distance, triangle and
    /// barycentrics), rays grazing box planes included: rays aimed at triangle vertices, which
    /// lie on their leaves' box planes, and axis-parallel rays, whose zero direction
    /// components take the tiny-component path of the box test.
    #[test]
    fn avx_and_sse_traversals_agree_bit_for_bit() {
        if !Simd::Avx.available() {
            eprintln!("note: this CPU has no AVX; nothing to compare");
            return;
        }
        let mut rng = Rng::new(23);
        let tris = soup(&mut rng, 3000);
        let (mut accel, _) = Accel::build(&tris);
        let bits = |h: Option<Hit>| h.map(|h| (h.t.to_bits(), h.tri, h.uv.x.to_bits(), h.uv.y.to_bits()));
        let (mut hits, mut occluded) = (0, 0);
        for i in 0..20_000 {
            let o = point(&mut rng, 10.0);
            let d = match i % 4 {
                0 => (tris[i % tris.len()][i % 3] - o).normalize(),
                1 => [Vec3::X, Vec3::NEG_Y, Vec3::Z][i % 3],
                _ => dir(&mut rng),
            };
            let tmax = if i % 5 == 0 { 1.0 + rng.next_f32() * 4.0 } else { f32::INFINITY };
            let accept = |t: u32, _: f32, _: f32| !t.is_multiple_of(7);
            let mut got = Vec::new();
            for simd in [Simd::Sse, Simd::Avx] {
                assert!(accel.set_simd(simd));
                got.push((bits(accel.closest(o, d, 0.0, tmax, accept)), accel.occluded(o, d, 0.0, tmax, accept)));
            }
            assert_eq!(got[0], got[1], "ray {i} ({o}, {d}, tmax {tmax}): SSE vs AVX");
            hits += got[0].0.is_some() as u32;
            occluded += got[0].1 as u32;
        }
        assert!(hits > 2000 && occluded > 2000, "the test must exercise hits: {hits} {occluded}");
    }

    /// No triangles: nothing is hit, nothing occludes.
    #[test]
    fn empty_scene() {
        let (accel, order) = Accel::build(&[]);
        assert!(order.is_empty());
        assert!(accel.is_empty());
        assert!(accel.closest(Vec3::ZERO, Vec3::X, 0.0, f32::INFINITY, |_, _, _| true).is_none());
        assert!(!accel.occluded(Vec3::ZERO, Vec3::X, 0.0, f32::INFINITY, |_, _, _| true));
    }

    /// A single triangle is a root leaf.
    #[test]
    fn one_triangle() {
        let (accel, _) =
            Accel::build(&[[Vec3::new(-1.0, -1.0, 2.0), Vec3::new(1.0, -1.0, 2.0), Vec3::new(0.0, 1.0, 2.0)]]);
        let h = accel.closest(Vec3::ZERO, Vec3::Z, 0.0, f32::INFINITY, |_, _, _| true).map(|h| h.t);
        assert_eq!(h, Some(2.0));
        assert!(!accel.occluded(Vec3::ZERO, Vec3::Z, 0.0, 1.5, |_, _, _| true));
        assert!(accel.occluded(Vec3::ZERO, Vec3::Z, 0.0, 2.5, |_, _, _| true));
    }
}

#[cfg(test)]
mod deep_tests {
    use super::*;

    /// Triangles at geometrically growing distances give a deep tree, whose traversal needs
    /// more stack than is kept inline; hits must still be exact.
    #[test]
    fn deep_tree_uses_a_heap_stack() {
        let tris: Vec<[Vec3; 3]> = (0..1000)
            .map(|i| {
                let x = 1.05f32.powi(i);
                [Vec3::new(x, -0.5, -0.5), Vec3::new(x, 0.5, -0.5), Vec3::new(x, 0.0, 0.5)]
            })
            .collect();
        let (accel, order) = Accel::build(&tris);
        let (_, _, depth) = accel.shape();
        assert!(depth * (bvh::WIDTH - 1) > bvh::INLINE_STACK, "depth {depth}");
        let h = accel.closest(Vec3::new(2.0, 0.0, 0.0), Vec3::X, 0.0, f32::INFINITY, |_, _, _| true);
        assert_eq!(h.map(|h| order[h.tri as usize]), Some(15)); // 1.05^15 = 2.08 is the first past x = 2
        assert!(accel.occluded(Vec3::new(2.0, 0.0, 0.0), Vec3::X, 0.0, 0.1, |_, _, _| true));
        assert!(!accel.occluded(Vec3::new(2.0, 0.0, 0.0), Vec3::X, 0.0, 0.05, |_, _, _| true));
    }
}
