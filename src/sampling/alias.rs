//! Alias tables (Walker 1977; Vose 1991, "A linear algorithm for generating random numbers
//! with a given distribution"): O(1) discrete sampling, 1D and 2D (marginal × conditional).

use super::distrib::DiscreteSample;
use super::rng::ONE_MINUS_EPSILON;

#[derive(Clone, Copy, Debug, Default)]
struct Bin {
    /// Probability of keeping this bin rather than its alias.
    q: f32,
    /// The alias bin.
    alias: u32,
    /// The bin's own probability.
    pmf: f32,
}

/// A discrete distribution sampled in constant time.
#[derive(Clone, Debug)]
pub struct AliasTable {
    bins: Vec<Bin>,
    sum: f64,
}

impl AliasTable {
    /// Builds the table of `weights` (non-finite and negative weights count as 0).
    pub fn new(weights: &[f32]) -> Self {
        let n = weights.len();
        assert!(n > 0, "AliasTable needs at least one weight");
        let w: Vec<f64> = weights.iter().map(|&x| if x.is_finite() && x > 0.0 { x as f64 } else { 0.0 }).collect();
        let sum: f64 = w.iter().sum();
        let mut bins = vec![Bin::default(); n];
        if sum <= 0.0 {
            for (i, b) in bins.iter_mut().enumerate() {
                *b = Bin { q: 1.0, alias: i as u32, pmf: 0.0 };
            }
            return AliasTable { bins, sum };
        }
        let mut scaled: Vec<f64> = w.iter().map(|&x| x * n as f64 / sum).collect();
        let (mut small, mut large): (Vec<usize>, Vec<usize>) = (Vec::new(), Vec::new());
        for (i, &p) in scaled.iter().enumerate() {
            bins[i].pmf = (w[i] / sum) as f32;
            if p < 1.0 {
                small.push(i)
            } else {
                large.push(i)
            }
        }
        while let (Some(&s), Some(&l)) = (small.last(), large.last()) {
            small.pop();
            bins[s].q = scaled[s] as f32;
            bins[s].alias = l as u32;
            scaled[l] = (scaled[l] + scaled[s]) - 1.0;
            if scaled[l] < 1.0 {
                large.pop();
                small.push(l);
            }
        }
        for i in large.into_iter().chain(small) {
            bins[i].q = 1.0;
            bins[i].alias = i as u32;
        }
        AliasTable { bins, sum }
    }

    /// Number of bins.
    pub fn len(&self) -> usize {
        self.bins.len()
    }

    /// Always false (a table has at least one bin); see `is_zero`.
    pub fn is_empty(&self) -> bool {
        self.bins.is_empty()
    }

    /// True when every weight is 0.
    pub(crate) fn is_zero(&self) -> bool {
        self.sum <= 0.0
    }

    /// Sum of the weights.
    pub fn sum(&self) -> f64 {
        self.sum
    }

    /// Probability of bin `i`.
    #[inline]
    pub fn pmf(&self, i: usize) -> f32 {
        self.bins[i].pmf
    }

    /// Chooses a bin with probability `pmf(i)`.
    #[inline]
    pub fn sample(&self, u: f32) -> DiscreteSample {
        let n = self.bins.len();
        let x = u * n as f32;
        let i = (x as usize).min(n - 1);
        let f = (x - i as f32).clamp(0.0, ONE_MINUS_EPSILON);
        let b = self.bins[i];
        if f < b.q {
            DiscreteSample { index: i, pmf: b.pmf, u_remapped: (f / b.q).min(ONE_MINUS_EPSILON) }
        } else {
            let a = b.alias as usize;
            let u_remapped = ((f - b.q) / (1.0 - b.q)).clamp(0.0, ONE_MINUS_EPSILON);
            DiscreteSample { index: a, pmf: self.bins[a].pmf, u_remapped }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2::chi2_discrete;
    use crate::sampling::rng::Rng;

    #[test]
    fn alias_matches_weights() {
        let w = [0.0, 1.0, 3.0, 0.0, 6.0, 0.25, 0.0, 2.0, f32::INFINITY];
        let t = AliasTable::new(&w);
        let total: f32 = w.iter().filter(|x| x.is_finite()).sum();
        let probs: Vec<f64> = w.iter().map(|&x| if x.is_finite() { (x / total) as f64 } else { 0.0 }).collect();
        let mut counts = vec![0u64; w.len()];
        let mut rem = vec![0u64; 8];
        let mut rng = Rng::new(9);
        for _ in 0..500_000 {
            let DiscreteSample { index: i, pmf: p, u_remapped: r } = t.sample(rng.next_f32());
            assert!((p as f64 - probs[i]).abs() < 1e-6 && p > 0.0);
            counts[i] += 1;
            rem[(r * 8.0) as usize] += 1;
        }
        assert!(chi2_discrete(&counts, &probs).p_value > crate::sampling::chi2::SIGNIFICANCE);
        assert!(
            chi2_discrete(&rem, &[0.125; 8]).p_value > crate::sampling::chi2::SIGNIFICANCE,
            "remapped u not uniform"
        );
    }
}
