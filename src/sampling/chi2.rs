//! Chi-square goodness-of-fit tests for sampling routines, in the style of Mitsuba 3's
//! `chi2` test suite: draw many samples, histogram them on a spherical grid, compare with the
//! pdf integrated over each cell, pool cells whose expected count is below 5, and turn the
//! statistic into a p-value with the regularised incomplete gamma function.

use super::rng::Rng;
use glam::{Vec2, Vec3};
use std::f64::consts::PI;

/// The chance that any of the suite's chi-square tests of a correct sampler fails: 1%.
pub const FAMILY_SIGNIFICANCE: f64 = 0.01;

/// The chi-square tests of samplers the suite runs, at most (counted: 171, negative controls
/// included, most of them in loops over parameters).
pub const SUITE_TESTS: u32 = 171;

/// The level each test uses: a sampler passes when p > this. Šidák's correction of
/// [`FAMILY_SIGNIFICANCE`] over [`SUITE_TESTS`] independent tests, `1 − (1 − 0.01)^(1/171)` =
/// 5.88e-5, so that the whole suite false-alarms with probability 1% (as Mitsuba 3's tests
/// correct theirs), not each test.
pub const SIGNIFICANCE: f64 = 5.8772e-5;

/// The outcome of a chi-square test.
#[derive(Clone, Debug)]
pub struct Chi2Result {
    /// The chi-square statistic.
    pub chi2: f64,
    /// Degrees of freedom.
    pub dof: usize,
    /// Probability of a statistic at least this large if the sampler matches the pdf.
    pub p_value: f64,
    /// Samples that landed in cells where the pdf integrates to 0 (a sure failure).
    pub impossible: u64,
}

/// ln Γ(x) by the Lanczos approximation (g = 7, n = 9; accurate to ~1e-15 for x > 0).
fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + 7.5;
    for (i, &c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// The regularised upper incomplete gamma function Q(a, x) (series for x < a + 1, Lentz's
/// continued fraction otherwise; Numerical Recipes §6.2).
pub(crate) fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let lg = ln_gamma(a);
    if x < a + 1.0 {
        let (mut ap, mut sum, mut del) = (a, 1.0 / a, 1.0 / a);
        for _ in 0..10_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        1.0 - sum * (-x + a * x.ln() - lg).exp()
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-15 {
                break;
            }
        }
        (-x + a * x.ln() - lg).exp() * h
    }
}

/// Chi-square test of observed counts against expected probabilities (same length).
/// Cells with an expected count below 5 are pooled into one.
pub fn chi2_discrete(observed: &[u64], probs: &[f64]) -> Chi2Result {
    let n: u64 = observed.iter().sum();
    let expected: Vec<f64> = probs.iter().map(|p| p * n as f64).collect();
    chi2_counts(observed, &expected)
}

fn chi2_counts(observed: &[u64], expected: &[f64]) -> Chi2Result {
    let mut idx: Vec<usize> = (0..observed.len()).collect();
    idx.sort_by(|&a, &b| expected[a].total_cmp(&expected[b]));
    let (mut chi2, mut dof) = (0.0, 0usize);
    let (mut pool_e, mut pool_o) = (0.0, 0.0);
    let mut impossible = 0;
    for &i in &idx {
        let (e, o) = (expected[i], observed[i] as f64);
        if e <= 0.0 {
            impossible += observed[i];
            continue;
        }
        if e < 5.0 || pool_e > 0.0 && pool_e < 5.0 {
            pool_e += e;
            pool_o += o;
            if pool_e >= 5.0 {
                chi2 += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
                dof += 1;
                pool_e = 0.0;
                pool_o = 0.0;
            }
            continue;
        }
        chi2 += (o - e) * (o - e) / e;
        dof += 1;
    }
    if pool_e > 0.0 {
        chi2 += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
        dof += 1;
    }
    let dof = dof.saturating_sub(1).max(1);
    let p_value = if impossible > 0 { 0.0 } else { gamma_q(dof as f64 / 2.0, chi2 / 2.0) };
    Chi2Result { chi2, dof, p_value, impossible }
}

/// The partition of the sphere a [`Chi2Test`] histograms on.
#[derive(Clone, Debug)]
enum Grid {
    /// `theta` bins uniform in θ = acos(z') times `phi` bins in φ = atan2(y', x'), in `frame`.
    Spherical { theta: usize, phi: usize, frame: glam::Mat3 },
    /// `res × res` cells uniform in the face coordinates of each of the six cube faces
    /// (`probe::mapping`'s frames). Cells that subdivide a cube map's texels put every texel
    /// edge on a cell edge, so a pdf that jumps from texel to texel is integrated accurately.
    Cube { res: usize },
}

/// A chi-square test on a spherical grid (Mitsuba 3 style): θ/φ cells for pdfs that are
/// smooth, or cube-face cells for pdfs defined on cube-map texels. The pdf is integrated over
/// each cell with a `quad × quad` midpoint rule in a parameterisation where the cell is a
/// rectangle: (cos θ, φ), where the solid-angle measure is flat, or face coordinates (a, b),
/// weighted by the Jacobian `1 / (1 + a² + b²)^{3/2}`.
#[derive(Clone, Debug)]
pub struct Chi2Test {
    grid: Grid,
    quad: usize,
}

impl Chi2Test {
    /// A θ/φ grid with its pole along +Z and 8×8 quadrature per cell.
    pub fn new(theta_bins: usize, phi_bins: usize) -> Self {
        Chi2Test { grid: Grid::Spherical { theta: theta_bins, phi: phi_bins, frame: glam::Mat3::IDENTITY }, quad: 8 }
    }

