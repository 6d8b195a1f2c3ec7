//! What the comparison's figures show, in a few sentences: which strategy wins at equal
//! samples and at equal time and by what factor, which are heavy-tailed and what that means,
//! whether the reference could be trusted, and whether any strategy is biased. The sentences
//! open `report.md` and are `summary` in `report.json`; each is made from the fields beside it.

use super::stats::{self, BIAS_Z, REFERENCE_MARGIN, TAIL_FRACTION};
use super::StrategyReport;

/// The comparison's conclusions.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Conclusions {
    /// The reference's own relative MSE, or `None` when unknown (a single given image).
    pub reference_rel_mse: Option<f64>,
    /// Whether the reference is good enough to rank the strategies: its relMSE is known and
    /// under [`REFERENCE_MARGIN`] of the best strategy's robust relMSE.
    pub reference_ok: bool,
    /// Strategies at equal samples, best first, by the median over seeds of the robust relMSE.
    pub ranking: Vec<String>,
    /// The same at equal time, when measured.
    pub ranking_equal_time: Option<Vec<String>>,
    /// The sentences.
    pub summary: Vec<String>,
}

/// Strategies ordered best first by `rel_mse_robust` (ties: by name, for a stable order).
pub fn rank(reports: &[StrategyReport]) -> Vec<&StrategyReport> {
    let mut v: Vec<&StrategyReport> = reports.iter().collect();
    v.sort_by(|a, b| a.rel_mse_robust.total_cmp(&b.rel_mse_robust).then_with(|| a.strategy.cmp(&b.strategy)));
    v
}

/// `1.23×` style factor with its interval, and a note when the interval holds 1.
fn factor(best: &StrategyReport, other: &StrategyReport) -> String {
    match stats::ratio(&best.rel_mse_per_seed, &other.rel_mse_per_seed) {
        Some((r, [lo, hi])) if lo <= 1.0 => {
            format!("{r:.2}× (95% interval {lo:.2}–{hi:.2}×, so these seeds cannot tell the two apart)")
        }
        Some((r, [lo, hi])) => format!("{r:.2}× (95% interval {lo:.2}–{hi:.2}×)"),
        None => format!("{:.2}× (one seed: no interval)", other.rel_mse / best.rel_mse.max(1e-300)),
    }
}

/// The sentence on who wins under one budget.
fn winner(reports: &[StrategyReport], what: &str) -> Option<String> {
    let r = rank(reports);
    let best = r.first()?;
    let mut s = format!(
        "At {what}, {} has the lowest error (robust relative MSE {:.3e}, median of {} seeds)",
        best.strategy, best.rel_mse_robust, best.seeds
    );
    if let Some(second) = r.get(1) {
        s.push_str(&format!(
            ": the relative MSE of {}, next, is {} that of {}",
            second.strategy,
            factor(best, second),
            best.strategy
        ));
    }
    if r.len() > 2 {
        let worst = r[r.len() - 1];
        s.push_str(&format!(", and that of {}, last, {}", worst.strategy, factor(best, worst)));
    }
    s.push('.');
    Some(s)
}

/// The sentence on heavy tails.
fn tails(reports: &[StrategyReport]) -> String {
    let heavy: Vec<String> = reports
        .iter()
        .filter(|r| r.heavy_tailed)
        .map(|r| format!("{} ({:.0}%)", r.strategy, 100.0 * r.tail_share))
        .collect();
    let pct = 100.0 * TAIL_FRACTION;
    if heavy.is_empty() {
        let most = reports.iter().map(|r| r.tail_share).fold(0.0, f64::max);
        return format!(
            "No strategy is heavy-tailed here: the worst {pct}% of pixels carry at most {:.0}% of any strategy's squared error.",
            100.0 * most
        );
    }
    format!(
        "Heavy-tailed here, with the share of their squared error in the worst {pct}% of pixels: {}. A few fireflies carry their error, so one render's relative MSE can be far from another's and the mean over seeds is led by rare outliers; the ranking uses the median over seeds of the relative MSE with those pixels winsorised, which a single outlier cannot flip.",
        heavy.join(", ")
    )
}

/// The sentence on the reference.
fn reference(rel: Option<f64>, source: &str, best: Option<&StrategyReport>) -> (bool, String) {
    let Some(rel) = rel else {
        return (
            false,
            format!("The reference ({source}) is one image, so its own noise is unknown (give its second, independent half with --reference-b to measure it); the figures assume it is far less noisy than the strategies."),
        );
    };
    let Some(best) = best else { return (false, String::new()) };
    if rel < REFERENCE_MARGIN * best.rel_mse_robust {
        (
            true,
            format!(
                "The reference ({source}) has a relative MSE of about {rel:.2e}, measured from its two independent halves: under a quarter of the best strategy's ({:.2e}), so it can rank them.",
                best.rel_mse_robust
            ),
        )
    } else {
        (
            false,
            format!(
                "The reference ({source}) is too noisy to rank the strategies: its own relative MSE, about {rel:.2e} from its two halves, is not far below the best strategy's ({:.2e}), so these figures should not be trusted. Render it with more samples (--reference-spp).",
                best.rel_mse_robust
            ),
        )
    }
}

