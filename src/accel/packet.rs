//! Packets of eight coherent rays (camera rays through neighbouring pixels) traced together
//! through the [`Bvh`], one ray per lane of an AVX register (Wald et al. 2001, "Interactive
//! Rendering with Coherent Ray Tracing"; the "packet" kernels of Embree, Wald et al. 2014,
//! §4.2). A node's eight child boxes are first tested all at once against the packet's
//! interval bounds (a conservative pre-test), then those that pass one at a time against the
//! eight rays; a leaf's triangles are tested one at a time against the eight rays. So the
//! node fetches, the traversal's bookkeeping and the triangle loads are shared by the eight
//! rays instead of repeated for each; a single ray pays them alone for 7 nodes and 2
//! triangle blocks on average (`docs/design.md`, "The ray kernel").
//!
//! Each ray gets the same answer as when traced alone ([`Bvh::closest`]): every box test and
//! triangle test computes, in its lane, the same IEEE operations on the same numbers as the
//! single-ray tests do, so a ray finds the same boxes entered and the same triangle hits,
//! bit for bit (tested); and both traversals find the nearest accepted hit. The one
//! difference is the order in which nodes are visited, which only matters when two triangles
//! are hit at exactly the same distance: then either may be named.
//!
//! A packet needs its rays to agree on the Woop test's axis permutation (the largest
//! component of the direction and its sign, [`ShearedRay`]), so that all lanes read the same
//! vertex coordinates; camera rays almost always do. Packets that do not, and CPUs without
//! AVX, are traced ray by ray.

use super::bvh::{lanes, Bvh, RawHit, FAR_SCALE, INLINE_STACK, LEAF};
#[cfg(doc)]
use super::triangle::ShearedRay;
use glam::Vec3A;

/// Rays per packet: one per lane of an AVX register.
pub const PACKET: usize = 8;

/// A packet's rays, one per lane: origin, reciprocal direction (with the single-ray box
/// test's zero fix, `box_setup`) and the shear of the Woop test ([`ShearedRay`]); the axis
/// permutation and near planes all its rays share; and its interval bounds for the box
/// pre-test.
#[cfg(target_arch = "x86_64")]
struct Packet {
    o: [__m256; 3],
    inv: [__m256; 3],
    s: [__m256; 3],
    k: [usize; 3],
    /// Per axis, the plane the rays enter first (`2a` for min, `2a + 1` for max).
    near: [usize; 3],
    /// Per axis, the origin bound that gives the lowest near distance over the rays (the
    /// largest origin coordinate for rays going up the axis, else the smallest), and the one
    /// that gives the highest far distance.
    o_near: [__m256; 3],
    o_far: [__m256; 3],
    /// Per axis, the smallest and largest reciprocal direction over the rays.
    inv_lo: [__m256; 3],
    inv_hi: [__m256; 3],
}

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

