//! Environment sampling that knows which way the surface faces: one distribution over the
//! cube's cells per bin of surface normals, weighted by the clamped cosine.
//!
//! Power-proportional sampling spends about half its samples below the horizon of a surface
//! that only reflects (they contribute nothing), and it ignores the cosine factor of the
//! integrand `L(ω) |cos θ| f`. This distribution is a step towards sampling `L(ω) max(0, n·ω)`
//! without building a table per shading point:
//!
//! - The cube's faces are cut into `C × C` cells ([`CELLS`] per face edge). Within a cell a
//!   texel is chosen in proportion to the light's texel weights (power, or MIS-compensated
//!   power), by a marginal/conditional CDF per cell.
//! - Normals are binned like cube texels, [`BINS`]² bins per face. For each bin with centre
//!   normal `n_b`, a distribution over the cells has weights `Σ_s P_s max(0, n_b · ω_s)` over
//!   the cell's 4 × 4 sub-cells `s`, with `P_s` the sub-cell's probability and `ω_s` the
//!   direction to its centre (the clamp per sub-cell keeps the part of a cell above the
//!   horizon when the horizon cuts it).
//! - A second, **lobe** set over the same bins weights the cells by `max(0, r_b · ω)^16`
//!   ([`LOBE_POWER`]) around a mirror direction `r_b`, for metals, whose BSDF is a glossy lobe
//!   around the mirror direction rather than a cosine around the normal. The integrator mixes
//!   it with the normal's cosine bin (a share that falls with roughness), which covers what a
//!   lobe aimed at a bin centre several degrees off misses: alone, powers above 4 were worse
//!   (7² bins); mixed, 16 was best (4 / 8 / 12 / 16 / 24 on the rough-metal sphere,
//!   `docs/design.md`, "Environment sampling").
//! - A defensive share [`DEFENSIVE`] of the samples comes from the light's own distribution
//!   over the whole sphere (Hesterberg 1995, "Weighted average importance sampling and
//!   defensive mixture distributions"): every texel that distribution can pick keeps at least
//!   that share of its probability for every normal, so the variance is at most `1/DEFENSIVE`
//!   times the plain one whatever the bin's centre normal gets wrong about the actual normal.
//!
//! The mixture's pmf of texel `t` in cell `c` for bin `b` is
//! `P(t) · ((1 − ε) P_b(c) / P(c) + ε)`, with `P` the light's own pmf and `P(c) = Σ_{t∈c} P(t)`:
//! the light's pdf times one factor per (bin, cell), `NormalBins::factor_mix` (which also
//! mixes a cosine bin with a lobe bin). Directions are drawn from the pdf that is evaluated,
//! so the estimate is unbiased for any weights.
//!
//! Both stages (cell, then texel) are inverse CDFs of the same two numbers (marginal row,
//! conditional column), which keeps stratified (Sobol) numbers stratified over directions.
//! Alias tables would not: measured with the compensated distribution, they had 1.4× the
//! relMSE of inverse CDFs on a Lambertian sphere.
//!
//! Measured (16 spp, four seeds, `docs/design.md`): with MIS compensation these bins cut the
//! relMSE of the Lambert sphere 2.4× against compensation alone, of the rough-metal sphere
//! 2.2× (its cosine bin mixed with the lobe set by roughness; the cosine set alone 1.15×), of
//! the plane and sphere 1.15×.

use crate::intdiv::DivU32;
use crate::probe::mapping::{cube_dir_to_face, cube_face_to_dir};
use crate::sampling::distrib::Distribution2D;
use glam::{Vec2, Vec3};

/// Cells per cube-face edge (fewer when the face has fewer texels).
pub const CELLS: usize = 8;
/// Normal bins per cube-face edge (odd, so that the axes, the normals of floors and walls,
/// are bin centres): `6 · BINS²` bins. 9 against 7: 1–3% less relMSE on every refs scene at
/// the same render time, the build 2–3 ms longer.
pub const BINS: usize = 9;
/// The lobe set's kernel: `max(0, r_b · ω)^LOBE_POWER` around a mirror direction `r_b`.
pub const LOBE_POWER: i32 = 16;
/// Share of the samples drawn from the plain power distribution.
pub const DEFENSIVE: f32 = 0.05;
/// Sub-cells per cell edge, for the cosine weights.
const SUB: usize = 4;

/// Number of normal bins.
pub const NORMAL_BINS: usize = 6 * BINS * BINS;

/// The bin of unit normal `n` (in the light's frame): the cube texel it points into, on a
/// `BINS × BINS` cube.
#[inline]
pub(crate) fn normal_bin(n: Vec3) -> usize {
    let (f, a, b) = cube_dir_to_face(n);
    let i = (((a + 1.0) * 0.5 * BINS as f32) as usize).min(BINS - 1);
    let j = (((b + 1.0) * 0.5 * BINS as f32) as usize).min(BINS - 1);
    (f * BINS + j) * BINS + i
}

