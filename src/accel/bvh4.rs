//! A 4-wide BVH with float child boxes in SIMD lanes and leaves of [`Tri4`] blocks, and its
//! traversal: ordered, stack-based, one ray, four boxes or four triangles per SIMD test (the
//! layout of Embree's BVH4 with triangle4 leaves; Wald et al. 2014, "Embree: A Kernel
//! Framework for Efficient CPU Ray Tracing", §4).
//!
//! The topology comes from obvhs: a PLOC binary BVH (Meister and Bittner 2018) refined by
//! reinsertion (Meister and Bittner 2017), which is then collapsed to four children per node
//! here, expanding the child of largest surface area first.
//!
//! The box test is robust (Ize 2013, "Robust BVH Ray Traversal", JCGT 2(2); pbrt-v4 §6.8.2):
//! slab distances are computed as `(b − o) · (1/d)` and every far distance is enlarged by
//! `1 + 2γ₃`, so rounding can never make a box that the ray touches look missed. There is no
//! minimum distance: a surface at any distance past the origin is found.

use super::triangle::{ShearedRay, Tri4};
use glam::{Vec3, Vec3A, Vec4};
use obvhs::bvh2::Bvh2;

/// Leaf flag in a child reference; the rest is the index of its first [`Tri4`] block.
const LEAF: u32 = 1 << 31;

/// Triangles per leaf, at most: one SIMD block.
const LEAF_SIZE: u32 = 4;

/// `1 + 2γ₃` with `γₙ = nε/(1 − nε)`, `ε = 2⁻²⁴` (pbrt-v4 eq. 6.26 and §6.8.2).
const FAR_SCALE: f32 = 1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);

/// Entries of the traversal stack kept on the machine stack; deeper trees use the heap.
pub(crate) const INLINE_STACK: usize = 48;

/// A node: the boxes of four children, one per lane (`b[0..6]` = min x, max x, min y, max y,
/// min z, max z), and their references (node index, or [`LEAF`] | block index). Empty slots
/// have inverted boxes (min = +∞, max = −∞), which no ray enters. 112 bytes, aligned to 128
/// so a node is always two whole cache lines.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub struct Node4 {
    b: [Vec4; 6],
    child: [u32; 4],
}

impl Node4 {
    const EMPTY: Node4 = Node4 {
        b: [Vec4::INFINITY, Vec4::NEG_INFINITY, Vec4::INFINITY, Vec4::NEG_INFINITY, Vec4::INFINITY, Vec4::NEG_INFINITY],
        child: [LEAF; 4],
    };
}

/// A ray prepared for box tests: splatted origin and reciprocal direction, and which of each
/// axis's two planes is entered first.
struct BoxRay {
    o: [Vec4; 3],
    inv: [Vec4; 3],
    near: [usize; 3],
}

impl BoxRay {
    #[inline(always)]
    fn new(o: Vec3A, d: Vec3A) -> BoxRay {
        // A zero component would give 0 · ∞ = NaN for a plane through the origin; a tiny one
        // of the same sign gives the limit instead.
        let fix = |x: f32| if x.abs() < 1e-30 { 1e-30f32.copysign(x) } else { x };
        let d = Vec3A::new(fix(d.x), fix(d.y), fix(d.z));
        let inv = d.recip();
        let near = |x: f32| if x >= 0.0 { 0 } else { 1 };
        BoxRay {
            o: [Vec4::splat(o.x), Vec4::splat(o.y), Vec4::splat(o.z)],
            inv: [Vec4::splat(inv.x), Vec4::splat(inv.y), Vec4::splat(inv.z)],
            near: [near(d.x), 2 + near(d.y), 4 + near(d.z)],
        }
    }

    /// Bitmask of the children whose boxes the ray overlaps within `(tmin, tmax)`, and their
    /// entry distances.
    #[inline(always)]
    fn test(&self, n: &Node4, tmin: f32, tmax: f32) -> (u32, Vec4) {
        let [nx, ny, nz] = self.near;
        let tnx = (n.b[nx] - self.o[0]) * self.inv[0];
        let tny = (n.b[ny] - self.o[1]) * self.inv[1];
        let tnz = (n.b[nz] - self.o[2]) * self.inv[2];
        let tfx = (n.b[nx ^ 1] - self.o[0]) * self.inv[0];
        let tfy = (n.b[ny ^ 1] - self.o[1]) * self.inv[1];
        let tfz = (n.b[nz ^ 1] - self.o[2]) * self.inv[2];
        let tn = tnx.max(tny).max(tnz.max(Vec4::splat(tmin)));
        let tf = tfx.min(tfy).min(tfz.min(Vec4::splat(tmax))) * Vec4::splat(FAR_SCALE);
        (tn.cmple(tf).bitmask(), tn)
    }
}

