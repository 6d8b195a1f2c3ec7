//! An 8-wide BVH with float child boxes in SIMD lanes and leaves of [`Tri4`] blocks, and its
//! traversal: ordered, stack-based, one ray; all eight boxes of a node per AVX test where the
//! CPU has AVX (chosen at run time, [`Simd`]), else two 4-wide SSE tests; four triangles per
//! test (the layout of Embree's BVH8 with triangle4 leaves; Wald et al. 2014, "Embree: A
//! Kernel Framework for Efficient CPU Ray Tracing", §4).
//!
//! The topology comes from obvhs: a PLOC binary BVH (Meister and Bittner 2018) refined by
//! reinsertion (Meister and Bittner 2017), which is then collapsed to eight children per node
//! here, expanding the child of largest surface area first, leaf-sized subtrees too while
//! slots are free. Against four children per node this halves nothing but the depth (12 → 8
//! levels on the 1.3 M-triangle icosphere), and that is what random rays, which miss the cache
//! at every level, pay for: +30–40% on them, primary rays equal (`BENCHMARKS.md`).
//!
//! The box test is robust (Ize 2013, "Robust BVH Ray Traversal", JCGT 2(2); pbrt-v4 §6.8.2):
//! slab distances are computed as `(b − o) · (1/d)` and every far distance is enlarged by
//! `1 + 2γ₃`, so rounding can never make a box that the ray touches look missed. There is no
//! minimum distance: a surface at any distance past the origin is found.

use super::triangle::{ShearedRay, Tri4, Tri4Ray};
use glam::{Vec3, Vec3A, Vec4};

/// Leaf flag in a child reference. A leaf reference is `LEAF | first << 4 | (count - 1)`: the
/// leaf's triangles are `first .. first + count` in the BVH's triangle order, which is the
/// order of the [`Tri4`] lanes (triangle `i` is lane `i % 4` of block `i / 4`). A leaf may
/// start anywhere in a block and run into the next one, so that blocks are full.
pub(super) const LEAF: u32 = 1 << 31;

/// Most triangles in a BVH: 27 bits of a leaf reference.
pub const MAX_TRIANGLES: usize = 1 << 27;

/// Trees of at least this many bytes (nodes and triangle blocks) prefetch the children a ray
/// will visit (see [`Bvh::prefetch`]); smaller ones, which stay in cache, do not.
const PREFETCH_MIN_BYTES: usize = 8 << 20;

/// `1 + 2γ₃` with `γₙ = nε/(1 − nε)`, `ε = 2⁻²⁴` (pbrt-v4 eq. 6.26 and §6.8.2).
pub(super) const FAR_SCALE: f32 = 1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);

/// Entries of the traversal stack kept on the machine stack; deeper trees use the heap.
pub(crate) const INLINE_STACK: usize = 64;

/// Groups of four children per node (one SIMD box test each).
const GROUPS: usize = 2;

/// Children per node.
pub(crate) const WIDTH: usize = 4 * GROUPS;

/// A node: the boxes of eight children, plane by plane (`b[k]` holds plane `k` = min x, max x,
/// min y, max y, min z, max z of all eight children, lanes 0–3 then 4–7, so that one 8-wide
/// AVX load or two 4-wide SSE loads read it), and their references (a node index, or a
/// `LEAF` reference). Empty slots have inverted boxes (min = +∞, max = −∞), which no ray
/// enters. 224 bytes, aligned to 32.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub struct Node {
    pub(super) b: [[Vec4; GROUPS]; 6],
    pub(super) child: [u32; WIDTH],
}

impl Node {
    const EMPTY: Node = Node {
        b: [
            [Vec4::INFINITY; GROUPS],
            [Vec4::NEG_INFINITY; GROUPS],
            [Vec4::INFINITY; GROUPS],
            [Vec4::NEG_INFINITY; GROUPS],
            [Vec4::INFINITY; GROUPS],
            [Vec4::NEG_INFINITY; GROUPS],
        ],
        child: [LEAF; WIDTH],
    };

    /// Sets the box of child `lane`.
    fn set_box(&mut self, lane: usize, lo: Vec3, hi: Vec3) {
        let (g, l) = (lane / 4, lane % 4);
        for a in 0..3 {
            self.b[2 * a][g][l] = lo[a];
            self.b[2 * a + 1][g][l] = hi[a];
        }
    }

