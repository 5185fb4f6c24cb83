//! A linear reader of the prefix: L2-regularised logistic regression, fitted to one agent
//! version's own episodes and scored by scenario-grouped cross-validation.
//!
//! CoachNet learns from every agent version of a run, and is judged within one. When its
//! within-version AUC falls short of the scenario ceiling
//! ([`crate::coach::predictability::scenario_auc_ceiling`]), either the prefix does not show what the
//! scenario decides, or CoachNet does not read what the prefix shows. This baseline separates
//! the two: it sees the same raw prefix as CoachNet, but only episodes of the version being
//! judged, and it is linear, so what it reaches the prefix certainly shows (a lower bound on what
//! a predictor of the prefix can reach for this version).
//!
//! Folds hold whole scenarios: repeats of one scenario share its terrain, and a fold that split
//! them would let the regression recognise the scenario instead of reading what it shows.

use nalgebra::{DMatrix, DVector};

use crate::coach::metrics::roc_auc;

/// Ridge strength used by `coachnet predictability`, on standardised features: a fixed choice,
/// strong enough to keep a 135-feature fit on a few hundred episodes from memorising them.
pub const PREFIX_BASELINE_L2: f64 = 10.0;

/// Folds of `coachnet predictability`'s cross-validation.
pub const PREFIX_BASELINE_FOLDS: usize = 5;

/// A fitted logistic regression on standardised features.
#[derive(Debug, Clone, PartialEq)]
pub struct LogisticModel {
    /// Per-feature mean of the training rows.
    pub mean: Vec<f64>,
    /// Per-feature standard deviation of the training rows (population); 0 for a constant
    /// feature, which the model then ignores.
    pub scale: Vec<f64>,
    /// Weights on the standardised features.
    pub weights: Vec<f64>,
    /// Intercept (unpenalised).
    pub intercept: f64,
}

impl LogisticModel {
    /// The log-odds of failure for one row of `mean.len()` raw features.
    pub fn logit(&self, row: &[f64]) -> f64 {
        row.iter()
            .zip(&self.mean)
            .zip(&self.scale)
            .zip(&self.weights)
            .map(|(((x, m), s), w)| if *s > 0.0 { w * (x - m) / s } else { 0.0 })
            .sum::<f64>()
            + self.intercept
    }
}

fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// Fits `sum_i logloss(y_i, b + w . z_i) + l2 / 2 * |w|^2` by Newton's method, where `z` are the
/// features standardised by the training rows' mean and standard deviation.
///
/// `features` is row-major `[rows, dim]`, `labels` `[rows]` (`true` = failed). With one class
/// only the optimum has an infinite intercept; the returned model then predicts that class at a
/// constant logit of +/- 30 (ties, so it ranks nothing).
pub fn fit_logistic(features: &[f64], dim: usize, labels: &[bool], l2: f64) -> LogisticModel {
    let rows = labels.len();
    assert_eq!(features.len(), rows * dim, "features are [rows, dim]");
    let mut mean = vec![0.0; dim];
    let mut scale = vec![0.0; dim];
    for row in features.chunks(dim) {
        mean.iter_mut().zip(row).for_each(|(m, x)| *m += x);
    }
    mean.iter_mut().for_each(|m| *m /= rows.max(1) as f64);
    for row in features.chunks(dim) {
        scale
            .iter_mut()
            .zip(row.iter().zip(&mean))
            .for_each(|(s, (x, m))| *s += (x - m).powi(2));
    }
    scale.iter_mut().for_each(|s| {
        *s = (*s / rows.max(1) as f64).sqrt();
        if *s < 1e-12 {
            *s = 0.0;
        }
    });
    let failures = labels.iter().filter(|&&y| y).count();
    if failures == 0 || failures == rows {
        return LogisticModel {
            mean,
            scale,
            weights: vec![0.0; dim],
            intercept: if failures == 0 { -30.0 } else { 30.0 },
        };
    }
    // Design matrix [rows, dim + 1]: standardised features, then the intercept's column.
    let z = DMatrix::from_fn(rows, dim + 1, |i, j| {
        if j == dim {
            1.0
        } else if scale[j] > 0.0 {
            (features[i * dim + j] - mean[j]) / scale[j]
        } else {
            0.0
        }
    });
    let y = DVector::from_iterator(rows, labels.iter().map(|&c| f64::from(u8::from(c))));
    let mut penalty = DVector::from_element(dim + 1, l2);
    penalty[dim] = 0.0;
    // A constant feature gets the ridge only (its column is zero), keeping the Hessian definite.
    let mut w = DVector::zeros(dim + 1);
    for _ in 0..100 {
        let p = (&z * &w).map(sigmoid);
        let gradient = z.transpose() * (&p - &y) + penalty.component_mul(&w);
        let curvature = p.map(|p| p * (1.0 - p));
        let mut hessian = z.transpose() * DMatrix::from_diagonal(&curvature) * &z;
        for k in 0..=dim {
            hessian[(k, k)] += penalty[k] + 1e-9;
        }
        let Some(cholesky) = hessian.cholesky() else {
            break;
        };
        let step = cholesky.solve(&gradient);
        w -= &step;
        if step.amax() < 1e-10 {
            break;
        }
    }
    LogisticModel {
        mean,
        scale,
        weights: w.rows(0, dim).iter().copied().collect(),
        intercept: w[dim],
    }
}

/// The fold of each row: the distinct `groups`, in increasing order, are dealt to `folds` folds
/// in turn, and every row goes with its group.
pub fn group_folds(groups: &[u64], folds: usize) -> Vec<usize> {
    let mut distinct = groups.to_vec();
    distinct.sort_unstable();
    distinct.dedup();
    groups
        .iter()
        .map(|g| distinct.binary_search(g).expect("a listed group") % folds.max(1))
        .collect()
}