/// The indices of the set bits of `mask`, lowest first.
#[inline(always)]
fn lanes(mut mask: u32) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (mask != 0).then(|| {
            let i = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            i
        })
    })
}

/// The BVH: nodes, triangle blocks and the root reference.
pub struct Bvh4 {
    nodes: Vec<Node4>,
    blocks: Vec<Tri4>,
    root: u32,
    depth: usize,
}

/// Surface area (up to a factor 2) of a box.
fn half_area(min: Vec3, max: Vec3) -> f32 {
    let e = (max - min).max(Vec3::ZERO);
    e.x * e.y + e.y * e.z + e.z * e.x
}

impl Bvh4 {
    /// Builds over `tris` (one `[v0, v1, v2]` per triangle; none may be empty).
    pub fn build(tris: &[[Vec3; 3]]) -> Bvh4 {
        let boxes: Vec<obvhs::aabb::Aabb> = tris
            .iter()
            .map(|p| {
                let lo = p[0].min(p[1]).min(p[2]);
                let hi = p[0].max(p[1]).max(p[2]);
                obvhs::aabb::Aabb::new(lo.into(), hi.into())
            })
            .collect();
        let params = obvhs::BvhBuildParams::medium_build();
        let mut bvh2 = obvhs::ploc::PlocBuilder::with_capacity(boxes.len()).build(
            params.ploc_search_distance,
            &boxes,
            (0..boxes.len() as u32).collect(),
            params.sort_precision,
            params.search_depth_threshold,
        );
        obvhs::bvh2::reinsertion::ReinsertionOptimizer::default().run(&mut bvh2, params.reinsertion_batch_ratio, None);
        Collapse::new(&bvh2, tris).run()
    }

    /// Nodes, triangle blocks and node levels.
    pub fn shape(&self) -> (usize, usize, usize) {
        (self.nodes.len(), self.blocks.len(), self.depth)
    }

