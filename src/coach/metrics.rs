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

/// One agent version's Table 1: the held-out episodes of one checkpoint's agent, scored by
/// the stage-1 CoachNet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VersionQuality {
    /// The agent's checkpoint directory.
    pub checkpoint: String,
    /// The agent's age (env steps of training) at that checkpoint.
    pub age: u64,
    /// Table 1 on that version's episodes.
    pub report: CoachEvalReport,
}

/// A stage-1 job's `coach_eval.json`: Table 1 over all its held-out episodes, and per agent
/// version. Pooled over versions, an AUC also rewards telling versions apart by phi; within a
/// version it only rewards ranking the scenarios.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageOneTable {
    /// Every version's episodes together.
    pub pooled: CoachEvalReport,
    /// Per version, oldest first.
    pub versions: Vec<VersionQuality>,
}

/// Table 1 within agent versions, summarised over many of them (of one seed or many).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WithinVersion {
    /// Versions summarised.
    pub versions: usize,
    /// Of which had both failed and successful episodes, the only ones with an AUC.
    pub with_both_outcomes: usize,
    /// Mean WSP AUC over those (`null` if none).
    pub wsp_auc_mean: Option<f64>,
    /// Mean MLP AUC over those (`null` if none).
    pub mlp_auc_mean: Option<f64>,
    /// WSP's AUC over every (failed, successful) pair of episodes of the same version: each
    /// version's AUC weighted by its number of such pairs, so that a version with one success
    /// counts for little (`null` if no version has both outcomes).
    #[serde(default)]
    pub wsp_auc_pair_weighted: Option<f64>,
    /// The same for MLP.
    #[serde(default)]
    pub mlp_auc_pair_weighted: Option<f64>,
    /// Of those, how many WSP ranks at least as well as MLP.
    pub wsp_at_least_mlp: usize,
    /// Mean WSP Brier score over every version (`null` if none).
    pub wsp_brier_mean: Option<f64>,
    /// Mean MLP Brier score over every version (`null` if none).
    pub mlp_brier_mean: Option<f64>,
}

/// Summarises per-version Table 1 reports: the mean AUC of each predictor over the versions
/// where both outcomes occur, how often WSP's is at least MLP's, and the mean Brier scores.
pub fn within_version<'a>(reports: impl IntoIterator<Item = &'a CoachEvalReport>) -> WithinVersion {
    let mut aucs = Vec::new();
    let mut briers = Vec::new();
    let mut pairs = Vec::new();
    for r in reports {
        briers.push((r.wsp.brier, r.mlp.brier));
        if let (Some(w), Some(m)) = (r.wsp.auc, r.mlp.auc) {
            aucs.push((w, m));
            pairs.push((r.failed * (r.episodes - r.failed)) as f64);
        }
    }
    let total_pairs: f64 = pairs.iter().sum();
    let pair_weighted = |pick: fn(&(f64, f64)) -> f64| {
        (total_pairs > 0.0).then(|| {
            aucs.iter()
                .zip(&pairs)
                .map(|(a, n)| pick(a) * n)
                .sum::<f64>()
                / total_pairs
        })
    };
    let mean = |pairs: &[(f64, f64)], pick: fn(&(f64, f64)) -> f64| {
        (!pairs.is_empty()).then(|| pairs.iter().map(pick).sum::<f64>() / pairs.len() as f64)
    };
    WithinVersion {
        versions: briers.len(),
        with_both_outcomes: aucs.len(),
        wsp_auc_mean: mean(&aucs, |p| p.0),
        mlp_auc_mean: mean(&aucs, |p| p.1),
        wsp_auc_pair_weighted: pair_weighted(|p| p.0),
        mlp_auc_pair_weighted: pair_weighted(|p| p.1),
        wsp_at_least_mlp: aucs.iter().filter(|(w, m)| w >= m).count(),
        wsp_brier_mean: mean(&briers, |p| p.0),
        mlp_brier_mean: mean(&briers, |p| p.1),
    }
}