/// The centre normal of bin `b` (unit): the distributions are built for it.
pub fn bin_centre(b: usize) -> Vec3 {
    let (f, j, i) = (b / (BINS * BINS), (b / BINS) % BINS, b % BINS);
    let c = |k: usize| 2.0 * (k as f32 + 0.5) / BINS as f32 - 1.0;
    cube_face_to_dir(f, c(i), c(j)).normalize()
}

/// The per-normal-bin cell distributions of one cube map.
#[derive(Clone, Debug)]
pub(crate) struct NormalBins {
    c: usize,
    /// Division by `c` (row of cells → face and cell row).
    c_div: DivU32,
    /// Cell coordinate of texel coordinate `x` (or `y`): `x · c / n`.
    cell_of: Vec<u16>,
    /// First texel coordinate of each cell coordinate, and `n`.
    edge: Vec<u16>,
    /// Per cell: its texels in proportion to the light's pmf.
    in_cell: Vec<Distribution2D>,
    /// Per bin, for the cosine set (bins `0..NORMAL_BINS`, by normal) and then the lobe set
    /// (by mirror direction): the cells (`c` columns by `6c` rows, face-major) by weighted pmf.
    per_bin: Vec<Distribution2D>,
    /// `(1 − ε) P_b(c) / P(c) + ε` per bin (both sets) and cell (bin-major).
    factor: Vec<f32>,
}

impl NormalBins {
    /// Builds the tables of an `n × n × 6` cube whose light samples texel `(face, x, y)` with
    /// probability `pmf(face, x, y)`. `None` if every pmf is 0.
    pub fn new(n: usize, pmf: impl Fn(usize, usize, usize) -> f32 + Sync) -> Option<Self> {
        use rayon::prelude::*;
        let pmf = &pmf;
        let c = CELLS.min(n);
        let cells = 6 * c * c;
        let cell_of: Vec<u16> = (0..n).map(|x| (x * c / n) as u16).collect();
        let sub_of: Vec<usize> = (0..n).map(|x| x * c * SUB / n).collect();
        let edge: Vec<u16> = (0..=c).map(|i| (i * n).div_ceil(c) as u16).collect();
        // Sub-cells: their probability `P_s` and the unit direction `ω_s` to their centre (a
        // sub-cell spans under 3°: the weights need not be exact, only the pdf that goes with
        // them), as columns in cell order, so that the per-bin loops below vectorise.
        let m = c * SUB;
        let sub_edge: Vec<f64> = (0..=m).map(|i| (i * n).div_ceil(m) as f64).collect();
        let subs = cells * SUB * SUB;
        let (mut sub_p, mut sub_x, mut sub_y, mut sub_z) =
            (vec![0f64; subs], vec![0f32; subs], vec![0f32; subs], vec![0f32; subs]);
        // The slot of sub-cell (sx, sy) within its face's run (faces are contiguous).
        let slot = |sx: usize, sy: usize| ((sy / SUB) * c + sx / SUB) * SUB * SUB + (sy % SUB) * SUB + sx % SUB;
        let per_face = subs / 6;
        sub_p
            .par_chunks_mut(per_face)
            .zip(sub_x.par_chunks_mut(per_face))
            .zip(sub_y.par_chunks_mut(per_face))
            .zip(sub_z.par_chunks_mut(per_face))
            .enumerate()
            .for_each(|(f, (((p, dx), dy), dz))| {
                for y in 0..n {
                    let row = &mut p[slot(0, sub_of[y])..];
                    for x in 0..n {
                        row[slot(sub_of[x], 0)] += pmf(f, x, y) as f64;
                    }
                }
                for sy in 0..m {
                    for sx in 0..m {
                        let centre = |i: usize| ((sub_edge[i] + sub_edge[i + 1]) / n as f64 - 1.0) as f32;
                        let d = cube_face_to_dir(f, centre(sx), centre(sy)).normalize();
                        let i = slot(sx, sy);
                        (dx[i], dy[i], dz[i]) = (d.x, d.y, d.z);
                    }
                }
            });
        let cell_pmf: Vec<f64> = sub_p.chunks(SUB * SUB).map(|s| s.iter().sum()).collect();
        if cell_pmf.iter().all(|&p| p <= 0.0) {
            return None;
        }
        let sub_p: Vec<f32> = sub_p.iter().map(|&p| p as f32).collect();
        let in_cell: Vec<Distribution2D> = (0..cells)
            .into_par_iter()
            .map(|k| {
                let (f, cy, cx) = (k / (c * c), (k / c) % c, k % c);
                let (xs, ys) = (edge[cx] as usize..edge[cx + 1] as usize, edge[cy] as usize..edge[cy + 1] as usize);
                let mut w = Vec::with_capacity(xs.len() * ys.len());
                for y in ys.clone() {
                    w.extend(xs.clone().map(|x| pmf(f, x, y)));
                }
                Distribution2D::from_weights(w, xs.len(), ys.len())
            })
            .collect();
        let (per_bin, factor): (Vec<Distribution2D>, Vec<Vec<f32>>) = (0..2 * NORMAL_BINS)
            .into_par_iter()
            .map(|b| {
                let nb = bin_centre(b % NORMAL_BINS);
                // Σ_s P_s · max(0, n_b · ω_s)^k per cell, k = 1 (cosine set) or LOBE_POWER
                // (lobe set), added in f64 over the cell's sub-cells.
                let lobe = b >= NORMAL_BINS;
                let mut w: Vec<f64> = (0..cells)
                    .map(|k| {
                        let r = k * SUB * SUB..(k + 1) * SUB * SUB;
                        let mut acc = 0f64;
                        for i in r {
                            let d = (nb.x * sub_x[i] + nb.y * sub_y[i] + nb.z * sub_z[i]).max(0.0);
                            let d = if lobe { d.powi(LOBE_POWER) } else { d };
                            acc += (sub_p[i] * d) as f64;
                        }
                        acc
                    })
                    .collect();
                if w.iter().all(|&x| x <= 0.0) {
                    // Nothing the light samples above this bin's horizon (a compensated light
                    // under a surface facing the dim ground): the light's own distribution.
                    w.clone_from(&cell_pmf);
                }
                // Normalised in f64 first: a bin that sees only dim texels through the lobe's
                // fourth power can have weights below f32's normal range.
                let total: f64 = w.iter().sum();
                let table = Distribution2D::from_weights(w.iter().map(|&x| (x / total) as f32).collect(), c, 6 * c);
                let eps = DEFENSIVE as f64;
                let factor = (0..cells)
                    .map(|k| {
                        if cell_pmf[k] > 0.0 {
                            ((1.0 - eps) * table.pmf(k % c, k / c) as f64 / cell_pmf[k] + eps) as f32
                        } else {
                            1.0
                        }
                    })
                    .collect();
                (table, factor)
            })
            .unzip();
        Some(NormalBins {
            c,
            c_div: DivU32::new((c as u32).max(1)),
            cell_of,
            edge,
            in_cell,
            per_bin,
            factor: factor.concat(),
        })
    }

