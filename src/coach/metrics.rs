//! Measures of a failure predictor, and of how much of a failure its scenario decides: pure
//! functions of predictions, labels and per-scenario outcomes.
//!
//! Predictor quality follows the paper's Table 1 and adds ranking and calibration: mean p(fail)
//! on failed and on successful episodes, ROC AUC, Brier score and a 10-bin calibration table.
//!
//! Scenario predictability: CoachNet reads the first `l` steps of an episode, so it can only
//! rank scenarios by difficulty if, for a fixed agent, some scenarios fail more often than
//! others. The scenario share of the failure variance is the intraclass correlation of the
//! labels: the variance of the scenarios' true failure probabilities over the variance of one
//! label, `p(1 - p)`.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// One bin of the calibration table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationBin {
    /// Lower edge of predicted p(fail).
    pub lower: f64,
    /// Upper edge.
    pub upper: f64,
    /// Episodes whose prediction fell in the bin.
    pub count: usize,
    /// Their mean prediction (`null` when empty).
    pub mean_predicted: Option<f64>,
    /// Their observed failure rate (`null` when empty).
    pub observed_failure_rate: Option<f64>,
}

/// The quality of one predictor on a set of episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PredictorQuality {
    /// Mean p(fail) over the episodes that failed (`null` if none failed).
    pub mean_p_fail_on_failed: Option<f64>,
    /// Mean p(fail) over the episodes that did not (`null` if all failed).
    pub mean_p_fail_on_success: Option<f64>,
    /// Area under the ROC curve (`null` unless both classes occur).
    pub auc: Option<f64>,
    /// Mean squared error of p(fail) against the 0/1 label.
    pub brier: f64,
    /// Ten equal-width bins over [0, 1].
    pub calibration: Vec<CalibrationBin>,
}

/// `coachnet coach-eval`'s result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoachEvalReport {
    /// CoachNet-WSP.
    pub wsp: PredictorQuality,
    /// CoachNet-MLP.
    pub mlp: PredictorQuality,
    /// Episodes run.
    pub episodes: usize,
    /// Of which failed within the horizon.
    pub failed: usize,
    /// The horizon `H`.
    pub horizon: usize,
}

/// Scores `predictions` against `labels`.
pub fn quality(predictions: &[f32], labels: &[bool]) -> PredictorQuality {
    let mean_of = |want: bool| -> Option<f64> {
        let v: Vec<f64> = predictions
            .iter()
            .zip(labels)
            .filter(|(_, l)| **l == want)
            .map(|(&p, _)| p as f64)
            .collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let n = predictions.len().max(1) as f64;
    let brier = predictions
        .iter()
        .zip(labels)
        .map(|(&p, &l)| (p as f64 - if l { 1.0 } else { 0.0 }).powi(2))
        .sum::<f64>()
        / n;
    let calibration = (0..10)
        .map(|b| {
            let (lower, upper) = (b as f64 / 10.0, (b + 1) as f64 / 10.0);
            let in_bin: Vec<(f64, bool)> = predictions
                .iter()
                .zip(labels)
                .map(|(&p, &l)| (p as f64, l))
                .filter(|(p, _)| *p >= lower && (*p < upper || (b == 9 && *p <= upper)))
                .collect();
            let count = in_bin.len();
            CalibrationBin {
                lower,
                upper,
                count,
                mean_predicted: (count > 0)
                    .then(|| in_bin.iter().map(|(p, _)| p).sum::<f64>() / count as f64),
                observed_failure_rate: (count > 0)
                    .then(|| in_bin.iter().filter(|(_, l)| *l).count() as f64 / count as f64),
            }
        })
        .collect();
    PredictorQuality {
        mean_p_fail_on_failed: mean_of(true),
        mean_p_fail_on_success: mean_of(false),
        auc: roc_auc(predictions, labels),
        brier,
        calibration,
    }
}

/// ROC AUC as the Mann-Whitney statistic: the probability that a random failed episode scores
/// above a random successful one, ties counting half. `None` unless both classes occur.
pub fn roc_auc(predictions: &[f32], labels: &[bool]) -> Option<f64> {
    let pos: Vec<f32> = predictions
        .iter()
        .zip(labels)
        .filter(|(_, l)| **l)
        .map(|(&p, _)| p)
        .collect();
    let neg: Vec<f32> = predictions
        .iter()
        .zip(labels)
        .filter(|(_, l)| !**l)
        .map(|(&p, _)| p)
        .collect();
    if pos.is_empty() || neg.is_empty() {
        return None;
    }
    let mut wins = 0.0;
    for &p in &pos {
        for &q in &neg {
            wins += if p > q {
                1.0
            } else if p == q {
                0.5
            } else {
                0.0
            };
        }
    }
    Some(wins / (pos.len() * neg.len()) as f64)
}

/// Both predictors' p(fail) on a set of episodes, with their labels.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ScoredEpisodes {
    /// CoachNet-WSP's predictions.
    pub wsp: Vec<f32>,
    /// CoachNet-MLP's predictions.
    pub mlp: Vec<f32>,
    /// Failed within the horizon.
    pub labels: Vec<bool>,
}