/// Table 1 within agent versions, by the version's place among its seed's versions (oldest
/// first): entry `k` summarises the `k`-th version of every seed that has one. The first version
/// is the agent at the start of collection, the last the one stage 2 starts from and CoachNet
/// scores first, so a predictor that ranks the late versions well and the early ones poorly
/// shows it here, where the summary over every version would hide it.
pub fn within_version_by_position<'a>(
    tables: impl IntoIterator<Item = &'a StageOneTable>,
) -> Vec<WithinVersion> {
    let mut by_position: Vec<Vec<&CoachEvalReport>> = Vec::new();
    for table in tables {
        for (k, version) in table.versions.iter().enumerate() {
            if by_position.len() <= k {
                by_position.push(Vec::new());
            }
            by_position[k].push(&version.report);
        }
    }
    by_position.into_iter().map(within_version).collect()
}

/// Calibration tables of several episode sets merged into one, as if their episodes had been
/// binned together: counts add, and each bin's mean prediction and observed failure rate are
/// the count-weighted means. Every table must have the same bins (as [`quality`] makes them);
/// the first one's edges are kept.
pub fn pooled_calibration<'a>(
    tables: impl IntoIterator<Item = &'a [CalibrationBin]>,
) -> Vec<CalibrationBin> {
    let mut merged: Vec<(CalibrationBin, f64, f64)> = Vec::new();
    for table in tables {
        if merged.is_empty() {
            merged = table
                .iter()
                .map(|b| {
                    let mut empty = b.clone();
                    empty.count = 0;
                    (empty, 0.0, 0.0)
                })
                .collect();
        }
        for ((bin, predicted, failed), b) in merged.iter_mut().zip(table) {
            bin.count += b.count;
            *predicted += b.mean_predicted.unwrap_or(0.0) * b.count as f64;
            *failed += b.observed_failure_rate.unwrap_or(0.0) * b.count as f64;
        }
    }
    merged
        .into_iter()
        .map(|(mut bin, predicted, failed)| {
            let n = bin.count as f64;
            bin.mean_predicted = (bin.count > 0).then(|| predicted / n);
            bin.observed_failure_rate = (bin.count > 0).then(|| failed / n);
            bin
        })
        .collect()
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
    md.push_str("\nCalibration (predicted p(fail) bins: episodes, mean prediction, observed failure rate):\n\n");
    md.push_str(&calibration_markdown(
        &report.wsp.calibration,
        &report.mlp.calibration,
    ));
    md
}