    /// True if child `lane` is used (its box is not the empty one).
    fn used(&self, lane: usize) -> bool {
        self.b[0][lane / 4][lane % 4] <= self.b[1][lane / 4][lane % 4]
    }
}

/// The instruction set the traversal runs on, chosen at run time: the release binary targets
/// baseline x86-64 (SSE2), and AVX, where the CPU has it, tests all eight child boxes of a node
/// in one 8-wide operation instead of two 4-wide ones. Both compute the same IEEE operations
/// on the same numbers in the same order, so they give the same hits bit for bit (tested).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Simd {
    /// Two 4-wide SSE box tests per node (any x86-64, and other architectures through glam).
    Sse,
    /// One 8-wide AVX box test per node.
    Avx,
}

impl Simd {
    /// The best the running CPU supports.
    pub fn detect() -> Simd {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            return Simd::Avx;
        }
        Simd::Sse
    }

    /// Whether the running CPU can execute this instruction set.
    pub fn available(self) -> bool {
        self == Simd::Sse || Simd::detect() == Simd::Avx
    }
}

/// A ray prepared for the box tests of one instruction set.
pub(super) trait BoxTest {
    fn new(o: Vec3A, d: Vec3A) -> Self;
    /// Bitmask of the children whose boxes the ray overlaps within `(tmin, tmax)`, and their
    /// entry distances.
    fn test(&self, n: &Node, tmin: f32, tmax: f32) -> (u32, [f32; WIDTH]);
}

/// The reciprocal direction and near-plane indices both box tests use: a zero component
/// would give 0 · ∞ = NaN for a plane through the origin, so a tiny one of the same sign
/// gives the limit instead; plane `near[a]` of axis `a` is the one the ray enters first.
#[inline(always)]
pub(super) fn box_setup(d: Vec3A) -> (Vec3A, [usize; 3]) {
    let fix = |x: f32| if x.abs() < 1e-30 { 1e-30f32.copysign(x) } else { x };
    let d = Vec3A::new(fix(d.x), fix(d.y), fix(d.z));
    let near = |x: f32| if x >= 0.0 { 0 } else { 1 };
    (d.recip(), [near(d.x), 2 + near(d.y), 4 + near(d.z)])
}

/// A ray prepared for 4-wide box tests: splatted origin and reciprocal direction, and which
/// of each axis's two planes is entered first.
struct BoxRay {
    o: [Vec4; 3],
    inv: [Vec4; 3],
    near: [usize; 3],
}

impl BoxTest for BoxRay {
    #[inline(always)]
    fn new(o: Vec3A, d: Vec3A) -> BoxRay {
        let (inv, near) = box_setup(d);
        BoxRay {
            o: [Vec4::splat(o.x), Vec4::splat(o.y), Vec4::splat(o.z)],
            inv: [Vec4::splat(inv.x), Vec4::splat(inv.y), Vec4::splat(inv.z)],
            near,
        }
    }

    /// Slabs (Kay and Kajiya 1986) with the robust far scale of Ize 2013: per axis
    /// `t = (plane − o) · (1/d)`; entry = max(near planes, tmin), exit = min(far planes, tmax) ·
    /// (1 + 2γ₃); a child is hit when entry ≤ exit. Both groups of four lanes in turn.
    #[inline(always)]
    fn test(&self, n: &Node, tmin: f32, tmax: f32) -> (u32, [f32; WIDTH]) {
        let [nx, ny, nz] = self.near;
        let b = &n.b;
        let mut mask = 0;
        let mut tns = [0.0; WIDTH];
        for (g, tn_g) in tns.chunks_exact_mut(4).enumerate() {
            let tnx = (b[nx][g] - self.o[0]) * self.inv[0];
            let tny = (b[ny][g] - self.o[1]) * self.inv[1];
            let tnz = (b[nz][g] - self.o[2]) * self.inv[2];
            let tfx = (b[nx ^ 1][g] - self.o[0]) * self.inv[0];
            let tfy = (b[ny ^ 1][g] - self.o[1]) * self.inv[1];
            let tfz = (b[nz ^ 1][g] - self.o[2]) * self.inv[2];
            let tn = tnx.max(tny).max(tnz.max(Vec4::splat(tmin)));
            let tf = tfx.min(tfy).min(tfz.min(Vec4::splat(tmax))) * Vec4::splat(FAR_SCALE);
            mask |= tn.cmple(tf).bitmask() << (4 * g);
            tn.write_to_slice(tn_g);
        }
        (mask, tns)
    }
}