/// The sentence on bias.
fn biases(reports: &[StrategyReport], known: bool) -> String {
    if !known {
        return "Bias is not tested: the reference's noise is unknown.".into();
    }
    let biased: Vec<String> = reports
        .iter()
        .filter(|r| r.bias.significant)
        .map(|r| {
            format!(
                "{} ({:+.2e}; standard errors {:.1e} from its seeds and {:.1e} from the reference)",
                r.strategy,
                r.bias.bias,
                r.bias.se_estimate,
                r.bias.se_reference.unwrap_or(0.0)
            )
        })
        .collect();
    if biased.is_empty() {
        return format!("No strategy's mean image value differs from the reference's by more than {BIAS_Z} times their standard errors combined.");
    }
    format!(
        "The mean image value differs from the reference's by more than {BIAS_Z} times their standard errors combined for: {}. That is a bias, or light that the reference misses.",
        biased.join("; ")
    )
}

/// The conclusions of equal-sample reports `spp` (and equal-time reports `time`, possibly
/// empty) against a reference of relative MSE `reference_rel_mse` made as `source`.
pub fn conclude(
    spp: &[StrategyReport],
    time: &[StrategyReport],
    reference_rel_mse: Option<f64>,
    source: &str,
) -> Conclusions {
    let mut summary = Vec::new();
    let (ok, ref_sentence) = reference(reference_rel_mse, source, rank(spp).first().copied());
    if let Some(first) = spp.first() {
        summary.extend(winner(spp, &format!("equal samples ({} spp)", first.spp)));
    }
    if let Some(first) = time.first() {
        summary.extend(winner(time, &format!("equal time ({:.2} s per render)", first.time_s)));
    }
    summary.push(tails(spp));
    summary.push(ref_sentence);
    summary.push(biases(spp, reference_rel_mse.is_some()));
    summary.retain(|s| !s.is_empty());
    let names = |v: &[StrategyReport]| rank(v).iter().map(|r| r.strategy.clone()).collect::<Vec<_>>();
    Conclusions {
        reference_rel_mse,
        reference_ok: ok,
        ranking: names(spp),
        ranking_equal_time: (!time.is_empty()).then(|| names(time)),
        summary,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::compare::stats::Bias;

    /// A report with the given per-seed relMSEs, robust figure, tail share and bias flag.
    fn report(name: &str, per_seed: &[f64], tail: f64, biased: bool) -> StrategyReport {
        let s = stats::over_seeds(per_seed);
        StrategyReport {
            strategy: name.into(),
            budget: "spp".into(),
            spp: 8,
            seeds: per_seed.len(),
            rel_mse: s.mean,
            rel_mse_median: s.median,
            rel_mse_ci95: s.ci95,
            rel_mse_robust: s.median,
            rel_mse_per_seed: per_seed.to_vec(),
            tail_share: tail,
            heavy_tailed: tail > stats::HEAVY_TAIL_SHARE,
            rmse: 0.0,
            time_s: 1.0,
            samples_per_s: 1.0,
            efficiency: 1.0 / s.median,
            efficiency_ci95: None,
            mean: 0.5,
            reference_mean: 0.5,
            bias: Bias { bias: 0.1, se_estimate: 0.01, se_reference: Some(0.001), significant: biased },
            convergence: Vec::new(),
            slope: -1.0,
            slope_robust: -1.0,
            image: String::new(),
        }
    }

    /// The sentences follow the figures: the winner and its factor, the heavy-tailed ones,
    /// the reference's verdict and the biased strategy.
    #[test]
    fn sentences_state_the_figures() {
        let good = report("mis", &[1.0, 1.1, 0.9, 1.0], 0.02, false);
        let bad = report("uniform", &[10.0, 11.0, 9.0, 10.0], 0.4, true);
        let c = conclude(&[bad.clone(), good.clone()], &[], Some(0.01), "ref");
        assert_eq!(c.ranking, ["mis", "uniform"]);
        assert!(c.reference_ok);
        let (r, _) = stats::ratio(&good.rel_mse_per_seed, &bad.rel_mse_per_seed).unwrap();
        assert!((r - 10.0).abs() < 1e-9);
        assert!(c.summary[0].starts_with("At equal samples (8 spp), mis has the lowest error"), "{}", c.summary[0]);
        assert!(
            c.summary[0].contains("the relative MSE of uniform, next, is 10.00× (95% interval"),
            "{}",
            c.summary[0]
        );
        assert!(c.summary[1].contains("uniform (40%)") && !c.summary[1].contains("mis ("), "{}", c.summary[1]);
        assert!(c.summary[2].contains("so it can rank them"), "{}", c.summary[2]);
        assert!(c.summary[3].contains("for: uniform (+1.00e-1"), "{}", c.summary[3]);
        // A reference whose own error is not far below the best strategy's: refused.
        let c = conclude(&[bad.clone(), good.clone()], &[], Some(0.5), "ref");
        assert!(!c.reference_ok && c.summary[2].contains("too noisy to rank"), "{}", c.summary[2]);
        // Unknown noise: said, and no bias claimed.
        let c = conclude(&[bad, good], &[], None, "ref");
        assert!(!c.reference_ok && c.summary[2].contains("its own noise is unknown"));
        assert!(c.summary[3].starts_with("Bias is not tested"));
    }

    /// An outlier seed moves the mean, not the ranking by the robust median.
    #[test]
    fn one_outlier_seed_cannot_flip_the_ranking() {
        let a = report("a", &[1.0, 1.0, 1.0, 1000.0], 0.02, false);
        let b = report("b", &[2.0, 2.0, 2.0, 2.0], 0.02, false);
        assert!(a.rel_mse > b.rel_mse);
        assert_eq!(conclude(&[b, a], &[], Some(0.01), "r").ranking, ["a", "b"]);
    }
}
