//! Building the BVH: obvhs's PLOC builder and reinsertion optimiser make a binary tree, which
//! is collapsed here into 8-wide nodes whose leaves are ranges of full 4-wide triangle
//! blocks, with the triangles renumbered in leaf order.

use super::*;
use obvhs::bvh2::Bvh2;

/// Triangles per leaf made from the binary BVH, at most: two blocks' worth. Against four, this
/// takes 15% less memory (45 against 54 B per triangle) at the same speed (raybench and
/// renders, alternating runs; `BENCHMARKS.md`).
const LEAF_SIZE: u32 = 8;
/// Triangles per leaf reference, at most (4 bits of count). Binary-BVH leaves holding more are
/// split under extra nodes.
const LEAF_MAX: usize = 16;
/// Leaves considered at a time when laying triangles out in blocks (see `Collapse::place`).
const PLACE_WINDOW: usize = 8;

/// Surface area (up to a factor 2) of a box.
fn half_area(min: Vec3, max: Vec3) -> f32 {
    let e = (max - min).max(Vec3::ZERO);
    e.x * e.y + e.y * e.z + e.z * e.x
}

impl Bvh {
    /// Builds over `tris` (one `[v0, v1, v2]` per triangle; at least one, at most
    /// [`MAX_TRIANGLES`]). Returns the BVH and its triangle order: hits name triangle `i`, which
    /// is `tris[order[i]]`.
    pub fn build(tris: &[[Vec3; 3]]) -> (Bvh, Vec<u32>) {
        assert!(!tris.is_empty() && tris.len() <= MAX_TRIANGLES, "{} triangles", tris.len());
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
        let (mut bvh, order) = Collapse::new(&bvh2, tris).run();
        bvh.prefetch = bvh.memory_bytes() >= PREFETCH_MIN_BYTES;
        (bvh, order)
    }
}

/// A leaf waiting for its place in the triangle order: where its reference goes (node index
/// and lane, or `None` for the root) and its triangles (a range of `Collapse::ids`).
struct PendingLeaf {
    slot: Option<(usize, usize)>,
    ids: std::ops::Range<usize>,
}

