//! Piecewise-constant distributions by inverse CDF (pbrt-v4 §A.4 "Sampling Piecewise-Constant
//! Functions"): 1D, and 2D as a marginal over rows times a conditional within the row.
//! Weights that are negative, NaN or infinite are treated as 0: the builder does not trust
//! its input.

use super::rng::ONE_MINUS_EPSILON;
use glam::Vec2;

/// Sanitises one weight: non-finite or negative → 0.
#[inline]
fn clean(w: f32) -> f32 {
    if w.is_finite() && w > 0.0 {
        w
    } else {
        0.0
    }
}

/// Builds the normalised CDF of `func` (which it sanitises in place, then normalises to a pmf)
/// into `cdf` (`func.len() + 1` entries, `cdf[0] = 0`, `cdf[n] = 1`) and returns the sum of
/// the weights. The running sum is kept in f64 so that a million texels add up exactly enough.
/// A zero function gets the CDF of the uniform distribution and a zero pmf; its sum (0) tells
/// the caller it is empty.
fn build_cdf(func: &mut [f32], cdf: &mut [f32]) -> f64 {
    let n = func.len();
    let mut acc = 0.0f64;
    cdf[0] = 0.0;
    for i in 0..n {
        let w = clean(func[i]);
        func[i] = w;
        acc += w as f64;
        cdf[i + 1] = acc as f32;
    }
    if acc > 0.0 {
        let inv = (1.0 / acc) as f32;
        if inv.is_finite() {
            for i in 0..n {
                cdf[i + 1] *= inv;
                func[i] *= inv;
            }
        } else {
            // Weights so small (subnormal) that 1 / Σ overflows f32: scale in f64.
            let inv = 1.0 / acc;
            for i in 0..n {
                cdf[i + 1] = (cdf[i + 1] as f64 * inv) as f32;
                func[i] = (func[i] as f64 * inv) as f32;
            }
        }
        // The CDF is 1 from the last positive weight on, so that no u < 1 lands in the
        // zero-weight intervals after it (rounding leaves the running sum an ulp short).
        if let Some(last) = func.iter().rposition(|&w| w > 0.0) {
            cdf[last + 1..].fill(1.0);
        }
    } else {
        for i in 0..=n {
            cdf[i] = i as f32 / n as f32;
        }
    }
    cdf[n] = 1.0;
    acc
}

/// CDFs up to this many entries are searched by a linear count rather than by bisection.
const SHORT_CDF: usize = 80;

/// Whether a CDF of `len` entries is short: searched by a linear count ([`sample_cdf`]) and
/// given no guide table ([`build_guide`], [`Distribution2D`]'s rows).
#[inline(always)]
fn is_short(len: usize) -> bool {
    len <= SHORT_CDF
}

/// Finds the interval `i` with `cdf[i] <= u < cdf[i + 1]` and returns it with `u` remapped to
/// [0, 1) within the interval, so that one random number can be reused.
#[inline]
fn sample_cdf(cdf: &[f32], u: f32) -> (usize, f32) {
    // The number of entries `<= u` (the CDF is non-decreasing, so this is the binary search's
    // partition point). Up to SHORT_CDF entries it is counted by a linear scan, which the
    // compiler vectorises: its loads are independent, where each step of a binary search waits
    // for the previous one's (the normal-bin light's CDFs have 9 to 65 entries).
    let count = if is_short(cdf.len()) {
        // Counted in u32 lanes: a usize count makes the compiler widen every comparison mask
        // to 64 bits, half as many per instruction.
        cdf.iter().map(|&c| (c <= u) as u32).sum::<u32>() as usize
    } else {
        cdf.partition_point(|&c| c <= u)
    };
    interval_of(cdf, count, u)
}

/// The interval and remapped `u` of [`sample_cdf`], from `count`, the number of CDF entries
/// `<= u`.
#[inline(always)]
fn interval_of(cdf: &[f32], count: usize, u: f32) -> (usize, f32) {
    let n = cdf.len() - 1;
    let i = count.saturating_sub(1).min(n - 1);
    let w = cdf[i + 1] - cdf[i];
    let r = if w > 0.0 { ((u - cdf[i]) / w).clamp(0.0, ONE_MINUS_EPSILON) } else { 0.0 };
    (i, r)
}