    /// Bytes held by nodes and triangle blocks.
    pub fn memory_bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<Node4>() + self.blocks.len() * std::mem::size_of::<Tri4>()
    }

    /// Closest accepted hit in `(tmin, tmax)`: `(t, triangle, V/det, W/det)`.
    #[inline]
    pub fn closest(
        &self,
        o: Vec3A,
        d: Vec3A,
        tmin: f32,
        tmax: f32,
        accept: &impl Fn(u32, f32, f32) -> bool,
    ) -> Option<(f32, u32, f32, f32)> {
        if self.depth * 3 <= INLINE_STACK {
            let mut stack = [(0u32, 0f32); INLINE_STACK];
            self.closest_with(&mut stack, o, d, tmin, tmax, accept)
        } else {
            let mut stack = vec![(0u32, 0f32); self.depth * 3];
            self.closest_with(&mut stack, o, d, tmin, tmax, accept)
        }
    }

    #[inline(always)]
    fn closest_with(
        &self,
        stack: &mut [(u32, f32)],
        o: Vec3A,
        d: Vec3A,
        tmin: f32,
        mut tmax: f32,
        accept: &impl Fn(u32, f32, f32) -> bool,
    ) -> Option<(f32, u32, f32, f32)> {
        let br = BoxRay::new(o, d);
        let sr = ShearedRay::new(o, d);
        let mut best = None;
        let mut sp = 0usize;
        let mut cur = self.root;
        loop {
            if cur & LEAF == 0 {
                let node = &self.nodes[cur as usize];
                let (mask, tn) = br.test(node, tmin, tmax);
                if mask != 0 {
                    if mask & (mask - 1) == 0 {
                        cur = node.child[mask.trailing_zeros() as usize];
                        continue;
                    }
                    self.prefetch(node, mask);
                    // Two to four children: visit the nearest next, push the others farthest
                    // first so they pop nearest first.
                    let mut items = [(0u32, 0f32); 4];
                    let mut n = 0;
                    for i in lanes(mask) {
                        let item = (node.child[i], tn[i]);
                        let mut j = n;
                        while j > 0 && items[j - 1].1 < item.1 {
                            items[j] = items[j - 1];
                            j -= 1;
                        }
                        items[j] = item;
                        n += 1;
                    }
                    stack[sp..sp + n - 1].copy_from_slice(&items[..n - 1]);
                    sp += n - 1;
                    cur = items[n - 1].0;
                    continue;
                }
            } else {
                for block in self.leaf_blocks(cur) {
                    let (mask, t, u, v) = block.intersect(&sr, tmin, tmax);
                    for lane in lanes(mask) {
                        if t[lane] < tmax && accept(block.id(lane), u[lane], v[lane]) {
                            tmax = t[lane];
                            best = Some((t[lane], block.id(lane), u[lane], v[lane]));
                        }
                    }
                }
            }
            // Pop the nearest pending child that can still hold a closer hit.
            loop {
                if sp == 0 {
                    return best;
                }
                sp -= 1;
                let (c, t) = stack[sp];
                if t <= tmax * FAR_SCALE {
                    cur = c;
                    break;
                }
            }
        }
    }

    /// The blocks of leaf reference `leaf`: consecutive, up to the first without the
    /// [`Tri4::more`] mark.
    #[inline(always)]
    fn leaf_blocks(&self, leaf: u32) -> impl Iterator<Item = &Tri4> {
        let mut go = true;
        self.blocks[(leaf & !LEAF) as usize..].iter().take_while(move |b| std::mem::replace(&mut go, b.more()))
    }

    /// Starts loading the children in `mask` into the cache, so that the memory latency of
    /// the ones visited later overlaps with the work on the first.
    #[inline(always)]
    fn prefetch(&self, node: &Node4, mask: u32) {
        for i in lanes(mask) {
            let c = node.child[i];
            // A node is two cache lines; a triangle block (160 B) touches up to three.
            let (p, lines) = if c & LEAF == 0 {
                (self.nodes.as_ptr().wrapping_add(c as usize) as *const u8, 2)
            } else {
                (self.blocks.as_ptr().wrapping_add((c & !LEAF) as usize) as *const u8, 3)
            };
            for l in 0..lines {
                crate::mem::prefetch(p.wrapping_add(64 * l));
            }
        }
    }

    /// True if an accepted hit lies in `(tmin, tmax)`.
    #[inline]
    pub fn occluded(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32, accept: &impl Fn(u32, f32, f32) -> bool) -> bool {
        if self.depth * 3 <= INLINE_STACK {
            let mut stack = [0u32; INLINE_STACK];
            self.occluded_with(&mut stack, o, d, tmin, tmax, accept)
        } else {
            let mut stack = vec![0u32; self.depth * 3];
            self.occluded_with(&mut stack, o, d, tmin, tmax, accept)
        }
    }

    #[inline(always)]
    fn occluded_with(
        &self,
        stack: &mut [u32],
        o: Vec3A,
        d: Vec3A,
        tmin: f32,
        tmax: f32,
        accept: &impl Fn(u32, f32, f32) -> bool,
    ) -> bool {
        let br = BoxRay::new(o, d);
        let sr = ShearedRay::new(o, d);
        let mut sp = 0usize;
        let mut cur = self.root;
        loop {
            if cur & LEAF == 0 {
                let node = &self.nodes[cur as usize];
                let (mask, _) = br.test(node, tmin, tmax);
                if mask != 0 {
                    if mask & (mask - 1) != 0 {
                        self.prefetch(node, mask);
                    }
                    let first = mask.trailing_zeros() as usize;
                    for i in lanes(mask & (mask - 1)) {
                        stack[sp] = node.child[i];
                        sp += 1;
                    }
                    cur = node.child[first];
                    continue;
                }
            } else {
                for block in self.leaf_blocks(cur) {
                    let (mask, _, u, v) = block.intersect(&sr, tmin, tmax);
                    for lane in lanes(mask) {
                        if accept(block.id(lane), u[lane], v[lane]) {
                            return true;
                        }
                    }
                }
            }
            if sp == 0 {
                return false;
            }
            sp -= 1;
            cur = stack[sp];
        }
    }
}

/// The collapse of a binary BVH into [`Bvh4`].
struct Collapse<'a> {
    bvh2: &'a Bvh2,
    tris: &'a [[Vec3; 3]],
    /// Triangles under each binary node.
    count: Vec<u32>,
    out: Bvh4,
}