/// The collapse of a binary BVH into [`Bvh`].
struct Collapse<'a> {
    bvh2: &'a Bvh2,
    tris: &'a [[Vec3; 3]],
    /// Triangles under each binary node.
    count: Vec<u32>,
    /// The triangles of all leaves, leaf after leaf.
    ids: Vec<u32>,
    leaves: Vec<PendingLeaf>,
    out: Bvh,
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
        let out =
            Bvh { nodes: Vec::new(), blocks: Vec::new(), root: 0, depth: 0, simd: Simd::detect(), prefetch: false };
        Collapse { bvh2, tris, count, ids: Vec::with_capacity(tris.len()), leaves: Vec::new(), out }
    }

    fn is_leaf(&self, i: usize) -> bool {
        self.bvh2.nodes[i].prim_count > 0
    }

    /// Exact box of triangles `ids`.
    fn bounds(&self, ids: &[u32]) -> (Vec3, Vec3) {
        ids.iter().fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &t| {
            let p = self.tris[t as usize];
            (lo.min(p[0]).min(p[1]).min(p[2]), hi.max(p[0]).max(p[1]).max(p[2]))
        })
    }

    /// The triangles under binary node `i` as one leaf whose reference goes to `slot`; returns
    /// the leaf's exact box. More than [`LEAF_MAX`] triangles (a binary leaf holding many) are
    /// split under extra nodes.
    fn leaf(&mut self, i: usize, slot: Option<(usize, usize)>, depth: usize) -> (Vec3, Vec3) {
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
        self.leaf_of(ids, slot, depth)
    }

    fn leaf_of(&mut self, mut ids: Vec<u32>, slot: Option<(usize, usize)>, depth: usize) -> (Vec3, Vec3) {
        let (lo, hi) = self.bounds(&ids);
        if ids.len() <= LEAF_MAX {
            let start = self.ids.len();
            self.ids.extend_from_slice(&ids);
            self.leaves.push(PendingLeaf { slot, ids: start..self.ids.len() });
            return (lo, hi);
        }
        // Four groups along the box's longest axis, each a leaf or split again.
        let axis = (hi - lo).max_position();
        let key = |t: &u32| {
            let p = self.tris[*t as usize];
            p[0][axis] + p[1][axis] + p[2][axis]
        };
        ids.sort_by(|a, b| key(a).total_cmp(&key(b)));
        let j = self.out.nodes.len();
        self.out.nodes.push(Node::EMPTY);
        self.set_child(slot, j as u32);
        self.out.depth = self.out.depth.max(depth + 1);
        let group = ids.len().div_ceil(4);
        for (lane, chunk) in ids.chunks(group).enumerate() {
            let (clo, chi) = self.leaf_of(chunk.to_vec(), Some((j, lane)), depth + 1);
            self.out.nodes[j].set_box(lane, clo, chi);
        }
        (lo, hi)
    }

    /// Writes reference `r` to `slot` (a node's lane, or the root).
    fn set_child(&mut self, slot: Option<(usize, usize)>, r: u32) {
        match slot {
            Some((n, lane)) => self.out.nodes[n].child[lane] = r,
            None => self.out.root = r,
        }
    }

    fn run(mut self) -> (Bvh, Vec<u32>) {
        if self.count[0] <= LEAF_SIZE || self.is_leaf(0) {
            self.leaf(0, None, 0);
            return self.place();
        }
        self.out.nodes.push(Node::EMPTY);
        let mut work = vec![(0usize, 0usize, 1usize)];
        while let Some((i, slot, depth)) = work.pop() {
            self.out.depth = self.out.depth.max(depth);
            let c = self.bvh2.nodes[i].first_index as usize;
            let mut kids = vec![c, c + 1];
            // Open the largest child that is too big for a leaf until there are four.
            let largest = |kids: &[usize], big: bool| {
                let area = |k: usize| {
                    let n = &self.bvh2.nodes[k];
                    half_area(n.aabb.min.into(), n.aabb.max.into())
                };
                kids.iter()
                    .enumerate()
                    .filter(|(_, &k)| !self.is_leaf(k) && (!big || self.count[k] > LEAF_SIZE))
                    .max_by(|a, b| area(*a.1).total_cmp(&area(*b.1)))
                    .map(|(j, _)| j)
            };
            while kids.len() < WIDTH {
                let open = largest(&kids, true).or_else(|| largest(&kids, false));
                let Some(j) = open else { break };
                let k = kids.swap_remove(j);
                let f = self.bvh2.nodes[k].first_index as usize;
                kids.extend([f, f + 1]);
            }
            for (lane, &k) in kids.iter().enumerate() {
                let (lo, hi) = if self.count[k] <= LEAF_SIZE || self.is_leaf(k) {
                    self.leaf(k, Some((slot, lane)), depth)
                } else {
                    let j = self.out.nodes.len();
                    self.out.nodes.push(Node::EMPTY);
                    work.push((k, j, depth + 1));
                    self.out.nodes[slot].child[lane] = j as u32;
                    let n = &self.bvh2.nodes[k];
                    (n.aabb.min.into(), n.aabb.max.into())
                };
                self.out.nodes[slot].set_box(lane, lo, hi);
            }
        }
        self.place()
    }

    /// Lays the leaves' triangles out in one sequence, cut into blocks of four, and writes the
    /// leaf references. Leaves are taken in the order they were made (depth first, so near
    /// leaves stay near), except that among the next [`PLACE_WINDOW`] the one that exactly fills
    /// the current block goes first, else the largest that fits in it; only when none fits
    /// does a leaf run into the next block. Every block but the last is full.
    fn place(mut self) -> (Bvh, Vec<u32>) {
        let mut order: Vec<u32> = Vec::with_capacity(self.ids.len());
        let mut window: std::collections::VecDeque<usize> = std::collections::VecDeque::new();
        let mut next = 0;
        loop {
            while window.len() < PLACE_WINDOW && next < self.leaves.len() {
                window.push_back(next);
                next += 1;
            }
            if window.is_empty() {
                break;
            }
            let room = 4 - order.len() % 4;
            let len = |l: usize| self.leaves[l].ids.len();
            let pick = window
                .iter()
                .position(|&l| len(l) == room)
                .or_else(|| {
                    let fits = window.iter().enumerate().filter(|(_, &l)| len(l) < room);
                    fits.max_by_key(|(_, &l)| len(l)).map(|(k, _)| k)
                })
                .unwrap_or(0);
            let Some(l) = window.remove(pick) else { break };
            let first = order.len() as u32;
            let leaf = &self.leaves[l];
            order.extend_from_slice(&self.ids[leaf.ids.clone()]);
            let r = LEAF | first << 4 | (leaf.ids.len() as u32 - 1);
            self.set_child(self.leaves[l].slot, r);
        }
        self.out.blocks = order
            .chunks(4)
            .map(|c| {
                let mut lanes = [[Vec3::ZERO; 3]; 4];
                for (lane, &t) in lanes.iter_mut().zip(c) {
                    *lane = self.tris[t as usize];
                }
                Tri4::new(&lanes[..c.len()])
            })
            .collect();
        (self.out, order)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::TriGeom;
    use crate::sampling::rng::Rng;

    /// A binary BVH whose only node is a leaf of 100 triangles (obvhs's builders make leaves of
    /// one, but a binary BVH may hold up to 255): the collapse splits it under extra nodes into
    /// leaves of at most [`LEAF_MAX`], some of which cross block boundaries, and closest hits
    /// still equal brute force.
    #[test]
    fn an_oversized_binary_leaf_is_split() {
        let mut rng = Rng::new(5);
        let mut p = || Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 4.0 - 2.0;
        let tris: Vec<[Vec3; 3]> = (0..100)
            .map(|_| {
                let c = p();
                [c, c + p() * 0.2, c + p() * 0.2]
            })
            .collect();
        let (lo, hi) =
            tris.iter().flatten().fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(a, b), q| (a.min(*q), b.max(*q)));
        let bvh2 = Bvh2 {
            nodes: vec![obvhs::bvh2::node::Bvh2Node::new(obvhs::aabb::Aabb::new(lo.into(), hi.into()), 100, 0)],
            primitive_indices: (0..100).collect(),
            ..Default::default()
        };
        let (bvh, order) = Collapse::new(&bvh2, &tris).run();
        assert_eq!(bvh.blocks.len(), 25, "full blocks");
        assert!(bvh.nodes.len() >= 5 && bvh.depth >= 2, "{} nodes, depth {}", bvh.nodes.len(), bvh.depth);
        let (leaves, spanning) = bvh.leaves();
        assert_eq!(leaves, 16, "100 → 4 × 25 → 16 leaves of 6 or 7");
        assert!(spanning > 0);
        let mut hits = 0;
        for _ in 0..2000 {
            let o = p() * 2.0;
            let d = (p() - o).normalize();
            let sr = ShearedRay::new(o.into(), d.into());
            let brute = tris
                .iter()
                .filter_map(|t| TriGeom::new(*t).intersect(&sr, 0.0, f32::INFINITY).map(|h| h.0))
                .min_by(f32::total_cmp);
            let got = bvh.closest((o.into(), d.into()), (0.0, f32::INFINITY), false, &|_, _, _| true);
            assert_eq!(got.map(|h| h.0), brute);
            if let Some((t, i, _, _)) = got {
                assert_eq!(
                    TriGeom::new(tris[order[i as usize] as usize]).intersect(&sr, 0.0, f32::INFINITY).map(|h| h.0),
                    Some(t)
                );
                hits += 1;
            }
        }
        assert!(hits > 200, "the test must exercise hits: {hits}");
    }
}