    /// The factor that turns the light's pmf of texel `(face, x, y)` into the pmf of the
    /// mixture `(1 − w)` × cosine bin `bn` + `w` × lobe bin `br` (each with its defensive share).
    #[inline]
    pub(crate) fn factor_mix(&self, bn: u32, br: u32, w: f32, face: usize, x: usize, y: usize) -> f32 {
        let c = self.c;
        let cell = (face * c + self.cell_of[y] as usize) * c + self.cell_of[x] as usize;
        let fn_ = self.factor[bn as usize * 6 * c * c + cell];
        if w <= 0.0 {
            return fn_;
        }
        let fr = self.factor[(NORMAL_BINS + br as usize) * 6 * c * c + cell];
        // Not fn + w (fr − fn): that cancels to 0 when w = 1 and fn ≫ fr.
        (1.0 - w) * fn_ + w * fr
    }

    /// Chooses a texel from bin `bin`'s cell distribution (not the defensive part): the texel
    /// `(face, x, y)` and the fractions of `u` left for the position within it. The cell and
    /// then the texel in it are found by inverse CDFs (marginal row, conditional column) of
    /// the same two numbers, so that stratified `u` stay stratified over the directions.
    #[inline]
    pub fn sample(&self, bin: u32, u: Vec2) -> (usize, usize, usize, Vec2) {
        let c = self.c;
        let cell = self.per_bin[bin as usize].sample_cell(u);
        let (cx, row) = (cell.col, cell.row);
        let texel = self.in_cell[row * c + cx].sample_cell(cell.u_remapped);
        let (tx, ty, r) = (texel.col, texel.row, texel.u_remapped);
        let (face, cy) = self.c_div.div_rem(row as u32);
        let (face, cy) = (face as usize, cy as usize);
        (face, self.edge[cx] as usize + tx, self.edge[cy] as usize + ty, r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_contain_their_centres_and_the_axes_are_centres() {
        for b in 0..NORMAL_BINS {
            assert_eq!(normal_bin(bin_centre(b)), b);
        }
        for axis in [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z] {
            let c = bin_centre(normal_bin(axis));
            assert!((c - axis).length() < 1e-6, "{axis}: centre {c}");
        }
    }
}