#[cfg(target_arch = "x86_64")]
impl Packet {
    /// The packet of `rays` (1 to 8; unused lanes repeat ray 0), or `None` if they are not
    /// all finite or do not share one axis permutation and the direction signs that choose
    /// the near planes. Every lane's numbers are those `box_setup` and [`ShearedRay::new`]
    /// compute for its ray, by the same IEEE operations.
    /// Safety: the CPU must have AVX.
    #[target_feature(enable = "avx")]
    #[inline]
    unsafe fn new(rays: &[(Vec3A, Vec3A)]) -> Option<Packet> {
        let mut a = [[0f32; PACKET]; 6];
        for lane in 0..PACKET {
            let (o, d) = rays[if lane < rays.len() { lane } else { 0 }];
            for k in 0..3 {
                (a[k][lane], a[3 + k][lane]) = (o[k], d[k]);
            }
        }
        let ld = |x: &[f32; PACKET]| _mm256_loadu_ps(x.as_ptr());
        let o = [ld(&a[0]), ld(&a[1]), ld(&a[2])];
        let d = [ld(&a[3]), ld(&a[4]), ld(&a[5])];
        let zero = _mm256_setzero_ps();
        let all = |m: __m256| _mm256_movemask_ps(m) == 0xff;
        let none = |m: __m256| _mm256_movemask_ps(m) == 0;
        // Finite: x − x is 0 only for finite x.
        let finite = |x: __m256| _mm256_cmp_ps::<_CMP_EQ_OQ>(_mm256_sub_ps(x, x), zero);
        if !(0..3).all(|k| all(_mm256_and_ps(finite(o[k]), finite(d[k])))) {
            return None;
        }
        let sign = _mm256_set1_ps(-0.0);
        let tiny = _mm256_set1_ps(1e-30);
        let mut near = [0; 3];
        let mut inv = [zero; 3];
        for k in 0..3 {
            // `box_setup`: |d| < 1e-30 becomes 1e-30 with d's sign; near = min plane if d ≥ 0.
            let small = _mm256_cmp_ps::<_CMP_LT_OQ>(_mm256_andnot_ps(sign, d[k]), tiny);
            let fixed = _mm256_blendv_ps(d[k], _mm256_or_ps(_mm256_and_ps(d[k], sign), tiny), small);
            inv[k] = _mm256_div_ps(_mm256_set1_ps(1.0), fixed);
            let up = _mm256_cmp_ps::<_CMP_GE_OQ>(fixed, zero);
            near[k] = match (all(up), none(up)) {
                (true, _) => 2 * k,
                (_, true) => 2 * k + 1,
                _ => return None,
            };
        }
        // `ShearedRay::new`: kz is the axis of largest |d| (x, then y on ties), kx and ky the
        // next ones, swapped where d[kz] < 0.
        let ad = [_mm256_andnot_ps(sign, d[0]), _mm256_andnot_ps(sign, d[1]), _mm256_andnot_ps(sign, d[2])];
        let ge = |x, y| _mm256_cmp_ps::<_CMP_GE_OQ>(x, y);
        let is_x = _mm256_and_ps(ge(ad[0], ad[1]), ge(ad[0], ad[2]));
        let is_y = _mm256_andnot_ps(is_x, ge(ad[1], ad[2]));
        let kz = if all(is_x) {
            0
        } else if none(is_x) && all(is_y) {
            1
        } else if none(is_x) && none(is_y) {
            2
        } else {
            return None;
        };
        let (mut kx, mut ky) = ((kz + 1) % 3, (kz + 2) % 3);
        let neg = _mm256_cmp_ps::<_CMP_LT_OQ>(d[kz], zero);
        if all(neg) {
            std::mem::swap(&mut kx, &mut ky);
        } else if !none(neg) {
            return None;
        }
        let s = [_mm256_div_ps(d[kx], d[kz]), _mm256_div_ps(d[ky], d[kz]), _mm256_div_ps(_mm256_set1_ps(1.0), d[kz])];
        let (mut o_near, mut o_far, mut inv_lo, mut inv_hi) = ([zero; 3], [zero; 3], [zero; 3], [zero; 3]);
        for k in 0..3 {
            let (lo, hi) = (hmin(o[k]), hmax(o[k]));
            (o_near[k], o_far[k]) = if near[k] == 2 * k { (hi, lo) } else { (lo, hi) };
            (inv_lo[k], inv_hi[k]) = (hmin(inv[k]), hmax(inv[k]));
        }
        Some(Packet { o, inv, s, k: [kx, ky, kz], near, o_near, o_far, inv_lo, inv_hi })
    }
}

/// `op` (min or max) over the eight lanes of `v`, in every lane (`v` holds no NaN).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn reduce(v: __m256, op: impl Fn(__m256, __m256) -> __m256) -> __m256 {
    let v = op(v, _mm256_permute2f128_ps::<1>(v, v));
    let v = op(v, _mm256_permute_ps::<0b01_00_11_10>(v));
    op(v, _mm256_permute_ps::<0b10_11_00_01>(v))
}

/// The smallest lane of `v`, in every lane.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn hmin(v: __m256) -> __m256 {
    reduce(v, |a, b| _mm256_min_ps(a, b))
}

/// The largest lane of `v`, in every lane.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn hmax(v: __m256) -> __m256 {
    reduce(v, |a, b| _mm256_max_ps(a, b))
}

/// A child waiting on the packet's stack: its reference, the rays that entered its box and
/// their entry distances.
#[derive(Clone, Copy, Default)]
struct Entry {
    tn: [f32; PACKET],
    node: u32,
    mask: u32,
}