    /// A cube-face grid of `6 · res²` cells with 8×8 quadrature per cell.
    pub fn cube(res: usize) -> Self {
        Chi2Test { grid: Grid::Cube { res }, quad: 8 }
    }

    /// Sets the quadrature resolution per cell.
    pub fn quadrature(mut self, quad: usize) -> Self {
        self.quad = quad;
        self
    }

    fn cells(&self) -> usize {
        match self.grid {
            Grid::Spherical { theta, phi, .. } => theta * phi,
            Grid::Cube { res } => 6 * res * res,
        }
    }

    fn cell_of(&self, d: Vec3) -> usize {
        match self.grid {
            Grid::Spherical { theta, phi, frame } => {
                let l = frame.transpose() * d;
                let t = (l.z.clamp(-1.0, 1.0) as f64).acos();
                let ti = ((t / PI * theta as f64) as usize).min(theta - 1);
                let p = (l.y as f64).atan2(l.x as f64) + PI;
                let pi_ = ((p / (2.0 * PI) * phi as f64) as usize).min(phi - 1);
                ti * phi + pi_
            }
            Grid::Cube { res } => {
                let (f, a, b) = crate::cube::cube_dir_to_face(d);
                let (i, j) = (crate::cube::texel_coord(a, res), crate::cube::texel_coord(b, res));
                (f * res + j) * res + i
            }
        }
    }

    /// The probability of each cell under `pdf` (solid-angle density).
    pub fn expected_probs(&self, pdf: &(impl Fn(Vec3) -> f32 + Sync)) -> Vec<f64> {
        use rayon::prelude::*;
        let q = self.quad;
        let grid = self.grid.clone();
        (0..self.cells())
            .into_par_iter()
            .map(|cell| match grid {
                Grid::Spherical { theta, phi, frame } => {
                    let (ti, pi_) = (cell / phi, cell % phi);
                    let t0 = ti as f64 / theta as f64 * PI;
                    let t1 = (ti + 1) as f64 / theta as f64 * PI;
                    let (z0, z1) = (t0.cos(), t1.cos());
                    let p0 = pi_ as f64 / phi as f64 * 2.0 * PI - PI;
                    let dp = 2.0 * PI / phi as f64;
                    let mut acc = 0.0;
                    for i in 0..q {
                        let z = z0 + (z1 - z0) * (i as f64 + 0.5) / q as f64;
                        let r = (1.0 - z * z).max(0.0).sqrt();
                        for j in 0..q {
                            let ph = p0 + dp * (j as f64 + 0.5) / q as f64;
                            let l = Vec3::new((r * ph.cos()) as f32, (r * ph.sin()) as f32, z as f32);
                            acc += pdf(frame * l) as f64;
                        }
                    }
                    acc * (z0 - z1).abs() * dp / (q * q) as f64
                }
                Grid::Cube { res } => {
                    let (f, r) = (cell / (res * res), cell % (res * res));
                    let (ci, cj) = (r % res, r / res);
                    let h = 2.0 / (res * q) as f64;
                    let mut acc = 0.0;
                    for j in 0..q {
                        for i in 0..q {
                            let a = -1.0 + ((ci * q + i) as f64 + 0.5) * h;
                            let b = -1.0 + ((cj * q + j) as f64 + 0.5) * h;
                            let d = crate::cube::cube_face_to_dir(f, a as f32, b as f32).normalize();
                            let jac = crate::cube::cube_jacobian_f64(a, b);
                            acc += pdf(d) as f64 * jac;
                        }
                    }
                    acc * h * h
                }
            })
            .collect()
    }

    /// Runs the test: `n` samples of `sample` (which gets uniform points of [0,1)² from a
    /// generator seeded with `seed`; `None` is a failed sample) against `pdf`.
    pub fn run(
        &self,
        n: usize,
        seed: u64,
        mut sample: impl FnMut(Vec2) -> Option<Vec3>,
        pdf: impl Fn(Vec3) -> f32 + Sync,
    ) -> Chi2Result {
        let cells = self.cells();
        let mut counts = vec![0u64; cells + 1];
        let mut rng = Rng::new(seed);
        for _ in 0..n {
            match sample(rng.next_vec2()) {
                Some(d) if d.is_finite() => counts[self.cell_of(d)] += 1,
                _ => counts[cells] += 1,
            }
        }
        let mut probs = self.expected_probs(&pdf);
        let total: f64 = probs.iter().sum();
        probs.push((1.0 - total).max(0.0));
        let expected: Vec<f64> = probs.iter().map(|p| p * n as f64).collect();
        chi2_counts(&counts, &expected)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_q_known_values() {
        // Q(1, x) = e^{-x}; chi-square with 2 dof at 5.991 has p = 0.05; with 10 dof at 23.209, p = 0.01.
        assert!((gamma_q(1.0, 2.0) - (-2.0f64).exp()).abs() < 1e-12);
        assert!((gamma_q(1.0, 5.991 / 2.0) - 0.05).abs() < 1e-4);
        assert!((gamma_q(5.0, 23.209 / 2.0) - 0.01).abs() < 1e-4);
        assert!((gamma_q(50.0, 50.0) - 0.4811).abs() < 1e-3);
    }

    #[test]
    fn the_level_is_sidaks_correction() {
        let want = 1.0 - (1.0 - FAMILY_SIGNIFICANCE).powf(1.0 / SUITE_TESTS as f64);
        assert!((SIGNIFICANCE / want - 1.0).abs() < 1e-4, "{want}");
    }

    #[test]
    fn discrete_test_rejects_bias() {
        let counts = [5200u64, 4800];
        assert!(chi2_discrete(&counts, &[0.5, 0.5]).p_value < 1e-4);
        let counts = [5030u64, 4970];
        assert!(chi2_discrete(&counts, &[0.5, 0.5]).p_value > 0.5);
    }
}