impl<'a> Collapse<'a> {
    fn new(bvh2: &'a Bvh2, tris: &'a [[Vec3; 3]]) -> Collapse<'a> {
        // Triangle counts, children before parents (an explicit post-order walk: a binary BVH
        // can be deep).
        let n = bvh2.nodes.len();
        let mut count = vec![0u32; n];
        let mut walk = vec![(0usize, false)];
        while let Some((i, done)) = walk.pop() {
            let node = &bvh2.nodes[i];
            if node.prim_count > 0 {
                count[i] = node.prim_count;
            } else if done {
                let c = node.first_index as usize;
                count[i] = count[c] + count[c + 1];
            } else {
                let c = node.first_index as usize;
                walk.extend([(i, true), (c, false), (c + 1, false)]);
            }
        }
        Collapse { bvh2, tris, count, out: Bvh4 { nodes: Vec::new(), blocks: Vec::new(), root: 0, depth: 0 } }
    }

    fn is_leaf(&self, i: usize) -> bool {
        self.bvh2.nodes[i].prim_count > 0
    }

    /// The triangles under binary node `i`, as one leaf of consecutive blocks; returns its
    /// reference and exact box.
    fn leaf(&mut self, i: usize) -> (u32, Vec3, Vec3) {
        let mut ids = Vec::with_capacity(self.count[i] as usize);
        let mut walk = vec![i];
        while let Some(j) = walk.pop() {
            let node = &self.bvh2.nodes[j];
            if node.prim_count > 0 {
                let f = node.first_index as usize;
                ids.extend_from_slice(&self.bvh2.primitive_indices[f..f + node.prim_count as usize]);
            } else {
                walk.extend([node.first_index as usize, node.first_index as usize + 1]);
            }
        }
        let first = self.out.blocks.len() as u32;
        let (mut lo, mut hi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
        let chunks = ids.len().div_ceil(LEAF_SIZE as usize);
        for (k, chunk) in ids.chunks(LEAF_SIZE as usize).enumerate() {
            let lanes: Vec<(u32, [Vec3; 3])> = chunk.iter().map(|&t| (t, self.tris[t as usize])).collect();
            for (_, p) in &lanes {
                lo = lo.min(p[0]).min(p[1]).min(p[2]);
                hi = hi.max(p[0]).max(p[1]).max(p[2]);
            }
            self.out.blocks.push(Tri4::new(&lanes, k + 1 < chunks));
        }
        (LEAF | first, lo, hi)
    }

    fn run(mut self) -> Bvh4 {
        if self.count[0] <= LEAF_SIZE || self.is_leaf(0) {
            let (r, _, _) = self.leaf(0);
            self.out.root = r;
            return self.out;
        }
        self.out.nodes.push(Node4::EMPTY);
        let mut work = vec![(0usize, 0usize, 1usize)];
        while let Some((i, slot, depth)) = work.pop() {
            self.out.depth = self.out.depth.max(depth);
            let c = self.bvh2.nodes[i].first_index as usize;
            let mut kids = vec![c, c + 1];
            // Open the largest child that is too big for a leaf until there are four.
            while kids.len() < 4 {
                let open = kids
                    .iter()
                    .enumerate()
                    .filter(|(_, &k)| !self.is_leaf(k) && self.count[k] > LEAF_SIZE)
                    .max_by(|a, b| {
                        let area = |k: usize| {
                            let n = &self.bvh2.nodes[k];
                            half_area(n.aabb.min.into(), n.aabb.max.into())
                        };
                        area(*a.1).total_cmp(&area(*b.1))
                    })
                    .map(|(j, _)| j);
                let Some(j) = open else { break };
                let k = kids.swap_remove(j);
                let f = self.bvh2.nodes[k].first_index as usize;
                kids.extend([f, f + 1]);
            }
            let mut node = Node4::EMPTY;
            for (lane, &k) in kids.iter().enumerate() {
                let (r, lo, hi) = if self.count[k] <= LEAF_SIZE || self.is_leaf(k) {
                    self.leaf(k)
                } else {
                    let j = self.out.nodes.len();
                    self.out.nodes.push(Node4::EMPTY);
                    work.push((k, j, depth + 1));
                    let n = &self.bvh2.nodes[k];
                    (j as u32, n.aabb.min.into(), n.aabb.max.into())
                };
                node.child[lane] = r;
                for a in 0..3 {
                    node.b[2 * a][lane] = lo[a];
                    node.b[2 * a + 1][lane] = hi[a];
                }
            }
            self.out.nodes[slot] = node;
        }
        self.out
    }
}
