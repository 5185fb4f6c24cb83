//! Statistics that say how sure a comparison is, after Agarwal et al. 2021 (`rliable`): the
//! interquartile mean, the probability of improvement, and percentile intervals from a
//! bootstrap that resamples training seeds, and episodes within each seed.
//!
//! Held-out results are nested: a few training seeds, each evaluated on many episodes. Both
//! levels vary, so the bootstrap resamples both ([`nested_bootstrap`]); two arms that start
//! from the same stage-1 agent of each seed are resampled with the same seeds
//! ([`paired_bootstrap`] with [`Pairing::Seeds`]), so that a ratio of the two keeps its
//! pairing. When every seed of both arms was evaluated on the same held-out scenarios, seeds and
//! scenarios are crossed factors, and [`Pairing::SeedsAndScenarios`] resamples the two
//! independently, the same draws for both arms.
//!
//! About 320 lines of statistics and 300 of tests by hand, in one file so that each estimator
//! is read beside the hand-computed values that check it.

use rand::{Rng, RngExt};

/// A point estimate with a percentile interval.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Interval {
    /// The statistic on the data as observed.
    pub estimate: f64,
    /// Lower end of the interval.
    pub low: f64,
    /// Upper end of the interval.
    pub high: f64,
}

impl Interval {
    /// Whether the interval lies wholly above or wholly below `value`: the difference from it
    /// is resolved at the interval's confidence.
    pub fn excludes(&self, value: f64) -> bool {
        self.low > value || self.high < value
    }
}

/// How a statistic compares two arms, for [`seeds_to_resolve`]: a ratio, compared with 1 on the
/// log scale (where a bootstrap interval of a ratio is roughly symmetric), or a difference,
/// compared with 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Contrast {
    /// `arm / baseline`; no difference is 1.
    Ratio,
    /// `arm − baseline`; no difference is 0.
    Difference,
}

/// A planning figure for an unresolved comparison: how many training seeds the interval would
/// need to exclude no difference if the estimate held and the interval's width on the estimate's
/// side towards no difference shrank as `1 / sqrt(seeds)` (the classical sample size from a
/// pilot study). `None` when the interval already excludes no difference, or when the estimate
/// is no difference itself (or not finite), so that no number of seeds would do. The figure is
/// optimistic where the estimate is a lucky draw, so it is where to start a widening, not a
/// promise.
pub fn seeds_to_resolve(interval: &Interval, contrast: Contrast, seeds: usize) -> Option<usize> {
    let (estimate, low, high) = match contrast {
        Contrast::Ratio => (
            interval.estimate.ln(),
            interval.low.ln(),
            interval.high.ln(),
        ),
        Contrast::Difference => (interval.estimate, interval.low, interval.high),
    };
    if !(estimate.is_finite() && low.is_finite() && high.is_finite())
        || estimate == 0.0
        || low > 0.0
        || high < 0.0
    {
        return None;
    }
    // The side of the interval that crosses no difference, as a share of the distance to it.
    let reach = if estimate < 0.0 {
        (high - estimate) / -estimate
    } else {
        (estimate - low) / estimate
    };
    let needed = seeds as f64 * reach * reach;
    // The smallest whole number of seeds strictly past the boundary.
    Some(needed.floor() as usize + 1)
}

/// Mean of `values`; NaN when empty.
pub fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

/// Interquartile mean: the mean of what is left after cutting `floor(n / 4)` values from each
/// end of the sorted sample (scipy's `trim_mean(x, 0.25)`, as `rliable` computes it). Robust to
/// a bad seed, and less noisy than the median. NaN when empty.
pub fn iqm(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let cut = sorted.len() / 4;
    mean(&sorted[cut..sorted.len() - cut])
}

/// The probability that a draw from `x` beats a draw from `y`, ties counted half: the
/// Mann-Whitney statistic `U / (n m)`, `rliable`'s probability of improvement for one task.
/// Higher is better on both; pass negated failure rates to ask which fails less.
pub fn probability_of_improvement(x: &[f64], y: &[f64]) -> f64 {
    let mut wins = 0.0;
    for a in x {
        for b in y {
            wins += if a > b {
                1.0
            } else if a == b {
                0.5
            } else {
                0.0
            };
        }
    }
    wins / (x.len() * y.len()) as f64
}