/// A ray prepared for 8-wide AVX box tests. Only built inside the `#[target_feature(enable =
/// "avx")]` traversal functions, which run only on CPUs that have AVX.
#[cfg(target_arch = "x86_64")]
struct AvxRay {
    o: [std::arch::x86_64::__m256; 3],
    inv: [std::arch::x86_64::__m256; 3],
    near: [usize; 3],
}

#[cfg(target_arch = "x86_64")]
impl BoxTest for AvxRay {
    #[inline(always)]
    fn new(o: Vec3A, d: Vec3A) -> AvxRay {
        // SAFETY: only reached from the AVX traversal (`Bvh::run_avx`), which runs only when
        // the CPU has AVX (`Simd::Avx` is set only after detecting it).
        unsafe { AvxRay::new_avx(o, d) }
    }

    #[inline(always)]
    fn test(&self, n: &Node, tmin: f32, tmax: f32) -> (u32, [f32; WIDTH]) {
        // SAFETY: as in `new`.
        unsafe { self.test_avx(n, tmin, tmax) }
    }
}

// The intrinsics live in `#[target_feature(enable = "avx")]` functions of their own, so that
// they inline into them and these inline into the AVX traversal (a function compiled without
// AVX could not inline them and would call each one).
#[cfg(target_arch = "x86_64")]
impl AvxRay {
    /// Safety: the CPU must have AVX.
    #[target_feature(enable = "avx")]
    #[inline]
    unsafe fn new_avx(o: Vec3A, d: Vec3A) -> AvxRay {
        use std::arch::x86_64::_mm256_set1_ps;
        let (inv, near) = box_setup(d);
        AvxRay {
            o: [_mm256_set1_ps(o.x), _mm256_set1_ps(o.y), _mm256_set1_ps(o.z)],
            inv: [_mm256_set1_ps(inv.x), _mm256_set1_ps(inv.y), _mm256_set1_ps(inv.z)],
            near,
        }
    }

    /// The same slab test as [`BoxRay::test`], operation for operation (the same operand order
    /// for max, min and the comparison, so NaNs resolve alike), on all eight lanes at once.
    /// Safety: the CPU must have AVX.
    #[target_feature(enable = "avx")]
    #[inline]
    unsafe fn test_avx(&self, n: &Node, tmin: f32, tmax: f32) -> (u32, [f32; WIDTH]) {
        use std::arch::x86_64::*;
        let [nx, ny, nz] = self.near;
        // A node is 32-byte aligned and each plane `b[k]` is 32 contiguous bytes at a
        // multiple of 32 within it, so the aligned loads are in bounds and aligned; the store
        // writes the 32 bytes of `[f32; 8]`.
        let plane = |k: usize| _mm256_load_ps(n.b[k].as_ptr() as *const f32);
        let slab = |k: usize, a: usize| _mm256_mul_ps(_mm256_sub_ps(plane(k), self.o[a]), self.inv[a]);
        let (tnx, tny, tnz) = (slab(nx, 0), slab(ny, 1), slab(nz, 2));
        let (tfx, tfy, tfz) = (slab(nx ^ 1, 0), slab(ny ^ 1, 1), slab(nz ^ 1, 2));
        let tn = _mm256_max_ps(_mm256_max_ps(tnx, tny), _mm256_max_ps(tnz, _mm256_set1_ps(tmin)));
        let tf = _mm256_mul_ps(
            _mm256_min_ps(_mm256_min_ps(tfx, tfy), _mm256_min_ps(tfz, _mm256_set1_ps(tmax))),
            _mm256_set1_ps(FAR_SCALE),
        );
        let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OS>(tn, tf)) as u32;
        let mut tns = [0.0; WIDTH];
        _mm256_storeu_ps(tns.as_mut_ptr(), tn);
        (mask, tns)
    }
}

/// The triangles `first .. end` of leaf reference `leaf`.
#[inline(always)]
fn leaf_range(leaf: u32) -> (u32, u32) {
    let first = (leaf & !LEAF) >> 4;
    (first, first + (leaf & 15) + 1)
}