/// The ROC AUC of out-of-fold logits: each fold's rows scored by a model fitted to the other
/// folds ([`fit_logistic`] with `l2`), folds by [`group_folds`]. `None` when the labels hold one
/// class only, or there are fewer distinct groups than folds.
pub fn grouped_cv_auc(
    features: &[f64],
    dim: usize,
    labels: &[bool],
    groups: &[u64],
    folds: usize,
    l2: f64,
) -> Option<f64> {
    let fold = group_folds(groups, folds);
    let distinct = {
        let mut g = groups.to_vec();
        g.sort_unstable();
        g.dedup();
        g.len()
    };
    if folds < 2 || distinct < folds {
        return None;
    }
    let mut logits = vec![0.0f32; labels.len()];
    for k in 0..folds {
        let (mut train_x, mut train_y) = (Vec::new(), Vec::new());
        for (i, row) in features.chunks(dim).enumerate() {
            if fold[i] != k {
                train_x.extend_from_slice(row);
                train_y.push(labels[i]);
            }
        }
        let model = fit_logistic(&train_x, dim, &train_y, l2);
        for (i, row) in features.chunks(dim).enumerate() {
            if fold[i] == k {
                logits[i] = model.logit(row) as f32;
            }
        }
    }
    roc_auc(&logits, labels)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// z = (-1, 1), y = (0, 1), l2 = 1: by symmetry b = 0, and the stationarity condition
    /// `2 sigmoid(w) - 1 + w - 1 = 0`, i.e. `tanh(w / 2) + w = 1`, gives w = 0.674832 (bisection).
    #[test]
    fn one_feature_fit_matches_the_stationarity_condition() {
        let model = fit_logistic(&[3.0, 5.0], 1, &[false, true], 1.0);
        assert_eq!(
            (model.mean.clone(), model.scale.clone()),
            (vec![4.0], vec![1.0])
        );
        assert!((model.weights[0] - 0.674_831_614).abs() < 1e-8, "{model:?}");
        assert!(model.intercept.abs() < 1e-10);
        assert!((model.logit(&[5.0]) - 0.674_831_614).abs() < 1e-8);
    }

    /// Ten rows, two features, l2 = 0.5: the weights of an independent Newton solve in NumPy.
    #[test]
    fn two_feature_fit_matches_an_independent_solve() {
        let x = [
            0.0, 1.0, 1.0, 0.0, 2.0, 1.0, 3.0, 3.0, 4.0, 2.0, 5.0, 5.0, 1.0, 4.0, 2.0, 2.0, 3.0,
            0.0, 4.0, 4.0,
        ];
        let y = [0, 0, 0, 1, 0, 1, 1, 0, 1, 1].map(|c| c == 1);
        let model = fit_logistic(&x, 2, &y, 0.5);
        assert!((model.mean[0] - 2.5).abs() < 1e-12 && (model.mean[1] - 2.2).abs() < 1e-12);
        assert!((model.scale[0] - 1.5).abs() < 1e-12);
        assert!((model.scale[1] - 1.661_324_77).abs() < 1e-8);
        for (got, want) in model.weights.iter().zip([0.574_567_77, 0.986_807_01]) {
            assert!((got - want).abs() < 1e-7, "{model:?}");
        }
        assert!((model.intercept - 0.048_917_7).abs() < 1e-7);
        assert!((model.logit(&[2.5, 2.5]) - 0.227_114_11).abs() < 1e-7);
    }

    #[test]
    fn a_constant_feature_is_ignored_and_one_class_ranks_nothing() {
        let model = fit_logistic(&[1.0, 7.0, 2.0, 7.0], 2, &[false, true], 1.0);
        assert_eq!(model.scale[1], 0.0);
        assert_eq!(model.weights[1], 0.0);
        assert_eq!(model.logit(&[1.5, 100.0]), model.logit(&[1.5, -100.0]));
        let none_failed = fit_logistic(&[1.0, 2.0], 1, &[false, false], 1.0);
        assert_eq!(none_failed.logit(&[1.0]), none_failed.logit(&[2.0]));
        assert!(none_failed.logit(&[1.0]) < 0.0);
    }

    #[test]
    fn folds_keep_each_group_together_and_deal_groups_in_turn() {
        let folds = group_folds(&[30, 10, 20, 10, 40, 30], 3);
        // Groups 10, 20, 30, 40 go to folds 0, 1, 2, 0.
        assert_eq!(folds, vec![2, 0, 1, 0, 0, 2]);
    }

    #[test]
    fn cross_validation_ranks_a_feature_that_decides_the_label() {
        // Ten groups of two rows; groups 5 to 9 fail, and the first feature is 1 on them and 0
        // on the others (plus a small offset per group), the second a repeat number that says
        // nothing. Every fold's model puts every failing row above every other.
        let mut x = Vec::new();
        let (mut y, mut g) = (Vec::new(), Vec::new());
        for group in 0..10u64 {
            for repeat in 0..2 {
                let fails = group > 4;
                x.extend([
                    f64::from(u8::from(fails)) + 0.01 * group as f64,
                    f64::from(repeat),
                ]);
                y.push(fails);
                g.push(group);
            }
        }
        assert_eq!(grouped_cv_auc(&x, 2, &y, &g, 5, 1.0), Some(1.0));
        // The label of every group the same: nothing to rank.
        assert_eq!(grouped_cv_auc(&x, 2, &[true; 20], &g, 5, 1.0), None);
        // Fewer groups than folds.
        assert_eq!(grouped_cv_auc(&x[..8], 2, &y[..4], &g[..4], 5, 1.0), None);
    }
}