impl Bvh {
    /// The closest accepted hits in `(0, ∞)` of up to [`PACKET`] rays, into `out[i]` for ray
    /// `i`. Returns false, writing nothing, when the rays cannot go as one packet (no AVX, or
    /// rays with different axis permutations): the caller then traces them one by one.
    pub(super) fn closest_packet(
        &self,
        rays: &[(Vec3A, Vec3A)],
        accept: &impl Fn(u32, f32, f32) -> bool,
        out: &mut [Option<RawHit>],
    ) -> bool {
        assert!(!rays.is_empty() && rays.len() <= PACKET && out.len() >= rays.len());
        #[cfg(target_arch = "x86_64")]
        if self.simd() == super::Simd::Avx {
            let (mut small, mut big) = ([Entry::default(); INLINE_STACK], Vec::new());
            let stack = self.stack(&mut small, &mut big);
            // SAFETY: `simd` is `Avx` only where the CPU has AVX (`Simd::detect`, `set_simd`).
            let Some(best) = (unsafe { self.packet_avx(rays, stack, accept) }) else { return false };
            out[..rays.len()].copy_from_slice(&best[..rays.len()]);
            return true;
        }
        let _ = (accept, out);
        false
    }

    /// The packet traversal: ordered by the entry distance of each child's first ray, with
    /// pending children on `stack`, culled when popped by each ray's best distance.
    /// Safety: the CPU must have AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn packet_avx(
        &self,
        rays: &[(Vec3A, Vec3A)],
        stack: &mut [Entry],
        accept: &impl Fn(u32, f32, f32) -> bool,
    ) -> Option<[Option<RawHit>; PACKET]> {
        let p = Packet::new(rays)?;
        let valid = (1u32 << rays.len()) - 1;
        let ld = |a: &[f32; PACKET]| _mm256_loadu_ps(a.as_ptr());
        let (o, inv) = (p.o, p.inv);
        let [sx, sy, sz] = p.s;
        let [kx, ky, kz] = p.k;
        let (okx, oky, okz) = (o[kx], o[ky], o[kz]);
        let zero = _mm256_setzero_ps();
        let far = _mm256_set1_ps(FAR_SCALE);
        // Unused lanes get tmax = −∞, so they enter no box and record no hit.
        let mut tmax = [f32::NEG_INFINITY; PACKET];
        for (lane, t) in tmax.iter_mut().enumerate() {
            if valid & (1 << lane) != 0 {
                *t = f32::INFINITY;
            }
        }
        let mut tmax_v = ld(&tmax);
        // The largest tmax of the packet, for the pre-test.
        let mut tmax_hi = hmax(tmax_v);
        let Packet { near, o_near, o_far, inv_lo, inv_hi, .. } = p;
        let mut best: [Option<RawHit>; PACKET] = [None; PACKET];
        let (mut cur, mut alive, mut sp) = (self.root, valid, 0usize);
        loop {
            if cur & LEAF == 0 {
                let n = &self.nodes[cur as usize];
                // Plane `k` of all eight children, and of child `c` in every lane.
                let plane = |k: usize| _mm256_loadu_ps(n.b[k].as_ptr() as *const f32);
                // SAFETY: plane `k` is eight contiguous floats (two `Vec4`s) and `c & 7` < 8.
                let coord = |k: usize, c: usize| _mm256_broadcast_ss(&*(n.b[k].as_ptr() as *const f32).add(c & 7));
                // Pre-test: the children that some ray of the packet may enter, all eight at
                // once by interval arithmetic over the rays (Wald, Boulos and Shirley 2007, "Ray
                // Tracing Deformable Scenes Using Dynamic Bounding Volume Hierarchies", §4.2).
                // Per axis the near distance is bounded below by the smallest of
                // `(b_near − o_near) · inv` over the two extreme reciprocals, the far distance
                // above by the largest of `(b_far − o_far) · inv`: rounding is monotonic, so
                // each ray's own rounded distances lie within these bounds, and a child that
                // the pre-test rejects is missed by every ray's own test. Empty slots (+∞, −∞)
                // are rejected too.
                let bound = |a: usize| {
                    let xn = _mm256_sub_ps(plane(near[a]), o_near[a]);
                    let xf = _mm256_sub_ps(plane(near[a] ^ 1), o_far[a]);
                    let tn = _mm256_min_ps(_mm256_mul_ps(xn, inv_lo[a]), _mm256_mul_ps(xn, inv_hi[a]));
                    let tf = _mm256_max_ps(_mm256_mul_ps(xf, inv_lo[a]), _mm256_mul_ps(xf, inv_hi[a]));
                    (tn, tf)
                };
                let ((lnx, lfx), (lny, lfy), (lnz, lfz)) = (bound(0), bound(1), bound(2));
                let ln = _mm256_max_ps(_mm256_max_ps(lnx, lny), _mm256_max_ps(lnz, zero));
                let lf = _mm256_mul_ps(_mm256_min_ps(_mm256_min_ps(lfx, lfy), _mm256_min_ps(lfz, tmax_hi)), far);
                let maybe = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OS>(ln, lf)) as u32;
                let mut hits = [Entry::default(); 8];
                let mut keys = [0f32; 8];
                let mut count = 0;
                for c in lanes(maybe) {
                    // The single-ray slab test in every lane, operation for operation.
                    let slab = |a: usize| _mm256_mul_ps(_mm256_sub_ps(coord(near[a], c), o[a]), inv[a]);
                    let slab_far = |a: usize| _mm256_mul_ps(_mm256_sub_ps(coord(near[a] ^ 1, c), o[a]), inv[a]);
                    let tn = _mm256_max_ps(_mm256_max_ps(slab(0), slab(1)), _mm256_max_ps(slab(2), zero));
                    let tf = _mm256_mul_ps(
                        _mm256_min_ps(_mm256_min_ps(slab_far(0), slab_far(1)), _mm256_min_ps(slab_far(2), tmax_v)),
                        far,
                    );
                    let m = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OS>(tn, tf)) as u32 & alive;
                    // Written whether hit or not, kept only if hit (no branch to mispredict).
                    let e = &mut hits[count & 7];
                    _mm256_storeu_ps(e.tn.as_mut_ptr(), tn);
                    (e.node, e.mask) = (n.child[c & 7], m);
                    keys[count & 7] = e.tn[(m.trailing_zeros() & 7) as usize];
                    count += (m != 0) as usize;
                }
                match count {
                    0 => {}
                    1 => {
                        (cur, alive) = (hits[0].node, hits[0].mask);
                        continue;
                    }
                    _ => {
                        // Visit the nearest next; push the others farthest first, so that they
                        // pop nearest first (the order sorted by insertion, farthest first).
                        let mut order = [0usize; 8];
                        for i in 0..count {
                            let mut j = i;
                            while j > 0 && keys[order[j - 1]] < keys[i] {
                                order[j] = order[j - 1];
                                j -= 1;
                            }
                            order[j] = i;
                        }
                        for &i in &order[..count - 1] {
                            stack[sp] = hits[i];
                            sp += 1;
                        }
                        let near = &hits[order[count - 1]];
                        (cur, alive) = (near.node, near.mask);
                        continue;
                    }
                }
            } else {
                for (base, block, own) in self.leaf_blocks(cur) {
                    for tri in lanes(own) {
                        // SAFETY: `v[j]` is four contiguous floats and `tri & 3` < 4.
                        let v = |j: usize| {
                            _mm256_broadcast_ss(&*(&block.v[j] as *const glam::Vec4 as *const f32).add(tri & 3))
                        };
                        // The Woop test of `Tri4::intersect`, operation for operation.
                        let az = _mm256_sub_ps(v(kz), okz);
                        let bz = _mm256_sub_ps(v(3 + kz), okz);
                        let cz = _mm256_sub_ps(v(6 + kz), okz);
                        let ax = _mm256_sub_ps(_mm256_sub_ps(v(kx), okx), _mm256_mul_ps(sx, az));
                        let ay = _mm256_sub_ps(_mm256_sub_ps(v(ky), oky), _mm256_mul_ps(sy, az));
                        let bx = _mm256_sub_ps(_mm256_sub_ps(v(3 + kx), okx), _mm256_mul_ps(sx, bz));
                        let by = _mm256_sub_ps(_mm256_sub_ps(v(3 + ky), oky), _mm256_mul_ps(sy, bz));
                        let cx = _mm256_sub_ps(_mm256_sub_ps(v(6 + kx), okx), _mm256_mul_ps(sx, cz));
                        let cy = _mm256_sub_ps(_mm256_sub_ps(v(6 + ky), oky), _mm256_mul_ps(sy, cz));
                        let mut u = _mm256_sub_ps(_mm256_mul_ps(cx, by), _mm256_mul_ps(cy, bx));
                        let mut vv = _mm256_sub_ps(_mm256_mul_ps(ax, cy), _mm256_mul_ps(ay, cx));
                        let mut w = _mm256_sub_ps(_mm256_mul_ps(bx, ay), _mm256_mul_ps(by, ax));
                        let eq0 = |x| _mm256_cmp_ps::<_CMP_EQ_OQ>(x, zero);
                        if _mm256_movemask_ps(_mm256_or_ps(_mm256_or_ps(eq0(u), eq0(vv)), eq0(w))) != 0 {
                            (u, vv, w) = edges_f64([ax, ay, bx, by, cx, cy], [u, vv, w]);
                        }
                        let lt0 = |x| _mm256_cmp_ps::<_CMP_LT_OS>(x, zero);
                        let gt0 = |x| _mm256_cmp_ps::<_CMP_GT_OS>(x, zero);
                        let neg = _mm256_or_ps(_mm256_or_ps(lt0(u), lt0(vv)), lt0(w));
                        let pos = _mm256_or_ps(_mm256_or_ps(gt0(u), gt0(vv)), gt0(w));
                        let det = _mm256_add_ps(_mm256_add_ps(u, vv), w);
                        let num = _mm256_add_ps(
                            _mm256_add_ps(
                                _mm256_mul_ps(u, _mm256_mul_ps(sz, az)),
                                _mm256_mul_ps(vv, _mm256_mul_ps(sz, bz)),
                            ),
                            _mm256_mul_ps(w, _mm256_mul_ps(sz, cz)),
                        );
                        let t = _mm256_div_ps(num, det);
                        let inside = _mm256_and_ps(
                            _mm256_cmp_ps::<_CMP_NEQ_UQ>(det, zero),
                            _mm256_and_ps(_mm256_cmp_ps::<_CMP_GT_OS>(t, zero), _mm256_cmp_ps::<_CMP_LT_OS>(t, tmax_v)),
                        );
                        let hit = _mm256_movemask_ps(_mm256_andnot_ps(_mm256_and_ps(neg, pos), inside)) as u32;
                        if hit != 0 {
                            let mut ts = [0f32; PACKET];
                            let (mut us, mut vs) = ([0f32; PACKET], [0f32; PACKET]);
                            _mm256_storeu_ps(ts.as_mut_ptr(), t);
                            _mm256_storeu_ps(us.as_mut_ptr(), _mm256_div_ps(vv, det));
                            _mm256_storeu_ps(vs.as_mut_ptr(), _mm256_div_ps(w, det));
                            let id = base + tri as u32;
                            for r in lanes(hit) {
                                if ts[r] < tmax[r] && accept(id, us[r], vs[r]) {
                                    tmax[r] = ts[r];
                                    best[r] = Some((ts[r], id, us[r], vs[r]));
                                }
                            }
                            tmax_v = ld(&tmax);
                            tmax_hi = hmax(tmax_v);
                        }
                    }
                }
            }
            // Pop the nearest pending child that some ray may still find a closer hit in.
            let cull = _mm256_mul_ps(tmax_v, far);
            loop {
                if sp == 0 {
                    return Some(best);
                }
                sp -= 1;
                let e = &stack[sp];
                let m = e.mask & _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OS>(ld(&e.tn), cull)) as u32;
                if m != 0 {
                    (cur, alive) = (e.node, m);
                    break;
                }
            }
        }
    }
}