/// The indices of the set bits of `mask`, lowest first.
#[inline(always)]
pub(super) fn lanes(mut mask: u32) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (mask != 0).then(|| {
            let i = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            i
        })
    })
}

/// The BVH: nodes, triangle blocks (in the BVH's triangle order) and the root reference.
pub struct Bvh {
    pub(super) nodes: Vec<Node>,
    pub(super) blocks: Vec<Tri4>,
    pub(super) root: u32,
    pub(super) depth: usize,
    /// The box test's instruction set: [`Simd::detect`] at build.
    simd: Simd,
    /// Whether traversal prefetches children: trees of [`PREFETCH_MIN_BYTES`] or more.
    prefetch: bool,
}

impl Bvh {
    /// Nodes, triangle blocks and node levels.
    pub fn shape(&self) -> (usize, usize, usize) {
        (self.nodes.len(), self.blocks.len(), self.depth)
    }

    /// Leaves, and how many of them run from one block into the next (a leaf reference in
    /// every node lane that is not empty, plus the root when it is a leaf).
    pub fn leaves(&self) -> (usize, usize) {
        let refs = self.nodes.iter().flat_map(|n| (0..WIDTH).filter(|&l| n.used(l)).map(|l| n.child[l]));
        let leaves: Vec<u32> = refs.chain(std::iter::once(self.root)).filter(|r| r & LEAF != 0).collect();
        let spanning = leaves.iter().filter(|&&r| self.leaf_blocks(r).count() > 1).count();
        (leaves.len(), spanning)
    }

    /// Whether traversal prefetches the children a ray will visit: trees of 8 MB or more
    /// (nodes and triangle blocks), which do not fit in the cache.
    pub fn prefetches(&self) -> bool {
        self.prefetch
    }

    /// The box test's instruction set.
    pub fn simd(&self) -> Simd {
        self.simd
    }

    /// Chooses the box test's instruction set (for tests and benchmarks; the build picks the
    /// best). Returns false, changing nothing, if the CPU lacks it.
    pub fn set_simd(&mut self, simd: Simd) -> bool {
        let ok = simd.available();
        if ok {
            self.simd = simd;
        }
        ok
    }

