//! Streams of incoherent rays (random rays, or a batch of bounce or shadow rays) traced
//! [`STREAM`] at a time, interleaved: each ray in turn advances by one node or leaf and then
//! prefetches the node or leaf it will visit next, so that while that load is on its way the
//! other rays work. A ray traced alone waits for memory at nearly every level of a tree that
//! does not fit in the cache (a node's children are fetched only once the node is read); here
//! the waits of [`STREAM`] rays overlap. This is asynchronous memory-access chaining
//! (Kocberber, Falsafi and Grot 2015, "Asynchronous Memory Access Chaining", PVLDB 9(4)),
//! applied to BVH traversal; GPU ray tracers hide the same latency with many rays per core.
//!
//! Each ray runs exactly the traversal it runs alone ([`Bvh::closest`], [`Bvh::occluded`]):
//! the same steps in the same order, only interleaved with other rays' steps. So each gets
//! the same answer, bit for bit, including which of two triangles at the same distance is
//! named (tested). Prefetches are only hints and change no result.

use super::bvh::{BoxTest, Bvh, Closest, Occluded, Query, RawHit, RawRay, Traversal, INLINE_STACK};
use glam::Vec3A;

/// Rays in flight in a stream. Random rays on the 1.3 M-triangle icosphere (one core, AVX2,
/// 15.5 MB of nodes and 47 MB of triangles against 8 MB of L3): one by one 0.86 s; 4 in
/// flight 0.63 s, 8 0.59 s, 12 0.58 s, 16 0.62 s (`docs/design.md`, "The ray kernel").
pub const STREAM: usize = 8;

/// The ray an idle slot is built with before its first real ray.
const IDLE: RawRay = (Vec3A::ZERO, Vec3A::X, 0.0, 0.0);

/// Runs `slots` over rays `ray(0) .. ray(n - 1)`, each ray's answer reported once as
/// `out(i, answer)`, in the order the rays finish. The slots' traversals are built without
/// their own prefetching: the stream prefetches, once per step, the node or leaf each ray
/// visits next, and a ray's other children wait on its stack to be fetched when they come
/// up. Prefetching those too, as a ray alone does, was slower (random rays, closest hits
/// 0.62 against 0.59 s; occlusion 1.44–1.47× one by one against 1.56×).
#[inline(always)]
fn interleave<T: Traversal>(
    bvh: &Bvh,
    mut slots: [T; STREAM],
    n: usize,
    ray: impl Fn(usize) -> RawRay,
    accept: &impl Fn(u32, f32, f32) -> bool,
    mut out: impl FnMut(usize, T::Out),
) {
    // `ids[k]`: the ray in slot `k`, or `None` once the rays have run out.
    let mut ids = [None; STREAM];
    let mut next = 0;
    for (slot, id) in slots.iter_mut().zip(&mut ids) {
        if next < n {
            slot.restart(bvh, ray(next));
            *id = Some(next);
            next += 1;
        }
    }
    let mut busy = ids.iter().flatten().count();
    while busy > 0 {
        for (slot, id) in slots.iter_mut().zip(&mut ids) {
            let Some(i) = *id else { continue };
            if slot.step(bvh, accept) {
                bvh.prefetch_ref(slot.current());
                continue;
            }
            out(i, slot.answer());
            if next < n {
                slot.restart(bvh, ray(next));
                *id = Some(next);
                next += 1;
            } else {
                *id = None;
                busy -= 1;
            }
        }
    }
}

/// Closest hits of a stream: `n` rays given by `ray`, answers to `out`.
struct ClosestStream<'f, F, G, H> {
    n: usize,
    ray: G,
    accept: &'f F,
    out: H,
}

impl<F, G, H> Query for ClosestStream<'_, F, G, H>
where
    F: Fn(u32, f32, f32) -> bool,
    G: Fn(usize) -> RawRay,
    H: FnMut(usize, Option<RawHit>),
{
    type Out = ();
    #[inline(always)]
    fn run<R: BoxTest>(self, bvh: &Bvh) {
        let mut stacks = [[(0, 0.0); INLINE_STACK]; STREAM];
        let slots = stacks.each_mut().map(|s| Closest::<R>::new(bvh, s, IDLE, false));
        interleave(bvh, slots, self.n, self.ray, self.accept, self.out);
    }
}

/// Occlusion tests of a stream: `n` rays given by `ray`, answers to `out`.
struct OccludedStream<'f, F, G, H> {
    n: usize,
    ray: G,
    accept: &'f F,
    out: H,
}

impl<F, G, H> Query for OccludedStream<'_, F, G, H>
where
    F: Fn(u32, f32, f32) -> bool,
    G: Fn(usize) -> RawRay,
    H: FnMut(usize, bool),
{
    type Out = ();
    #[inline(always)]
    fn run<R: BoxTest>(self, bvh: &Bvh) {
        let mut stacks = [[0; INLINE_STACK]; STREAM];
        let slots = stacks.each_mut().map(|s| Occluded::<R>::new(bvh, s, IDLE, false));
        interleave(bvh, slots, self.n, self.ray, self.accept, self.out);
    }
}

impl Bvh {
    /// Whether streams interleave their rays: only trees that do not fit in the cache gain
    /// from it, the ones that prefetch ([`Bvh::prefetches`]); in smaller ones the rays find
    /// their nodes in cache anyway and the switching costs 5–10% (random rays on the demo
    /// scene, 7 k triangles, and on FlightHelmet, 95 k, 4.6 MB; with or without the
    /// prefetches). And each ray's stack must fit in a slot's inline stack (every tree of
    /// practical depth does).
    pub(super) fn interleaves(&self) -> bool {
        self.prefetches() && self.stack_need() <= INLINE_STACK
    }

    /// The closest accepted hits of rays `ray(0) .. ray(n - 1)`, each reported once as
    /// `out(i, hit)` (in the order the rays finish, not by index): for each, what
    /// [`Self::closest`] finds for it, bit for bit.
    pub(super) fn closest_stream(
        &self,
        n: usize,
        ray: impl Fn(usize) -> RawRay,
        accept: &impl Fn(u32, f32, f32) -> bool,
        mut out: impl FnMut(usize, Option<RawHit>),
    ) {
        if self.interleaves() {
            self.dispatch(ClosestStream { n, ray, accept, out });
        } else {
            for i in 0..n {
                let (o, d, tmin, tmax) = ray(i);
                out(i, self.closest((o, d), (tmin, tmax), false, accept));
            }
        }
    }

    /// Whether rays `ray(0) .. ray(n - 1)` are occluded, each reported once as
    /// `out(i, occluded)` (in the order the rays finish): for each, what [`Self::occluded`]
    /// says.
    pub(super) fn occluded_stream(
        &self,
        n: usize,
        ray: impl Fn(usize) -> RawRay,
        accept: &impl Fn(u32, f32, f32) -> bool,
        mut out: impl FnMut(usize, bool),
    ) {
        if self.interleaves() {
            self.dispatch(OccludedStream { n, ray, accept, out });
        } else {
            for i in 0..n {
                let (o, d, tmin, tmax) = ray(i);
                out(i, self.occluded(o, d, tmin, tmax, accept));
            }
        }
    }
}