impl ScoredEpisodes {
    /// Appends another set.
    pub fn extend(&mut self, other: ScoredEpisodes) {
        self.wsp.extend(other.wsp);
        self.mlp.extend(other.mlp);
        self.labels.extend(other.labels);
    }

    /// The quality report of these episodes.
    pub fn report(&self, horizon: usize) -> CoachEvalReport {
        CoachEvalReport {
            wsp: quality(&self.wsp, &self.labels),
            mlp: quality(&self.mlp, &self.labels),
            episodes: self.labels.len(),
            failed: self.labels.iter().filter(|&&l| l).count(),
            horizon,
        }
    }
}

fn cell(x: Option<f64>) -> String {
    x.map_or("–".to_string(), |v| format!("{v:.3}"))
}

/// The report as Markdown: Table 1, then AUC, Brier and calibration.
pub fn to_markdown(report: &CoachEvalReport) -> String {
    let mut md = String::new();
    md.push_str(&format!(
        "{} episodes, {} failed within H = {} steps.\n\n",
        report.episodes, report.failed, report.horizon
    ));
    md.push_str("| predictor | mean p(fail), failed | mean p(fail), successful | ROC AUC | Brier |\n|---|---|---|---|---|\n");
    for (name, q) in [("CoachNet-WSP", &report.wsp), ("CoachNet-MLP", &report.mlp)] {
        md.push_str(&format!(
            "| {name} | {} | {} | {} | {:.3} |\n",
            cell(q.mean_p_fail_on_failed),
            cell(q.mean_p_fail_on_success),
            cell(q.auc),
            q.brier
        ));
    }
    md.push_str("\nCalibration (predicted p(fail) bins: episodes, mean prediction, observed failure rate):\n\n| bin | WSP n | WSP mean p | WSP observed | MLP n | MLP mean p | MLP observed |\n|---|---|---|---|---|---|---|\n");
    for (w, m) in report.wsp.calibration.iter().zip(&report.mlp.calibration) {
        md.push_str(&format!(
            "| {:.1}–{:.1} | {} | {} | {} | {} | {} | {} |\n",
            w.lower,
            w.upper,
            w.count,
            cell(w.mean_predicted),
            cell(w.observed_failure_rate),
            m.count,
            cell(m.mean_predicted),
            cell(m.observed_failure_rate)
        ));
    }
    md
}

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
    /// Per scenario, in seed order.
    pub scenarios: Vec<ScenarioOutcomes>,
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
        scenarios,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auc_by_hand() {
        // Failed: 0.9, 0.4; successful: 0.5, 0.1. Pairs: (0.9>0.5) (0.9>0.1) (0.4<0.5) (0.4>0.1).
        let auc = roc_auc(&[0.9, 0.4, 0.5, 0.1], &[true, true, false, false]).unwrap();
        assert!((auc - 0.75).abs() < 1e-12);
        assert_eq!(
            roc_auc(&[0.3, 0.3], &[true, false]),
            Some(0.5),
            "a tie counts half"
        );
        assert_eq!(roc_auc(&[0.3, 0.2], &[true, true]), None);
    }

    #[test]
    fn brier_means_and_calibration_by_hand() {
        let q = quality(&[0.95, 0.4, 0.55, 0.15], &[true, true, false, false]);
        assert!((q.brier - (0.0025 + 0.36 + 0.3025 + 0.0225) / 4.0).abs() < 1e-6);
        assert!((q.mean_p_fail_on_failed.unwrap() - 0.675).abs() < 1e-6);
        assert!((q.mean_p_fail_on_success.unwrap() - 0.35).abs() < 1e-6);
        assert_eq!(q.calibration.len(), 10);
        assert_eq!(q.calibration[9].count, 1);
        assert_eq!(q.calibration[9].observed_failure_rate, Some(1.0));
        assert_eq!(q.calibration[5].count, 1, "0.55 falls in [0.5, 0.6)");
        assert_eq!(q.calibration[5].observed_failure_rate, Some(0.0));
        assert_eq!(q.calibration[2].count, 0);
        assert_eq!(q.calibration[2].mean_predicted, None);
    }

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
    fn too_few_repeats_are_refused() {
        assert!(scenario_predictability(outcomes(&[1, 0], 1), 300).is_err());
        assert!(scenario_predictability(outcomes(&[1], 4), 300).is_err());
    }
}