    /// Bytes held by nodes and triangle blocks.
    pub fn memory_bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<Node>() + self.blocks.len() * std::mem::size_of::<Tri4>()
    }

    /// Closest accepted hit in `(tmin, tmax)`: `(t, triangle, V/det, W/det)`. A `coherent` ray
    /// is one of a batch whose neighbours just visited the same nodes (camera rays through
    /// neighbouring pixels): it finds them in cache, so it never prefetches (Embree's
    /// `RTC_RAY_QUERY_FLAG_COHERENT` is the same kind of hint). The hit is the same either way,
    /// bit for bit.
    #[inline]
    pub fn closest(
        &self,
        (o, d): (Vec3A, Vec3A),
        (tmin, tmax): (f32, f32),
        coherent: bool,
        accept: &impl Fn(u32, f32, f32) -> bool,
    ) -> Option<(f32, u32, f32, f32)> {
        self.dispatch(ClosestQuery { ray: (o, d, tmin, tmax), accept, prefetch: self.prefetch && !coherent })
    }

    /// True if an accepted hit lies in `(tmin, tmax)`.
    #[inline]
    pub fn occluded(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32, accept: &impl Fn(u32, f32, f32) -> bool) -> bool {
        self.dispatch(OccludedQuery { ray: (o, d, tmin, tmax), accept })
    }

    /// Runs `q` with the box test of [`Self::simd`].
    #[inline(always)]
    pub(super) fn dispatch<Q: Query>(&self, q: Q) -> Q::Out {
        #[cfg(target_arch = "x86_64")]
        if self.simd == Simd::Avx {
            // SAFETY: `simd` is `Avx` only where the CPU has AVX (`Simd::detect`, `set_simd`).
            return unsafe { self.run_avx(q) };
        }
        q.run::<BoxRay>(self)
    }

    /// `q` compiled for AVX. Safety: the CPU must have AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn run_avx<Q: Query>(&self, q: Q) -> Q::Out {
        q.run::<AvxRay>(self)
    }

    /// Entries a traversal stack needs for this tree: each node level leaves at most
    /// `WIDTH - 1` entries, and the closest-hit sort briefly holds one more.
    #[inline(always)]
    pub(super) fn stack_need(&self) -> usize {
        self.depth * (WIDTH - 1) + 1
    }

    /// A traversal stack deep enough for this tree: `small`, on the call stack, when the tree
    /// is shallow enough (always, in practice), else `big` grown to the depth. (Not a closure
    /// taking the stack: a closure would not inline into the AVX traversal.)
    #[inline(always)]
    pub(super) fn stack<'a, T: Copy + Default>(
        &self,
        small: &'a mut [T; INLINE_STACK],
        big: &'a mut Vec<T>,
    ) -> &'a mut [T] {
        let need = self.stack_need();
        if need <= INLINE_STACK {
            small
        } else {
            big.resize(need, T::default());
            big
        }
    }

    /// The blocks that leaf reference `leaf` covers: for each, the index of its lane 0's
    /// triangle, the block, and the mask of the lanes that belong to the leaf.
    #[inline(always)]
    pub(super) fn leaf_blocks(&self, leaf: u32) -> impl Iterator<Item = (u32, &Tri4, u32)> {
        let (first, end) = leaf_range(leaf);
        (first / 4..end.div_ceil(4)).map(move |b| {
            let base = 4 * b;
            let (lo, hi) = (first.max(base) - base, end.min(base + 4) - base);
            (base, &self.blocks[b as usize], (1 << hi) - (1 << lo))
        })
    }

    /// Starts loading the children in `mask` into the cache, so that the memory latency of
    /// the ones visited later overlaps with the work on the first. Only for trees of
    /// [`PREFETCH_MIN_BYTES`] or more: out of cache this pays (1.3 M-triangle icosphere, random
    /// rays 1.17 → 0.90 s), while in cache the prefetches only take issue slots and line-fill
    /// buffers from the renderer's own misses (Lambert-sphere render 8–9% slower, demo 14%),
    /// and so they do for coherent rays in any tree (icosphere primary rays 0.34 → 0.39 s with
    /// them; the `coherent` rays of [`Self::closest`]).
    #[inline(always)]
    fn prefetch(&self, node: &Node, mask: u32) {
        for i in lanes(mask) {
            self.prefetch_ref(node.child[i]);
        }
    }

    /// Starts loading node or leaf reference `c` (a child of a node) into the cache.
    #[inline(always)]
    pub(super) fn prefetch_ref(&self, c: u32) {
        // Every cache line of the child: a node, or a leaf's blocks (144 B each). Addresses at
        // most 64 bytes apart from the first byte to the last touch every line.
        if c & LEAF == 0 {
            // A node's 224 bytes (four lines, unrolled).
            let p = self.nodes.as_ptr().wrapping_add(c as usize) as *const u8;
            for off in [0, 64, 128, std::mem::size_of::<Node>() - 1] {
                crate::mem::prefetch(p.wrapping_add(off));
            }
        } else {
            let (first, end) = leaf_range(c);
            let blocks = end.div_ceil(4) - first / 4;
            let p = self.blocks.as_ptr().wrapping_add((first / 4) as usize) as *const u8;
            let last = 144 * blocks as usize - 1;
            let mut off = 0;
            while off < last {
                crate::mem::prefetch(p.wrapping_add(off));
                off += 64;
            }
            crate::mem::prefetch(p.wrapping_add(last));
        }
    }
}

/// A traversal request, run by [`Bvh::dispatch`] with the box test of one instruction set.
pub(super) trait Query {
    type Out;
    fn run<R: BoxTest>(self, bvh: &Bvh) -> Self::Out;
}

/// A traversal in progress, advanced one node or leaf at a time, so that a stream can
/// interleave several ([`super::stream`]).
pub(super) trait Traversal {
    /// The answer.
    type Out;
    /// Starts over from the root with `ray`.
    fn restart(&mut self, bvh: &Bvh, ray: RawRay);
    /// Visits the current node or leaf and moves to the next; false once the answer is known.
    fn step(&mut self, bvh: &Bvh, accept: &impl Fn(u32, f32, f32) -> bool) -> bool;
    /// The node or leaf reference the next step visits.
    fn current(&self) -> u32;
    /// The answer, once [`Self::step`] has returned false.
    fn answer(&self) -> Self::Out;
}

/// A ray `(o, d, tmin, tmax)`.
pub(super) type RawRay = (Vec3A, Vec3A, f32, f32);

