//! How much of a failure its scenario decides: the bound on what any predictor of the prefix
//! can rank, as pure functions of per-scenario outcomes.
//!
//! Scenario predictability: CoachNet reads the first `l` steps of an episode, so it can only
//! rank scenarios by difficulty if, for a fixed agent, some scenarios fail more often than
//! others. The scenario share of the failure variance is the intraclass correlation of the
//! labels: the variance of the scenarios' true failure probabilities over the variance of one
//! label, `p(1 - p)`.

use serde::{Deserialize, Serialize};

use crate::coach::metrics::CoachEvalReport;
use crate::error::{Error, Result};

/// Failures of one scenario over its repeats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ScenarioOutcomes {
    /// The scenario seed.
    pub seed: u64,
    /// Episodes run on it (non-finite physics excluded).
    pub episodes: usize,
    /// Of which failed within the horizon.
    pub failures: usize,
}

/// `coachnet predictability`'s result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioPredictability {
    /// The horizon `H` of the failure label.
    pub horizon: usize,
    /// Failures over episodes, all scenarios pooled.
    pub failure_rate: f64,
    /// Sample variance of the scenarios' observed failure rates over the variance that
    /// sampling alone gives them: about 1 when the scenario does not matter, large when it does.
    pub dispersion: f64,
    /// Estimated variance of the scenarios' true failure probabilities over `p(1 - p)`, clipped
    /// to [0, 1]: 0 when every scenario fails equally often, 1 when each either always or never
    /// fails. The share of the label's variance that a predictor of the scenario can explain.
    pub scenario_share: f64,
    /// The ROC AUC that knowing each scenario's failure probability, and nothing else of an
    /// episode, reaches under the beta-binomial model of `failure_rate` and `scenario_share`
    /// ([`scenario_auc_ceiling`]). A prefix predictor of this agent version reaches it only if
    /// the prefix shows all of the scenario that matters (its first steps of action noise
    /// aside). `null` when every episode failed or none did.
    #[serde(default)]
    pub scenario_auc_ceiling: Option<f64>,
    /// The ROC AUC of ranking each episode by its scenario's observed failure rate, the
    /// episode's own outcome included ([`scenario_auc_in_sample`]): model-free, and above the
    /// ceiling when repeats are few. `null` when every episode failed or none did.
    #[serde(default)]
    pub scenario_auc_in_sample: Option<f64>,
    /// The cross-validated ROC AUC of a logistic regression on the raw prefix, fitted to these
    /// episodes only ([`crate::coach::baseline`]; folds by scenario): what a linear reader of
    /// the prefix reaches for this agent version. Between it and the ceiling lies what the
    /// prefix may not show; a CoachNet below it misses what the prefix does show. `null` when
    /// every episode failed or none did.
    #[serde(default)]
    pub prefix_baseline_auc: Option<f64>,
    /// Per scenario, in seed order.
    pub scenarios: Vec<ScenarioOutcomes>,
    /// Table 1 of a CoachNet on these same episodes, when one was given: its AUC here is its
    /// within-version AUC, measured against the ceiling on the same episodes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coach: Option<CoachEvalReport>,
}

/// The statistics of [`ScenarioPredictability`] from per-scenario outcomes (each scenario run at
/// least twice). Unbiased pieces: with `q_i` scenario `i`'s observed rate over `n_i` episodes,
/// `q_i (1 - q_i) / (n_i - 1)` estimates its sampling variance, and the sample variance of the
/// `q_i` (divisor `m - 1`) estimates the true rates' variance plus the mean sampling variance.
pub fn scenario_predictability(
    scenarios: Vec<ScenarioOutcomes>,
    horizon: usize,
) -> Result<ScenarioPredictability> {
    if scenarios.len() < 2 || scenarios.iter().any(|s| s.episodes < 2) {
        return Err(Error::InvalidConfig(
            "predictability needs at least 2 scenario seeds with at least 2 finished episodes \
             each (raise --repeats or the number of --seeds)"
                .into(),
        ));
    }
    let m = scenarios.len() as f64;
    let episodes: usize = scenarios.iter().map(|s| s.episodes).sum();
    let failures: usize = scenarios.iter().map(|s| s.failures).sum();
    let failure_rate = failures as f64 / episodes as f64;
    let rates: Vec<f64> = scenarios
        .iter()
        .map(|s| s.failures as f64 / s.episodes as f64)
        .collect();
    let mean_rate = rates.iter().sum::<f64>() / m;
    let observed_variance = rates.iter().map(|q| (q - mean_rate).powi(2)).sum::<f64>() / (m - 1.0);
    let sampling_variance = scenarios
        .iter()
        .zip(&rates)
        .map(|(s, q)| q * (1.0 - q) / (s.episodes as f64 - 1.0))
        .sum::<f64>()
        / m;
    let label_variance = failure_rate * (1.0 - failure_rate);
    let dispersion = if sampling_variance > 0.0 {
        observed_variance / sampling_variance
    } else if observed_variance > 0.0 {
        f64::INFINITY
    } else {
        1.0
    };
    let scenario_share = if label_variance > 0.0 {
        ((observed_variance - sampling_variance) / label_variance).clamp(0.0, 1.0)
    } else {
        0.0
    };
    Ok(ScenarioPredictability {
        horizon,
        failure_rate,
        dispersion,
        scenario_share,
        scenario_auc_ceiling: scenario_auc_ceiling(failure_rate, scenario_share),
        scenario_auc_in_sample: scenario_auc_in_sample(&scenarios),
        prefix_baseline_auc: None,
        scenarios,
        coach: None,
    })
}