/// The `q`-quantile of `sorted` (ascending), interpolating linearly between order statistics
/// (numpy's default).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    let position = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let below = position.floor() as usize;
    let above = position.ceil() as usize;
    let weight = position - below as f64;
    sorted[below] * (1.0 - weight) + sorted[above] * weight
}

/// One nested resample of `groups`: as many groups as there are, drawn with replacement, and
/// within each its values drawn with replacement.
fn resample(groups: &[Vec<f64>], picks: &[usize], rng: &mut impl Rng) -> Vec<Vec<f64>> {
    picks
        .iter()
        .map(|&g| {
            let group = &groups[g];
            (0..group.len())
                .map(|_| group[rng.random_range(0..group.len())])
                .collect()
        })
        .collect()
}

fn percentile_interval(estimate: f64, mut draws: Vec<f64>, confidence: f64) -> Interval {
    draws.retain(|d| d.is_finite());
    draws.sort_by(f64::total_cmp);
    if draws.is_empty() {
        return Interval {
            estimate,
            low: f64::NAN,
            high: f64::NAN,
        };
    }
    let tail = (1.0 - confidence) / 2.0;
    Interval {
        estimate,
        low: quantile(&draws, tail),
        high: quantile(&draws, 1.0 - tail),
    }
}

/// `statistic` of nested data (one group of values per training seed) with a `confidence`
/// percentile interval from `reps` nested resamples: seeds with replacement, then each drawn
/// seed's values with replacement. Non-finite resampled statistics (a ratio over zero, say) are
/// left out of the interval.
pub fn nested_bootstrap(
    groups: &[Vec<f64>],
    reps: usize,
    confidence: f64,
    rng: &mut impl Rng,
    statistic: impl Fn(&[Vec<f64>]) -> f64,
) -> Interval {
    nested_bootstrap_each(groups, reps, confidence, rng, |g| vec![statistic(g)])[0]
}

/// [`nested_bootstrap`] for a statistic with several components (a curve, one value per
/// threshold): every component is computed on the same resamples and gets its own percentile
/// interval, pointwise. The resamples are those [`nested_bootstrap`] draws from the same `rng`.
///
/// # Panics
/// If `statistic` returns vectors of different lengths.
pub fn nested_bootstrap_each(
    groups: &[Vec<f64>],
    reps: usize,
    confidence: f64,
    rng: &mut impl Rng,
    statistic: impl Fn(&[Vec<f64>]) -> Vec<f64>,
) -> Vec<Interval> {
    let estimate = statistic(groups);
    let mut draws = vec![Vec::with_capacity(reps); estimate.len()];
    for _ in 0..reps {
        let picks = indices(groups.len(), rng);
        let drawn = statistic(&resample(groups, &picks, rng));
        assert_eq!(drawn.len(), estimate.len(), "one value per component");
        for (component, value) in draws.iter_mut().zip(drawn) {
            component.push(value);
        }
    }
    estimate
        .into_iter()
        .zip(draws)
        .map(|(e, d)| percentile_interval(e, d, confidence))
        .collect()
}

/// The share of `values` at most `threshold`: their empirical distribution function there.
/// NaN when empty.
pub fn share_at_most(values: &[f64], threshold: f64) -> f64 {
    values.iter().filter(|&&v| v <= threshold).count() as f64 / values.len() as f64
}