/// A closest hit as the traversal reports it: `(t, triangle, V/det, W/det)`.
pub(super) type RawHit = (f32, u32, f32, f32);

struct ClosestQuery<'f, F> {
    ray: RawRay,
    accept: &'f F,
    /// Whether to prefetch the children a ray will visit ([`Bvh::prefetch`]).
    prefetch: bool,
}

impl<F: Fn(u32, f32, f32) -> bool> Query for ClosestQuery<'_, F> {
    type Out = Option<RawHit>;
    #[inline(always)]
    fn run<R: BoxTest>(self, bvh: &Bvh) -> Self::Out {
        let (mut small, mut big) = ([Default::default(); INLINE_STACK], Vec::new());
        let mut t = Closest::<R>::new(bvh, bvh.stack(&mut small, &mut big), self.ray, self.prefetch);
        while t.step(bvh, self.accept) {}
        t.best
    }
}

struct OccludedQuery<'f, F> {
    ray: RawRay,
    accept: &'f F,
}

impl<F: Fn(u32, f32, f32) -> bool> Query for OccludedQuery<'_, F> {
    type Out = bool;
    #[inline(always)]
    fn run<R: BoxTest>(self, bvh: &Bvh) -> bool {
        let (mut small, mut big) = ([0; INLINE_STACK], Vec::new());
        let mut t = Occluded::<R>::new(bvh, bvh.stack(&mut small, &mut big), self.ray, bvh.prefetch);
        while t.step(bvh, self.accept) {}
        t.hit
    }
}

/// A closest-hit traversal in progress: ordered (nearest child first), with pending children
/// on a stack of (reference, entry distance) and popped ones culled by the best distance.
pub(super) struct Closest<'s, R> {
    br: R,
    tr: Tri4Ray,
    tmin: f32,
    tmax: f32,
    best: Option<RawHit>,
    stack: &'s mut [(u32, f32)],
    sp: usize,
    cur: u32,
    prefetch: bool,
}

impl<'s, R: BoxTest> Closest<'s, R> {
    /// A traversal of `ray` from the root, on `stack` (at least [`Bvh::stack`]'s size);
    /// `prefetch`: whether to prefetch the children it will visit ([`Bvh::prefetch`]).
    #[inline(always)]
    pub(super) fn new(bvh: &Bvh, stack: &'s mut [(u32, f32)], (o, d, tmin, tmax): RawRay, prefetch: bool) -> Self {
        let (br, tr) = (R::new(o, d), Tri4Ray::new(&ShearedRay::new(o, d)));
        Closest { br, tr, tmin, tmax, best: None, stack, sp: 0, cur: bvh.root, prefetch }
    }
}

impl<R: BoxTest> Traversal for Closest<'_, R> {
    type Out = Option<RawHit>;

    #[inline(always)]
    fn restart(&mut self, bvh: &Bvh, ray: RawRay) {
        let stack = std::mem::take(&mut self.stack);
        *self = Closest::new(bvh, stack, ray, self.prefetch);
    }

    #[inline(always)]
    fn current(&self) -> u32 {
        self.cur
    }

    #[inline(always)]
    fn answer(&self) -> Self::Out {
        self.best
    }

    /// Ordered: at a node, the nearest child entered is visited next and the others are
    /// pushed, farthest first; popped ones are skipped when they start beyond the best hit.
    #[inline(always)]
    fn step(&mut self, bvh: &Bvh, accept: &impl Fn(u32, f32, f32) -> bool) -> bool {
        let cur = self.cur;
        if cur & LEAF == 0 {
            let node = &bvh.nodes[cur as usize];
            let (mask, tn) = self.br.test(node, self.tmin, self.tmax);
            if mask != 0 {
                if mask & (mask - 1) == 0 {
                    self.cur = node.child[mask.trailing_zeros() as usize];
                    return true;
                }
                if self.prefetch {
                    bvh.prefetch(node, mask);
                }
                // Two or more children: visit the nearest next, push the others farthest
                // first so they pop nearest first.
                let sp = self.sp;
                let rest = mask & (mask - 1);
                if rest & (rest - 1) == 0 {
                    // Exactly two, the commonest case: what the sort below does with them
                    // (on equal distances the second lane goes first).
                    let (a, b) = (mask.trailing_zeros() as usize, rest.trailing_zeros() as usize);
                    let (near, far) = if tn[a] < tn[b] { (a, b) } else { (b, a) };
                    self.stack[sp] = (node.child[far], tn[far]);
                    self.sp = sp + 1;
                    self.cur = node.child[near];
                    return true;
                }
                // More: insertion-sorted in place on top of the stack, the nearest last; it is
                // then taken off again as the next node.
                let mut top = sp;
                for i in lanes(mask) {
                    let item = (node.child[i], tn[i]);
                    let mut j = top;
                    while j > sp && self.stack[j - 1].1 < item.1 {
                        self.stack[j] = self.stack[j - 1];
                        j -= 1;
                    }
                    self.stack[j] = item;
                    top += 1;
                }
                self.sp = top - 1;
                self.cur = self.stack[top - 1].0;
                return true;
            }
        } else {
            for (base, block, own) in bvh.leaf_blocks(cur) {
                let (mask, t, u, v) = block.intersect(&self.tr, self.tmin, self.tmax);
                for lane in lanes(mask & own) {
                    let id = base + lane as u32;
                    if t[lane] < self.tmax && accept(id, u[lane], v[lane]) {
                        self.tmax = t[lane];
                        self.best = Some((t[lane], id, u[lane], v[lane]));
                    }
                }
            }
        }
        // Pop the nearest pending child that can still hold a closer hit.
        while self.sp > 0 {
            self.sp -= 1;
            let (c, t) = self.stack[self.sp];
            if t <= self.tmax * FAR_SCALE {
                self.cur = c;
                return true;
            }
        }
        false
    }
}