/// The guide table of a CDF longer than [`SHORT_CDF`] with `g` slots (`g` a power of two, at
/// most 2²⁴): entry `k` of its `g + 1` is the number of CDF entries `<= k/g` (the index table
/// of Chen and Asau 1974; Devroye 1986, §III.2.4). Empty for a short CDF, which is scanned.
fn build_guide(cdf: &[f32], g: usize) -> Vec<u32> {
    if is_short(cdf.len()) {
        return Vec::new();
    }
    let mut guide = vec![0; g + 1];
    fill_guide(cdf, &mut guide);
    guide
}

/// Fills `guide` (`g + 1` entries, `g` a power of two) as [`build_guide`] does, in one pass:
/// the CDF is non-decreasing, so each slot's count starts where the last one's ended.
fn fill_guide(cdf: &[f32], guide: &mut [u32]) {
    let g = guide.len() - 1;
    debug_assert!(g.is_power_of_two() && g <= 1 << 24);
    let mut count = 0;
    for (k, out) in guide.iter_mut().enumerate() {
        let e = k as f32 / g as f32;
        while count < cdf.len() && cdf[count] <= e {
            count += 1;
        }
        *out = count as u32;
    }
}

/// [`sample_cdf`] with the CDF's guide table from [`build_guide`]: exactly the same interval
/// and remapped `u`, the bisection confined to one slot. With `k = ⌊u g⌋` (exact: `g` is a
/// power of two), `k/g <= u < (k+1)/g`, so the count of entries `<= u` lies between the
/// slot's two guide entries.
#[inline]
fn sample_cdf_guided(cdf: &[f32], guide: &[u32], u: f32) -> (usize, f32) {
    if guide.len() < 2 {
        return sample_cdf(cdf, u);
    }
    let g = guide.len() - 1;
    let k = ((u * g as f32) as usize).min(g - 1);
    let (lo, hi) = (guide[k] as usize, guide[k + 1] as usize);
    interval_of(cdf, lo + cdf[lo..hi].partition_point(|&c| c <= u), u)
}

/// A piecewise-constant 1D distribution over `n` equal intervals of [0, 1).
#[derive(Clone, Debug)]
pub struct Distribution1D {
    /// Normalised pmf.
    func: Vec<f32>,
    cdf: Vec<f32>,
    /// The CDF's guide table (empty for a short CDF).
    guide: Vec<u32>,
    sum: f64,
}

impl Distribution1D {
    /// Builds the distribution of `weights` (at least one entry).
    pub fn new(weights: &[f32]) -> Self {
        assert!(!weights.is_empty(), "Distribution1D needs at least one weight");
        let mut func = weights.to_vec();
        let mut cdf = vec![0.0; func.len() + 1];
        let sum = build_cdf(&mut func, &mut cdf);
        // About one CDF entry per slot.
        let guide = build_guide(&cdf, func.len().next_power_of_two().min(1 << 16));
        Distribution1D { func, cdf, guide, sum }
    }

    /// Number of intervals.
    pub fn len(&self) -> usize {
        self.func.len()
    }

    /// Always false (a distribution has at least one interval); see `is_zero`.
    pub fn is_empty(&self) -> bool {
        self.func.is_empty()
    }

    /// True when every weight is 0: sampling then reports nothing to sample.
    pub(crate) fn is_zero(&self) -> bool {
        self.sum <= 0.0
    }

    /// Sum of the (sanitised) weights.
    pub fn sum(&self) -> f64 {
        self.sum
    }

    /// Probability of choosing interval `i`: `w_i / Σ w`.
    #[inline]
    pub fn pmf(&self, i: usize) -> f32 {
        self.func[i]
    }