/// The edge functions `U, V, W` of the lanes where one came out exactly 0, recomputed in f64
/// (`triangle::edge_f64`, as `Tri4::intersect` does), from the sheared `(ax, ay, bx, by, cx,
/// cy)`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn edges_f64(
    xy: [std::arch::x86_64::__m256; 6],
    uvw: [std::arch::x86_64::__m256; 3],
) -> (std::arch::x86_64::__m256, std::arch::x86_64::__m256, std::arch::x86_64::__m256) {
    use super::triangle::edge_f64;
    use std::arch::x86_64::*;
    let mut a = [[0f32; PACKET]; 6];
    let mut e = [[0f32; PACKET]; 3];
    for (k, x) in xy.iter().enumerate() {
        _mm256_storeu_ps(a[k].as_mut_ptr(), *x);
    }
    for (k, x) in uvw.iter().enumerate() {
        _mm256_storeu_ps(e[k].as_mut_ptr(), *x);
    }
    let [ax, ay, bx, by, cx, cy] = a;
    for l in 0..PACKET {
        if e[0][l] == 0.0 || e[1][l] == 0.0 || e[2][l] == 0.0 {
            e[0][l] = edge_f64(cx[l], by[l], cy[l], bx[l]);
            e[1][l] = edge_f64(ax[l], cy[l], ay[l], cx[l]);
            e[2][l] = edge_f64(bx[l], ay[l], by[l], ax[l]);
        }
    }
    let ld = |x: &[f32; PACKET]| _mm256_loadu_ps(x.as_ptr());
    (ld(&e[0]), ld(&e[1]), ld(&e[2]))
}