/// An occlusion traversal in progress: any accepted hit ends it, so children go on the stack
/// in lane order, unsorted.
pub(super) struct Occluded<'s, R> {
    br: R,
    tr: Tri4Ray,
    tmin: f32,
    tmax: f32,
    hit: bool,
    stack: &'s mut [u32],
    sp: usize,
    cur: u32,
    prefetch: bool,
}

impl<'s, R: BoxTest> Occluded<'s, R> {
    /// A traversal of `ray` from the root, on `stack` (at least [`Bvh::stack`]'s size);
    /// `prefetch`: whether to prefetch the children it will visit ([`Bvh::prefetch`]).
    #[inline(always)]
    pub(super) fn new(bvh: &Bvh, stack: &'s mut [u32], (o, d, tmin, tmax): RawRay, prefetch: bool) -> Self {
        Occluded {
            br: R::new(o, d),
            tr: Tri4Ray::new(&ShearedRay::new(o, d)),
            tmin,
            tmax,
            hit: false,
            stack,
            sp: 0,
            cur: bvh.root,
            prefetch,
        }
    }
}

impl<R: BoxTest> Traversal for Occluded<'_, R> {
    type Out = bool;

    #[inline(always)]
    fn restart(&mut self, bvh: &Bvh, ray: RawRay) {
        let stack = std::mem::take(&mut self.stack);
        *self = Occluded::new(bvh, stack, ray, self.prefetch);
    }

    #[inline(always)]
    fn current(&self) -> u32 {
        self.cur
    }

    #[inline(always)]
    fn answer(&self) -> bool {
        self.hit
    }

    /// Unordered; any accepted hit ends it.
    #[inline(always)]
    fn step(&mut self, bvh: &Bvh, accept: &impl Fn(u32, f32, f32) -> bool) -> bool {
        let cur = self.cur;
        if cur & LEAF == 0 {
            let node = &bvh.nodes[cur as usize];
            let (mask, _) = self.br.test(node, self.tmin, self.tmax);
            if mask != 0 {
                if self.prefetch && mask & (mask - 1) != 0 {
                    bvh.prefetch(node, mask);
                }
                for i in lanes(mask & (mask - 1)) {
                    self.stack[self.sp] = node.child[i];
                    self.sp += 1;
                }
                self.cur = node.child[mask.trailing_zeros() as usize];
                return true;
            }
        } else {
            for (base, block, own) in bvh.leaf_blocks(cur) {
                let (mask, _, u, v) = block.intersect(&self.tr, self.tmin, self.tmax);
                for lane in lanes(mask & own) {
                    if accept(base + lane as u32, u[lane], v[lane]) {
                        self.hit = true;
                        return false;
                    }
                }
            }
        }
        if self.sp == 0 {
            return false;
        }
        self.sp -= 1;
        self.cur = self.stack[self.sp];
        true
    }
}

mod build;