    /// Chooses an interval with probability `pmf(i)`.
    #[inline]
    pub(crate) fn sample_discrete(&self, u: f32) -> DiscreteSample {
        let (index, u_remapped) = sample_cdf_guided(&self.cdf, &self.guide, u);
        DiscreteSample { index, pmf: self.pmf(index), u_remapped }
    }

    /// Samples `x` in [0, 1) with density `pdf(x) = n · pmf(⌊x n⌋)`.
    #[inline]
    #[cfg(test)]
    pub(crate) fn sample_continuous(&self, u: f32) -> ContinuousSample {
        let (i, r) = sample_cdf_guided(&self.cdf, &self.guide, u);
        let n = self.len() as f32;
        ContinuousSample { x: ((i as f32 + r) / n).min(ONE_MINUS_EPSILON), pdf: self.pmf(i) * n, index: i }
    }

    /// Density of [`Self::sample_continuous`] at `x`.
    #[inline]
    #[cfg(test)]
    pub(crate) fn pdf_continuous(&self, x: f32) -> f32 {
        let n = self.len();
        let i = ((x * n as f32) as usize).min(n - 1);
        self.pmf(i) * n as f32
    }
}

/// A piecewise-constant 2D distribution on an `nu × nv` grid (`nu` columns, `nv` rows):
/// marginal over rows, conditional over the columns of a row, stored flat.
#[derive(Clone, Debug)]
pub struct Distribution2D {
    nu: usize,
    nv: usize,
    /// Normalised joint pmf of every cell.
    pmf: Vec<f32>,
    cond_cdf: Vec<f32>,
    /// The guide tables of the conditional CDFs, `row_guide + 1` entries per row (none when
    /// the rows are short).
    cond_guide: Vec<u32>,
    row_guide: usize,
    marginal: Distribution1D,
}

impl Distribution2D {
    /// Builds from `weights[row * nu + col]`.
    pub fn new(weights: &[f32], nu: usize, nv: usize) -> Self {
        Self::from_weights(weights.to_vec(), nu, nv)
    }

    /// Builds from owned `weights[row * nu + col]`, reusing the buffer for the pmf. Rows are
    /// built in parallel.
    pub(crate) fn from_weights(mut pmf: Vec<f32>, nu: usize, nv: usize) -> Self {
        use rayon::prelude::*;
        assert!(nu > 0 && nv > 0 && pmf.len() == nu * nv, "Distribution2D: bad shape");
        let mut cond_cdf = vec![0.0; nv * (nu + 1)];
        let row_sums: Vec<f32> = pmf
            .par_chunks_mut(nu)
            .zip(cond_cdf.par_chunks_mut(nu + 1))
            .map(|(row, cdf)| build_cdf(row, cdf) as f32)
            .collect();
        let marginal = Distribution1D::new(&row_sums);
        // Joint pmf = marginal(row) · conditional(col | row).
        pmf.par_chunks_mut(nu).enumerate().for_each(|(v, row)| {
            let m = marginal.pmf(v);
            for p in row {
                *p *= m;
            }
        });
        // About four CDF entries per slot (a row's guide a quarter of its CDF's size), at most
        // 256 slots (a 6×4096² cube's rows: 16 entries per slot, guides 6% of the CDFs).
        let row_guide = (nu.next_power_of_two() / 4).clamp(16, 1 << 8);
        let mut cond_guide: Vec<u32> = Vec::new();
        if !is_short(nu + 1) {
            cond_guide = vec![0; nv * (row_guide + 1)];
            cond_guide
                .par_chunks_mut(row_guide + 1)
                .zip(cond_cdf.par_chunks(nu + 1))
                .for_each(|(guide, cdf)| fill_guide(cdf, guide));
        }
        Distribution2D { nu, nv, pmf, cond_cdf, cond_guide, row_guide, marginal }
    }

    /// Grid height (rows).
    pub fn nv(&self) -> usize {
        self.nv
    }

    /// True when every weight is 0.
    pub(crate) fn is_zero(&self) -> bool {
        self.marginal.is_zero()
    }

    /// Sum of all weights.
    pub fn sum(&self) -> f64 {
        self.marginal.sum()
    }