/// Grid cells over [0, 1] in [`scenario_auc_ceiling`]'s integral.
const CEILING_GRID: usize = 4096;

/// The ROC AUC of a predictor that knows each scenario's failure probability `q` exactly and
/// nothing else, when `q` follows a Beta distribution with mean `failure_rate` and intraclass
/// correlation `scenario_share` (the beta-binomial model: `a + b = 1 / share - 1`,
/// `a = failure_rate (a + b)`). A failed episode's scenario then has `q ~ Beta(a + 1, b)` and a
/// successful one's `q ~ Beta(a, b + 1)`; the AUC is the probability that the first `q`
/// exceeds the second, `∫ F_succ(u) dF_fail(u)`, integrated over a grid of
/// `CEILING_GRID` cells. 0.5 when the scenario decides nothing (share 0), 1 when it decides
/// everything (share 1); `None` when the failure rate is 0 or 1 (a single outcome has no
/// ranking) or either input is NaN.
pub fn scenario_auc_ceiling(failure_rate: f64, scenario_share: f64) -> Option<f64> {
    if failure_rate.is_nan()
        || failure_rate <= 0.0
        || failure_rate >= 1.0
        || scenario_share.is_nan()
    {
        return None;
    }
    let concentration = 1.0 / scenario_share.clamp(0.0, 1.0) - 1.0;
    // Beyond these the Beta is a point mass (share ~ 0) or two point masses (share ~ 1).
    if concentration >= 1e9 {
        return Some(0.5);
    }
    if concentration < 1e-9 {
        return Some(1.0);
    }
    let a = failure_rate * concentration;
    let b = concentration - a;
    let fail_cdf = |u: f64| statrs::function::beta::beta_reg(a + 1.0, b, u);
    let success_cdf = |u: f64| statrs::function::beta::beta_reg(a, b + 1.0, u);
    let mut auc = 0.0;
    let mut below = 0.0;
    for cell in 0..CEILING_GRID {
        let upper = (cell + 1) as f64 / CEILING_GRID as f64;
        let mid = (cell as f64 + 0.5) / CEILING_GRID as f64;
        let at_upper = fail_cdf(upper);
        auc += (at_upper - below) * success_cdf(mid);
        below = at_upper;
    }
    Some(auc)
}

