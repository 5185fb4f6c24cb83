//! Measures of a failure predictor: pure functions of its predictions and the labels.
//!
//! They follow the paper's Table 1 and add ranking and calibration: mean p(fail) on failed and
//! on successful episodes, ROC AUC, Brier score and a 10-bin calibration table, for one agent
//! version or pooled over several.

use serde::{Deserialize, Serialize};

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
}