    /// Probability of cell `(col, row)`: `w / Σ w`.
    #[inline]
    pub fn pmf(&self, col: usize, row: usize) -> f32 {
        self.pmf[row * self.nu + col]
    }

    /// Starts loading the pmf of cell `(col, row)` (a cache hint; any indices are safe).
    #[inline]
    pub(crate) fn prefetch_pmf(&self, col: usize, row: usize) {
        crate::mem::prefetch(self.pmf.as_ptr().wrapping_add(row * self.nu + col));
    }

    /// Chooses a cell with probability `pmf(col, row)`.
    #[inline]
    pub(crate) fn sample_discrete(&self, u: Vec2) -> CellSample {
        let c = self.sample_cell(u);
        CellSample { col: c.col, row: c.row, pmf: self.pmf(c.col, c.row), u_remapped: c.u_remapped }
    }

    /// [`Self::sample_discrete`] without reading the cell's pmf (a cache miss on large grids,
    /// wasted when the caller does not need it).
    #[inline]
    pub(crate) fn sample_cell(&self, u: Vec2) -> Cell {
        let (row, ry) = sample_cdf_guided(&self.marginal.cdf, &self.marginal.guide, u.y);
        let cdf = &self.cond_cdf[row * (self.nu + 1)..(row + 1) * (self.nu + 1)];
        let g = self.row_guide + 1;
        let guide = self.cond_guide.get(row * g..(row + 1) * g).unwrap_or(&[]);
        // A row of zero weight has a zero-width interval in the marginal CDF, which the search
        // never picks (`sample_cdf`), unless every weight is 0: only then is the conditional
        // CDF of the chosen row that of no function.
        let (col, rx) = if self.is_zero() { (0, u.x) } else { sample_cdf_guided(cdf, guide, u.x) };
        Cell { col, row, u_remapped: Vec2::new(rx, ry) }
    }
}

/// An interval chosen from a 1D distribution (or a bin from an alias table).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiscreteSample {
    /// The interval.
    pub index: usize,
    /// Its probability.
    pub pmf: f32,
    /// The random number, rescaled to [0, 1) within the interval: free for another use.
    pub u_remapped: f32,
}

/// A point of [0, 1) from a 1D distribution's piecewise-constant density.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContinuousSample {
    /// The point.
    pub x: f32,
    /// Its density.
    pub pdf: f32,
    /// The interval it lies in.
    pub index: usize,
}

/// A cell chosen from a 2D distribution, without its probability (`Distribution2D::sample_cell`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cell {
    /// Column.
    pub col: usize,
    /// Row.
    pub row: usize,
    /// The random numbers, rescaled to [0, 1)² within the cell.
    pub u_remapped: Vec2,
}

/// A cell chosen from a 2D distribution, with its probability.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CellSample {
    /// Column.
    pub col: usize,
    /// Row.
    pub row: usize,
    /// Its probability.
    pub pmf: f32,
    /// The random numbers, rescaled to [0, 1)² within the cell.
    pub u_remapped: Vec2,
}