/// How [`paired_bootstrap`] draws the two arms' resamples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pairing {
    /// `a[i]` and `b[i]` come from the same training seed: each resample draws one set of seed
    /// indices for both arms, then the values within each arm's seed independently.
    Seeds,
    /// A crossed design: every seed of both arms was evaluated on the same held-out scenarios
    /// in the same order (`a[i][j]` and `b[i][j]` are seed `i`'s episodes on scenario `j`). Each
    /// resample draws one set of seed indices and one set of scenario indices, both with
    /// replacement, and takes the cells where they cross for both arms (Owen 2007, "The
    /// pigeonhole bootstrap"). A scenario's own difficulty, which both arms meet, then cancels
    /// out of a ratio or a difference instead of being drawn once per arm, and the interval
    /// covers another draw of scenarios as well as of seeds. No bootstrap of a crossed design
    /// is exact; this one errs wide (Owen shows its variance mildly conservative).
    SeedsAndScenarios,
}

/// As [`nested_bootstrap`] for a statistic of two arms, resampled together as `pairing` says.
///
/// # Panics
/// If the arms have different numbers of seeds, or, paired by scenario, if any seed of either
/// arm has another number of scenarios than the first.
pub fn paired_bootstrap(
    a: &[Vec<f64>],
    b: &[Vec<f64>],
    pairing: Pairing,
    reps: usize,
    confidence: f64,
    rng: &mut impl Rng,
    statistic: impl Fn(&[Vec<f64>], &[Vec<f64>]) -> f64,
) -> Interval {
    assert_eq!(a.len(), b.len(), "paired arms have the same seeds");
    let scenarios = a.first().map_or(0, Vec::len);
    assert!(
        pairing == Pairing::Seeds || a.iter().chain(b).all(|g| g.len() == scenarios),
        "crossed arms have the same scenarios for every seed"
    );
    let cells = |groups: &[Vec<f64>], seeds: &[usize], columns: &[usize]| -> Vec<Vec<f64>> {
        seeds
            .iter()
            .map(|&s| columns.iter().map(|&c| groups[s][c]).collect())
            .collect()
    };
    let estimate = statistic(a, b);
    let draws = (0..reps)
        .map(|_| {
            let seeds = indices(a.len(), rng);
            let (ra, rb) = match pairing {
                Pairing::Seeds => (resample(a, &seeds, rng), resample(b, &seeds, rng)),
                Pairing::SeedsAndScenarios => {
                    let columns = indices(scenarios, rng);
                    (cells(a, &seeds, &columns), cells(b, &seeds, &columns))
                }
            };
            statistic(&ra, &rb)
        })
        .collect();
    percentile_interval(estimate, draws, confidence)
}

/// As [`paired_bootstrap`] with [`Pairing::Seeds`] for a statistic of any number of arms: each
/// resample draws one set of seed indices for every arm, then each arm's values within each
/// drawn seed independently. `arms[k][i]` is arm `k`'s values of seed `i`.
///
/// # Panics
/// If the arms have different numbers of seeds.
pub fn seed_paired_bootstrap(
    arms: &[&[Vec<f64>]],
    reps: usize,
    confidence: f64,
    rng: &mut impl Rng,
    statistic: impl Fn(&[Vec<Vec<f64>>]) -> f64,
) -> Interval {
    let seeds = arms.first().map_or(0, |a| a.len());
    assert!(
        arms.iter().all(|a| a.len() == seeds),
        "paired arms have the same seeds"
    );
    let whole: Vec<Vec<Vec<f64>>> = arms.iter().map(|a| a.to_vec()).collect();
    let estimate = statistic(&whole);
    let draws = (0..reps)
        .map(|_| {
            let picks = indices(seeds, rng);
            let drawn: Vec<Vec<Vec<f64>>> = arms.iter().map(|a| resample(a, &picks, rng)).collect();
            statistic(&drawn)
        })
        .collect();
    percentile_interval(estimate, draws, confidence)
}

/// The share of the reduction from `baseline` to `bound` that `arm` reaches,
/// `(baseline - arm) / (baseline - bound)`: 1 where the arm does as well as the bound, 0 where
/// it does no better than the baseline; not finite where the bound does not beat the baseline.
pub fn share_of_reduction(baseline: f64, arm: f64, bound: f64) -> f64 {
    let room = baseline - bound;
    if room > 0.0 {
        (baseline - arm) / room
    } else {
        f64::NAN
    }
}