/// The ROC AUC of scoring every episode by its scenario's observed failure rate (failures over
/// episodes, its own included), episodes of one scenario tying. The scores are fitted to the
/// labels they rank, so with few repeats chance spreads them wider than the true rates and the
/// figure reads high; with many repeats it tends to the ceiling. `None` when every episode
/// failed or none did.
pub fn scenario_auc_in_sample(scenarios: &[ScenarioOutcomes]) -> Option<f64> {
    let failed: usize = scenarios.iter().map(|s| s.failures).sum();
    let succeeded: usize = scenarios.iter().map(|s| s.episodes - s.failures).sum();
    if failed == 0 || succeeded == 0 {
        return None;
    }
    let rate = |s: &ScenarioOutcomes| s.failures as f64 / s.episodes as f64;
    let mut wins = 0.0;
    for f in scenarios.iter().filter(|s| s.failures > 0) {
        for s in scenarios.iter().filter(|s| s.failures < s.episodes) {
            let pairs = (f.failures * (s.episodes - s.failures)) as f64;
            let (rf, rs) = (rate(f), rate(s));
            wins += pairs
                * if rf > rs {
                    1.0
                } else if rf == rs {
                    0.5
                } else {
                    0.0
                };
        }
    }
    Some(wins / (failed * succeeded) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcomes(failures: &[usize], episodes: usize) -> Vec<ScenarioOutcomes> {
        failures
            .iter()
            .enumerate()
            .map(|(i, &f)| ScenarioOutcomes {
                seed: i as u64,
                episodes,
                failures: f,
            })
            .collect()
    }

    #[test]
    fn scenario_share_by_hand() {
        // Rates 0.25 and 0.75 over 4 episodes each: sample variance ((0.25)^2 + (0.25)^2) / 1 =
        // 0.125; sampling variance 0.1875 / 3 = 0.0625 each; p = 0.5, p(1 - p) = 0.25.
        let r = scenario_predictability(outcomes(&[1, 3], 4), 300).unwrap();
        assert!((r.failure_rate - 0.5).abs() < 1e-12);
        assert!((r.dispersion - 2.0).abs() < 1e-12);
        assert!((r.scenario_share - 0.25).abs() < 1e-12);
        // Every scenario fails equally often: nothing to predict.
        let same = scenario_predictability(outcomes(&[2, 2, 2], 4), 300).unwrap();
        assert_eq!((same.dispersion, same.scenario_share), (0.0, 0.0));
        // Each scenario either always or never fails: all of it.
        let decided = scenario_predictability(outcomes(&[0, 4, 4, 0], 4), 300).unwrap();
        assert_eq!(decided.scenario_share, 1.0);
        assert!(decided.dispersion.is_infinite());
        // No failure at all: share 0, dispersion 1 (no evidence either way).
        let none = scenario_predictability(outcomes(&[0, 0], 5), 300).unwrap();
        assert_eq!((none.dispersion, none.scenario_share), (1.0, 0.0));
    }
    #[test]
    fn scenario_auc_ceiling_by_hand() {
        // Share 1/3 at rate 1/2: a = b = 1, q uniform; failed ~ Beta(2, 1), successful ~
        // Beta(1, 2); P = ∫ 2u (2u - u^2) du = 4/3 - 1/2 = 5/6.
        let half = scenario_auc_ceiling(0.5, 1.0 / 3.0).unwrap();
        assert!((half - 5.0 / 6.0).abs() < 1e-4, "{half}");
        // Share 1/4 at rate 1/3: a = 1, b = 2; failed ~ Beta(2, 2), successful ~ Beta(1, 3);
        // P = 1 - ∫ 6u(1 - u)^4 du = 1 - 6 B(2, 5) = 1 - 6/30 = 0.8.
        let third = scenario_auc_ceiling(1.0 / 3.0, 0.25).unwrap();
        assert!((third - 0.8).abs() < 1e-4, "{third}");
        assert_eq!(scenario_auc_ceiling(0.2, 0.0), Some(0.5));
        assert_eq!(scenario_auc_ceiling(0.2, 1.0), Some(1.0));
        assert_eq!(scenario_auc_ceiling(0.0, 0.5), None);
        assert_eq!(scenario_auc_ceiling(1.0, 0.5), None);
        // More of the variance explained ranks better.
        let low = scenario_auc_ceiling(0.2, 0.1).unwrap();
        let high = scenario_auc_ceiling(0.2, 0.7).unwrap();
        assert!(0.5 < low && low < high && high < 1.0, "{low} {high}");
    }

    #[test]
    fn scenario_auc_in_sample_by_hand() {
        // Rates 1/4 and 3/4 over 4 episodes each; 4 failed x 4 successful = 16 pairs. Failed in
        // A against successful in A: 3 ties; against B's 1: a loss; failed in B (3) against
        // A's 3: 9 wins; against B's 1: 3 ties. (1.5 + 9 + 1.5) / 16 = 0.75.
        let r = scenario_predictability(outcomes(&[1, 3], 4), 300).unwrap();
        assert_eq!(r.scenario_auc_in_sample, Some(0.75));
        assert_eq!(
            scenario_auc_in_sample(&outcomes(&[0, 4, 4, 0], 4)),
            Some(1.0)
        );
        assert_eq!(scenario_auc_in_sample(&outcomes(&[2, 2, 2], 4)), Some(0.5));
        assert_eq!(scenario_auc_in_sample(&outcomes(&[0, 0], 5)), None);
        assert_eq!(r.scenario_auc_ceiling, scenario_auc_ceiling(0.5, 0.25));
    }

    #[test]
    fn too_few_repeats_are_refused() {
        assert!(scenario_predictability(outcomes(&[1, 0], 1), 300).is_err());
        assert!(scenario_predictability(outcomes(&[1], 4), 300).is_err());
    }
}