/// A point of [0, 1)² from a 2D distribution's piecewise-constant density.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointSample {
    /// The point.
    pub uv: Vec2,
    /// Its density.
    pub pdf: f32,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2::chi2_discrete;
    use crate::sampling::rng::Rng;

    #[test]
    fn subnormal_weights_give_a_finite_normalised_distribution() {
        // 1 / Σw overflows f32 here; the pmf must still be finite and sum to 1.
        let w = [1e-41f32, 3e-41, 0.0, 2e-41];
        let d = Distribution1D::new(&w);
        let total: f64 = (0..w.len()).map(|i| d.pmf(i) as f64).sum();
        assert!((0..w.len()).all(|i| d.pmf(i).is_finite()), "{:?}", (0..w.len()).map(|i| d.pmf(i)).collect::<Vec<_>>());
        assert!((total - 1.0).abs() < 1e-3, "Σ pmf = {total}");
        let DiscreteSample { index: i, pmf: p, .. } = d.sample_discrete(0.5);
        assert!(i == 1 && p.is_finite() && p > 0.0, "{i} {p}");
    }

    #[test]
    fn short_cdfs_are_searched_like_long_ones() {
        // The linear count used up to SHORT_CDF entries must find the interval bisection finds,
        // also on flat runs (zero weights) and at the CDF's exact values; and no u < 1 may land
        // in a zero-weight interval, trailing ones included (n = 8 ends with one).
        let mut rng = Rng::new(7);
        for n in [1, 2, 3, 8, 9, 64, SHORT_CDF - 1] {
            let w: Vec<f32> = (0..n).map(|i| if i % 3 == 1 { 0.0 } else { rng.next_f32() }).collect();
            let d = Distribution1D::new(&w);
            let mut us: Vec<f32> = d.cdf.clone();
            us.extend((0..200).map(|_| rng.next_f32()));
            for u in us.into_iter().filter(|u| *u < 1.0) {
                let i = d.cdf.partition_point(|&c| c <= u).saturating_sub(1).min(n - 1);
                assert_eq!(sample_cdf(&d.cdf, u).0, i, "n = {n}, u = {u}");
                assert!(d.pmf(i) > 0.0, "n = {n}, u = {u}: chose a zero-weight interval");
            }
        }
    }

    #[test]
    fn guided_searches_find_what_bisection_finds() {
        // Long CDFs with flat runs (zero weights, a trailing one too) and steep steps: the
        // guided search must give the plain search's interval and remapped u to the bit, at
        // random u, at the CDF's own values, at the slots' edges k/g and just below them.
        let mut rng = Rng::new(13);
        for n in [SHORT_CDF, SHORT_CDF + 1, 100, 257, 1000, 1537] {
            let w: Vec<f32> = (0..n)
                .map(|i| match i % 7 {
                    0 | 3 => 0.0,
                    5 => 100.0 * rng.next_f32(),
                    _ => rng.next_f32(),
                })
                .collect();
            let d = Distribution1D::new(&w);
            for g in [16, 64, n.next_power_of_two()] {
                let guide = build_guide(&d.cdf, g);
                assert!(!guide.is_empty() && guide.len() == g + 1, "n = {n}");
                let mut us: Vec<f32> = d.cdf.clone();
                for k in 0..g {
                    let e = k as f32 / g as f32;
                    us.extend([e, f32::from_bits(e.to_bits().saturating_sub(1))]);
                }
                us.extend((0..2000).map(|_| rng.next_f32()));
                for u in us.into_iter().filter(|u| (0.0..1.0).contains(u)) {
                    let (a, b) = (sample_cdf(&d.cdf, u), sample_cdf_guided(&d.cdf, &guide, u));
                    assert_eq!((a.0, a.1.to_bits()), (b.0, b.1.to_bits()), "n = {n}, g = {g}, u = {u}");
                }
            }
        }
        // And through the 2D distribution's rows (257 columns: guided) against bisection.
        let (nu, nv) = (256, 12);
        let w: Vec<f32> = (0..nu * nv).map(|i| if i % 5 == 0 { 0.0 } else { rng.next_f32() }).collect();
        let d = Distribution2D::new(&w, nu, nv);
        assert_eq!(d.cond_guide.len(), nv * (d.row_guide + 1));
        for _ in 0..5000 {
            let u = rng.next_vec2();
            let (row, ry) = sample_cdf(&d.marginal.cdf, u.y);
            let (col, rx) = sample_cdf(&d.cond_cdf[row * (nu + 1)..(row + 1) * (nu + 1)], u.x);
            let Cell { col: c, row: r, u_remapped: rem } = d.sample_cell(u);
            assert_eq!((c, r, rem.x.to_bits(), rem.y.to_bits()), (col, row, rx.to_bits(), ry.to_bits()));
        }
    }

    #[test]
    fn discrete_1d_matches_weights() {
        let w = [0.0, 1.0, 3.0, 0.0, 6.0, f32::NAN, -2.0, 0.5];
        let d = Distribution1D::new(&w);
        let probs: Vec<f64> = (0..w.len()).map(|i| d.pmf(i) as f64).collect();
        assert!((probs.iter().sum::<f64>() - 1.0).abs() < 1e-6);
        assert_eq!(d.pmf(5), 0.0);
        assert_eq!(d.pmf(6), 0.0);
        let mut rng = Rng::new(1);
        let mut counts = vec![0u64; w.len()];
        for _ in 0..500_000 {
            let DiscreteSample { index: i, pmf: p, u_remapped: r } = d.sample_discrete(rng.next_f32());
            assert!(p > 0.0 && (0.0..1.0).contains(&r));
            counts[i] += 1;
        }
        let res = chi2_discrete(&counts, &probs);
        assert!(res.p_value > crate::sampling::chi2::SIGNIFICANCE, "{res:?}");
    }

    #[test]
    fn continuous_pdf_matches_and_remap_is_uniform() {
        let d = Distribution1D::new(&[1.0, 2.0, 0.0, 5.0]);
        let mut rng = Rng::new(2);
        let mut rem = vec![0u64; 10];
        for _ in 0..100_000 {
            let ContinuousSample { x, pdf, .. } = d.sample_continuous(rng.next_f32());
            assert!((pdf - d.pdf_continuous(x)).abs() < 1e-6);
            let r = d.sample_discrete(rng.next_f32()).u_remapped;
            rem[(r * 10.0) as usize] += 1;
        }
        let res = chi2_discrete(&rem, &[0.1; 10]);
        assert!(res.p_value > crate::sampling::chi2::SIGNIFICANCE, "remapped u is not uniform: {res:?}");
    }

    #[test]
    fn zero_function_is_reported() {
        let d = Distribution1D::new(&[0.0, 0.0]);
        assert!(d.is_zero());
        assert_eq!(d.pmf(0), 0.0);
        let d2 = Distribution2D::new(&[0.0; 6], 3, 2);
        assert!(d2.is_zero());
    }

    #[test]
    fn zero_rows_are_never_chosen() {
        // Rows 0, 2, 3 and 5 of 6 weigh nothing (row 5 trailing): the conditional search must
        // never run in them, since sampling no longer checks a row's sum (only the all-zero
        // distribution's), and u at the CDF's own values must not slip into them either.
        let (nu, nv) = (3, 6);
        let w: Vec<f32> =
            (0..nu * nv).map(|i| if [1, 4].contains(&(i / nu)) { 1.0 + (i % nu) as f32 } else { 0.0 }).collect();
        let d = Distribution2D::new(&w, nu, nv);
        let mut rng = Rng::new(5);
        let mut us: Vec<f32> = d.marginal.cdf.iter().copied().filter(|&c| c < 1.0).collect();
        us.extend((0..20_000).map(|_| rng.next_f32()));
        for (k, uy) in us.into_iter().enumerate() {
            let Cell { col: c, row: r, .. } = d.sample_cell(Vec2::new(rng.next_f32(), uy));
            assert!(d.pmf(c, r) > 0.0, "sample {k}: u.y = {uy} chose ({c}, {r})");
        }
    }

    #[test]
    fn two_d_matches_weights() {
        let (nu, nv) = (5, 4);
        let w: Vec<f32> = (0..nu * nv).map(|i| ((i * 7) % 5) as f32).collect();
        let d = Distribution2D::new(&w, nu, nv);
        let total: f32 = w.iter().sum();
        let probs: Vec<f64> = w.iter().map(|&x| (x / total) as f64).collect();
        let mut counts = vec![0u64; nu * nv];
        let mut rng = Rng::new(3);
        for _ in 0..500_000 {
            let CellSample { col: c, row: r, pmf: p, .. } = d.sample_discrete(rng.next_vec2());
            assert!((p - d.pmf(c, r)).abs() < 1e-7 && p > 0.0);
            counts[r * nu + c] += 1;
        }
        let res = chi2_discrete(&counts, &probs);
        assert!(res.p_value > crate::sampling::chi2::SIGNIFICANCE, "{res:?}");
    }
}