/// `n` indices into `0..n`, drawn with replacement.
fn indices(n: usize, rng: &mut impl Rng) -> Vec<usize> {
    (0..n).map(|_| rng.random_range(0..n)).collect()
}

/// The pooled mean of nested data: every value of every group, each counted once.
pub fn pooled_mean(groups: &[Vec<f64>]) -> f64 {
    let (sum, n) = groups
        .iter()
        .flatten()
        .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    sum / n as f64
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_share_of_a_reduction_by_hand() {
        // VMC fails 0.4, the oracle 0.2, ADV 0.3: half the oracle's reduction.
        assert!((share_of_reduction(0.4, 0.3, 0.2) - 0.5).abs() < 1e-12);
        assert!((share_of_reduction(0.4, 0.2, 0.2) - 1.0).abs() < 1e-12);
        assert!(
            (share_of_reduction(0.4, 0.5, 0.2) + 0.5).abs() < 1e-12,
            "worse than the baseline"
        );
        assert!(share_of_reduction(0.4, 0.3, 0.4).is_nan(), "no room");
    }

    #[test]
    fn a_seed_paired_bootstrap_of_three_arms_draws_the_same_seeds_for_all() {
        use rand::SeedableRng;
        // Each arm's seed i holds the single value i (seed 0: 0, seed 1: 1, ...), so a resample
        // that paired the seeds gives the three arms the same mean, whatever it drew.
        let arm: Vec<Vec<f64>> = (0..6).map(|i| vec![i as f64]).collect();
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(1);
        let spread = seed_paired_bootstrap(&[&arm, &arm, &arm], 500, 0.95, &mut rng, |g| {
            let m: Vec<f64> = g.iter().map(|a| pooled_mean(a)).collect();
            (m[0] - m[1]).abs() + (m[1] - m[2]).abs()
        });
        assert_eq!((spread.low, spread.estimate, spread.high), (0.0, 0.0, 0.0));
        // The share of the reduction: baseline 0.4, arm 0.3, bound 0.2 in every seed.
        let rates = |p: f64| -> Vec<Vec<f64>> {
            (0..5)
                .map(|_| {
                    (0..10)
                        .map(|j| f64::from(u8::from((j as f64) < p * 10.0)))
                        .collect()
                })
                .collect()
        };
        let (base, adv, oracle) = (rates(0.4), rates(0.3), rates(0.2));
        let share = seed_paired_bootstrap(&[&base, &adv, &oracle], 200, 0.95, &mut rng, |g| {
            share_of_reduction(pooled_mean(&g[0]), pooled_mean(&g[1]), pooled_mean(&g[2]))
        });
        assert!((share.estimate - 0.5).abs() < 1e-12);
        assert!(share.low < 0.5 && share.high > 0.5, "{share:?}");
    }

    use super::*;
    use rand::SeedableRng;
    use rand::rngs::Xoshiro256PlusPlus;

    #[test]
    fn seeds_to_resolve_scales_the_interval_as_one_over_the_root_of_the_seeds() {
        // 0.88 [0.68, 1.14] over 10 seeds: ln(1.14 / 0.88) = 0.258874 against -ln 0.88 =
        // 0.127833, a ratio of 2.024993, squared 4.100595, times 10 seeds: 41.006, so 42.
        let ratio = Interval {
            estimate: 0.88,
            low: 0.68,
            high: 1.14,
        };
        assert_eq!(seeds_to_resolve(&ratio, Contrast::Ratio, 10), Some(42));
        // Above 1 the lower side counts: 1.25 [0.9, 2.0] over 5 seeds:
        // ln(1.25 / 0.9) / ln 1.25 = 0.328504 / 0.223144 = 1.472165, squared 2.167269, times 5:
        // 10.836, so 11.
        let above = Interval {
            estimate: 1.25,
            low: 0.9,
            high: 2.0,
        };
        assert_eq!(seeds_to_resolve(&above, Contrast::Ratio, 5), Some(11));
        // A difference of +13.3 [-17.4, 44.9] over 10 seeds: (30.7 / 13.3)^2 x 10 = 53.28, so 54.
        let difference = Interval {
            estimate: 13.3,
            low: -17.4,
            high: 44.9,
        };
        assert_eq!(
            seeds_to_resolve(&difference, Contrast::Difference, 10),
            Some(54)
        );
        // Resolved already, no difference at all, or a baseline that never failed: none.
        let resolved = Interval {
            estimate: 0.74,
            low: 0.60,
            high: 0.92,
        };
        assert_eq!(seeds_to_resolve(&resolved, Contrast::Ratio, 10), None);
        let level = Interval {
            estimate: 1.0,
            low: 0.7,
            high: 1.4,
        };
        assert_eq!(seeds_to_resolve(&level, Contrast::Ratio, 10), None);
        let never = Interval {
            estimate: f64::INFINITY,
            low: 0.5,
            high: f64::INFINITY,
        };
        assert_eq!(seeds_to_resolve(&never, Contrast::Ratio, 10), None);
    }

    /// Ten per-seed scores, and what `rliable` 1.2.0 gives for them.
    const SCORES: [f64; 10] = [3.2, 1.5, 4.8, 2.2, 9.9, 0.4, 3.3, 2.9, 5.1, 3.0];
    const OTHER: [f64; 10] = [2.1, 1.0, 3.9, 2.2, 4.4, 0.3, 2.5, 3.1, 1.9, 2.6];

    #[test]
    fn iqm_cuts_a_quarter_from_each_end_by_hand() {
        // Sorted: 0.4 1.5 2.2 2.9 3.0 3.2 3.3 4.8 5.1 9.9; cut 2 each end: mean of 2.2..4.8.
        let expected = (2.2 + 2.9 + 3.0 + 3.2 + 3.3 + 4.8) / 6.0;
        assert!((iqm(&SCORES) - expected).abs() < 1e-12);
        assert_eq!(iqm(&[1.0, 2.0, 3.0]), 2.0, "n = 3 cuts nothing");
        assert_eq!(iqm(&[5.0, 1.0, 2.0, 100.0]), 3.5, "n = 4 cuts one each end");
    }

    #[test]
    fn probability_of_improvement_counts_ties_half_by_hand() {
        // Pairs: (2>1) (2=2) (2<3) (4>1) (4>2) (4>3): 4 wins and a tie over 6.
        assert!(
            (probability_of_improvement(&[2.0, 4.0], &[1.0, 2.0, 3.0]) - 4.5 / 6.0).abs() < 1e-12
        );
        assert_eq!(probability_of_improvement(&[1.0], &[1.0]), 0.5);
    }

    #[test]
    fn quantiles_interpolate_as_numpy_by_hand() {
        let sorted = [1.0, 2.0, 4.0, 8.0];
        assert_eq!(quantile(&sorted, 0.0), 1.0);
        assert_eq!(quantile(&sorted, 1.0), 8.0);
        // Position 0.5 * 3 = 1.5: halfway between 2 and 4.
        assert_eq!(quantile(&sorted, 0.5), 3.0);
        // Position 0.25 * 3 = 0.75: 1 + 0.75 * (2 - 1).
        assert_eq!(quantile(&sorted, 0.25), 1.75);
    }

    #[test]
    fn a_bootstrap_of_identical_values_has_no_width_and_one_seed_is_reproducible() {
        let groups = vec![vec![0.25; 5]; 4];
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let i = nested_bootstrap(&groups, 200, 0.95, &mut rng, pooled_mean);
        assert_eq!((i.estimate, i.low, i.high), (0.25, 0.25, 0.25));
        let wide = vec![vec![0.0, 1.0], vec![1.0, 1.0], vec![0.0, 0.0]];
        let a = nested_bootstrap(
            &wide,
            500,
            0.95,
            &mut Xoshiro256PlusPlus::seed_from_u64(7),
            pooled_mean,
        );
        let b = nested_bootstrap(
            &wide,
            500,
            0.95,
            &mut Xoshiro256PlusPlus::seed_from_u64(7),
            pooled_mean,
        );
        assert_eq!(a, b);
        assert!(a.low < a.estimate && a.estimate < a.high, "{a:?}");
        assert!(a.excludes(1.5) && !a.excludes(0.5));
    }

    /// Against `rliable` 1.2.0 on the same ten scores, one task (`metrics.aggregate_iqm`,
    /// `metrics.probability_of_improvement`, and `library.get_interval_estimates` with 200,000
    /// stratified bootstrap repetitions: IQM [2.1167, 4.9167], mean [2.28, 5.31]). With one
    /// value per seed, the nested bootstrap is rliable's bootstrap over runs; the intervals
    /// agree to Monte Carlo error (the IQM's resamples fall on sixths, so to one step of 1/6).
    #[test]
    fn agrees_with_rliable_on_fixed_scores() {
        assert!((iqm(&SCORES) - 3.233333333333334).abs() < 1e-12);
        assert!((mean(&SCORES) - 3.63).abs() < 1e-12);
        assert!((probability_of_improvement(&SCORES, &OTHER) - 0.675).abs() < 1e-12);
        let groups: Vec<Vec<f64>> = SCORES.iter().map(|&v| vec![v]).collect();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(2021);
        let by_iqm = |g: &[Vec<f64>]| iqm(&g.iter().map(|v| v[0]).collect::<Vec<_>>());
        let i = nested_bootstrap(&groups, 100_000, 0.95, &mut rng, by_iqm);
        assert!((i.estimate - 3.233333333333334).abs() < 1e-12);
        assert!((i.low - 2.1166666666666667).abs() < 0.17, "{i:?}");
        assert!((i.high - 4.916666666666667).abs() < 0.17, "{i:?}");
        let m = nested_bootstrap(&groups, 100_000, 0.95, &mut rng, pooled_mean);
        assert!(
            (m.low - 2.28).abs() < 0.05 && (m.high - 5.31).abs() < 0.05,
            "{m:?}"
        );
    }

    /// Paired arms keep their pairing: arm b is arm a plus one in every seed, and the seeds
    /// differ a lot while the episodes within a seed do not, so the difference of the two arms'
    /// means is exactly one in every resample that draws the same seeds for both.
    #[test]
    fn a_paired_bootstrap_draws_the_same_seeds_for_both_arms() {
        let a = vec![vec![0.0, 0.0], vec![5.0, 5.0], vec![1.0, 1.0]];
        let b: Vec<Vec<f64>> = a
            .iter()
            .map(|g| g.iter().map(|v| v + 1.0).collect())
            .collect();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let difference = |x: &[Vec<f64>], y: &[Vec<f64>]| pooled_mean(y) - pooled_mean(x);
        let paired = paired_bootstrap(&a, &b, Pairing::Seeds, 300, 0.95, &mut rng, difference);
        for end in [paired.estimate, paired.low, paired.high] {
            assert!((end - 1.0).abs() < 1e-12, "{paired:?}");
        }
        // Drawn without the pairing, the seeds' spread would show in the difference.
        let spread_a = nested_bootstrap(&a, 300, 0.95, &mut rng, pooled_mean);
        assert!(spread_a.high - spread_a.low > 1.0, "{spread_a:?}");
    }

    /// Crossed arms keep both pairings: arm b is arm a plus one on every cell, where both the
    /// seeds and the scenarios differ a lot, so the difference of the two arms' means is exactly
    /// one in every resample that draws the same seeds and scenarios for both. Resampling each
    /// arm's scenarios on their own, as the nested bootstrap does, shows the scenarios' spread.
    #[test]
    fn a_crossed_bootstrap_draws_the_same_seeds_and_scenarios_for_both_arms() {
        let a = vec![
            vec![0.0, 9.0, 3.0],
            vec![5.0, 14.0, 8.0],
            vec![1.0, 10.0, 4.0],
        ];
        let b: Vec<Vec<f64>> = a
            .iter()
            .map(|g| g.iter().map(|v| v + 1.0).collect())
            .collect();
        let difference = |x: &[Vec<f64>], y: &[Vec<f64>]| pooled_mean(y) - pooled_mean(x);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
        let crossed = paired_bootstrap(
            &a,
            &b,
            Pairing::SeedsAndScenarios,
            300,
            0.95,
            &mut rng,
            difference,
        );
        for end in [crossed.estimate, crossed.low, crossed.high] {
            assert!((end - 1.0).abs() < 1e-12, "{crossed:?}");
        }
        let nested = paired_bootstrap(&a, &b, Pairing::Seeds, 300, 0.95, &mut rng, difference);
        assert!(nested.high - nested.low > 1.0, "{nested:?}");
        // The scenarios are resampled too: one arm alone (a difference from a constant) spreads
        // with one seed only, where a seed resample cannot move it.
        let one_seed = [a[0].clone()];
        let zero = [vec![0.0; 3]];
        let alone = paired_bootstrap(
            &one_seed,
            &zero,
            Pairing::SeedsAndScenarios,
            2000,
            0.95,
            &mut rng,
            |x, _| pooled_mean(x),
        );
        // Means of three draws from {0, 3, 9}: 0 and 9 each with probability 1/27.
        assert_eq!(alone.estimate, 4.0);
        assert!(alone.low == 0.0 && alone.high == 9.0, "{alone:?}");
    }

    #[test]
    fn the_share_at_most_a_threshold_by_hand() {
        let rates = [0.5, 0.0, 0.25];
        assert_eq!(share_at_most(&rates, -0.1), 0.0);
        assert_eq!(share_at_most(&rates, 0.0), 1.0 / 3.0);
        assert_eq!(share_at_most(&rates, 0.2), 1.0 / 3.0);
        assert_eq!(share_at_most(&rates, 0.25), 2.0 / 3.0);
        assert_eq!(share_at_most(&rates, 0.5), 1.0);
        assert!(share_at_most(&[], 0.5).is_nan());
    }

    #[test]
    fn a_curve_is_bootstrapped_on_the_resamples_of_each_of_its_points() {
        let groups = vec![
            vec![0.0, 1.0, 1.0],
            vec![0.0, 0.0],
            vec![1.0, 1.0, 1.0, 0.0],
        ];
        let mean_of = |g: &[Vec<f64>]| -> Vec<f64> { g.iter().map(|s| mean(s)).collect() };
        // Two components: the lowest and the highest seed mean of each resample.
        let lowest = |g: &[Vec<f64>]| mean_of(g).into_iter().fold(f64::INFINITY, f64::min);
        let highest = |g: &[Vec<f64>]| mean_of(g).into_iter().fold(f64::NEG_INFINITY, f64::max);
        let rng = || Xoshiro256PlusPlus::seed_from_u64(11);
        let both = nested_bootstrap_each(&groups, 500, 0.9, &mut rng(), |g| {
            vec![lowest(g), highest(g)]
        });
        // Observed: seed means 2/3, 0 and 3/4.
        assert_eq!((both[0].estimate, both[1].estimate), (0.0, 0.75));
        // Each component's interval is the one its own bootstrap gives from the same stream.
        assert_eq!(
            both[0],
            nested_bootstrap(&groups, 500, 0.9, &mut rng(), lowest)
        );
        assert_eq!(
            both[1],
            nested_bootstrap(&groups, 500, 0.9, &mut rng(), highest)
        );
        assert!(both[0].low <= both[0].high && both[1].low <= both[1].high);
    }

    #[test]
    #[should_panic(expected = "the same scenarios")]
    fn a_crossed_bootstrap_refuses_seeds_with_other_scenarios() {
        let a = vec![vec![0.0, 1.0], vec![1.0]];
        paired_bootstrap(
            &a,
            &a,
            Pairing::SeedsAndScenarios,
            10,
            0.95,
            &mut Xoshiro256PlusPlus::seed_from_u64(1),
            |x, _| pooled_mean(x),
        );
    }
}