/// Both predictors' calibration tables side by side, as a Markdown table.
pub fn calibration_markdown(wsp: &[CalibrationBin], mlp: &[CalibrationBin]) -> String {
    let mut md = String::from(
        "| bin | WSP n | WSP mean p | WSP observed | MLP n | MLP mean p | MLP observed |\n\
         |---|---|---|---|---|---|---|\n",
    );
    for (w, m) in wsp.iter().zip(mlp) {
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
/// [`CEILING_GRID`] cells. 0.5 when the scenario decides nothing (share 0), 1 when it decides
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

    fn report_with_aucs(wsp: Option<f64>, mlp: Option<f64>, failed: usize) -> CoachEvalReport {
        let mut r = ScoredEpisodes::default().report(300);
        (r.episodes, r.failed) = (10, failed);
        r.wsp.auc = wsp;
        r.mlp.auc = mlp;
        r.wsp.brier = wsp.map_or(0.1, |a| 1.0 - a);
        r.mlp.brier = 0.2;
        r
    }

    #[test]
    fn within_version_means_only_versions_with_both_outcomes() {
        // Pairs (failed x successful of 10): 1 x 9 = 9, -, 5 x 5 = 25, 2 x 8 = 16.
        let reports = [
            report_with_aucs(Some(0.9), Some(0.7), 1),
            report_with_aucs(None, None, 0),
            report_with_aucs(Some(0.6), Some(0.8), 5),
            report_with_aucs(Some(0.75), Some(0.75), 2),
        ];
        let w = within_version(&reports);
        assert_eq!(
            (w.versions, w.with_both_outcomes, w.wsp_at_least_mlp),
            (4, 3, 2)
        );
        assert!((w.wsp_auc_mean.unwrap() - 0.75).abs() < 1e-12);
        assert!((w.mlp_auc_mean.unwrap() - 0.75).abs() < 1e-12);
        // (0.9 * 9 + 0.6 * 25 + 0.75 * 16) / 50 = 35.1 / 50; (0.7 * 9 + 0.8 * 25 + 0.75 * 16) / 50.
        assert!((w.wsp_auc_pair_weighted.unwrap() - 0.702).abs() < 1e-12);
        assert!((w.mlp_auc_pair_weighted.unwrap() - 0.766).abs() < 1e-12);
        // Brier over all four: (0.1 + 0.1 + 0.4 + 0.25) / 4.
        assert!((w.wsp_brier_mean.unwrap() - 0.2125).abs() < 1e-12);
        assert!((w.mlp_brier_mean.unwrap() - 0.2).abs() < 1e-12);
        let none = within_version(&reports[1..2]);
        assert_eq!((none.versions, none.wsp_auc_mean), (1, None));
        assert_eq!(none.wsp_auc_pair_weighted, None);
    }

    #[test]
    fn within_version_by_position_groups_each_seeds_kth_version() {
        let version = |report| VersionQuality {
            checkpoint: String::new(),
            age: 0,
            report,
        };
        let table = |reports: Vec<CoachEvalReport>| StageOneTable {
            pooled: ScoredEpisodes::default().report(300),
            versions: reports.into_iter().map(version).collect(),
        };
        // Seed A: versions with 1 and 5 failures of 10; seed B: 2, then 4, then a third one.
        let a = table(vec![
            report_with_aucs(Some(0.9), Some(0.7), 1),
            report_with_aucs(Some(0.6), Some(0.8), 5),
        ]);
        let b = table(vec![
            report_with_aucs(Some(0.3), Some(0.5), 2),
            report_with_aucs(Some(0.8), Some(0.6), 4),
            report_with_aucs(None, None, 0),
        ]);
        let w = within_version_by_position([&a, &b]);
        assert_eq!(w.len(), 3);
        assert_eq!((w[0].versions, w[1].versions, w[2].versions), (2, 2, 1));
        // First versions: pairs 9 and 16, (0.9 * 9 + 0.3 * 16) / 25 = 12.9 / 25.
        assert!((w[0].wsp_auc_pair_weighted.unwrap() - 0.516).abs() < 1e-12);
        // (0.7 * 9 + 0.5 * 16) / 25 = 14.3 / 25.
        assert!((w[0].mlp_auc_pair_weighted.unwrap() - 0.572).abs() < 1e-12);
        assert_eq!(w[0].wsp_at_least_mlp, 1);
        // Second versions: pairs 25 and 24, (0.6 * 25 + 0.8 * 24) / 49 = 34.2 / 49.
        assert!((w[1].wsp_auc_pair_weighted.unwrap() - 34.2 / 49.0).abs() < 1e-12);
        assert_eq!(w[1].wsp_at_least_mlp, 1);
        // Only seed B has a third version, and it has one outcome only.
        assert_eq!(
            (w[2].with_both_outcomes, w[2].wsp_auc_pair_weighted),
            (0, None)
        );
    }

    #[test]
    fn pooled_calibration_weights_by_count() {
        // Bin 0.1-0.2: 1 episode at 0.15 (not failed) and 3 at 0.1, 0.12, 0.14 (one failed).
        let a = quality(&[0.15], &[false]).calibration;
        let b = quality(&[0.1, 0.12, 0.14], &[true, false, false]).calibration;
        let pooled = pooled_calibration([a.as_slice(), b.as_slice()]);
        let all = quality(&[0.15, 0.1, 0.12, 0.14], &[false, true, false, false]).calibration;
        assert_eq!(pooled.len(), 10);
        assert_eq!(pooled[1].count, 4);
        assert!((pooled[1].mean_predicted.unwrap() - 0.1275).abs() < 1e-6);
        assert!((pooled[1].observed_failure_rate.unwrap() - 0.25).abs() < 1e-12);
        for (p, q) in pooled.iter().zip(&all) {
            assert_eq!((p.lower, p.upper, p.count), (q.lower, q.upper, q.count));
            assert_eq!(p.observed_failure_rate, q.observed_failure_rate);
        }
        assert_eq!(pooled[5].mean_predicted, None);
        assert!(pooled_calibration(std::iter::empty()).is_empty());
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
