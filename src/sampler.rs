//! Episode acceptance rules, as pure functions of the predicted failure probability.
//!
//! Every episode is judged once, after its first `prefix_len` steps (or earlier, if it ends
//! before that: an episode that has already ended cannot be rejected). Vanilla Monte Carlo is
//! the rule "always accept"; it and every control rule go through exactly the same message and
//! bookkeeping as the CoachNet rule, so the sampling schemes differ only in the acceptance
//! probability.
//!
//! About 340 lines of rules and 270 of tests by hand, in one file so that each rule is read
//! beside the hand-computed values that check it.

use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

use crate::config::{MuScheduleKind, SamplerConfig, SamplerRule};

/// CoachNet's acceptance probability `p = min(f^alpha + mu, 1)`, with `f` clamped to [0, 1].
/// `alpha = 0` gives `p = 1` (f^0 = 1, even for f = 0); `mu = 1` gives `p = 1`.
pub fn acceptance_probability(failure_probability: f32, alpha: f32, mu: f32) -> f32 {
    (failure_probability.clamp(0.0, 1.0).powf(alpha) + mu).min(1.0)
}

/// Sampling for learnability's weight of a prefix, `f (1 - f)` with `f` clamped to [0, 1]: 0.25
/// at `f = 0.5`, 0 for a sure failure or a sure success.
pub fn learnability_weight(failure_probability: f32) -> f32 {
    let f = failure_probability.clamp(0.0, 1.0);
    f * (1.0 - f)
}

/// The learnability rule's acceptance probability, `min(scale * f (1 - f), 1)`. A weight of 0
/// gives 0 at any scale.
pub fn learnability_probability(failure_probability: f32, scale: f32) -> f32 {
    let w = learnability_weight(failure_probability);
    if w <= 0.0 { 0.0 } else { (scale * w).min(1.0) }
}

/// The scale at which `mean(min(scale * w_i, 1))` over `weights` equals `target`: the learnability
/// rule's scale that holds the acceptance rate at `target` on the recent prefixes. Infinite when
/// the target is out of reach (more than the share of non-zero weights); 0 for a target of 0.
pub fn matching_scale(weights: impl IntoIterator<Item = f32>, target: f32) -> f32 {
    let mut w: Vec<f64> = weights.into_iter().map(|x| x.max(0.0) as f64).collect();
    let n = w.len();
    if n == 0 || target <= 0.0 {
        return 0.0;
    }
    w.sort_by(|a, b| b.total_cmp(a));
    let goal = target as f64 * n as f64;
    // With the k largest weights capped at 1, the mean is (k + scale * rest) / n; find the k
    // whose scale is consistent (capped ones at or above 1, the rest below).
    let mut rest: f64 = w.iter().sum();
    for k in 0..n {
        if rest > 0.0 {
            let scale = (goal - k as f64) / rest;
            if scale * w[k] < 1.0 && (k == 0 || scale * w[k - 1] >= 1.0) {
                return scale.max(0.0) as f32;
            }
        }
        rest -= w[k];
    }
    let reachable = w.iter().filter(|&&x| x > 0.0).count();
    if goal <= reachable as f64 {
        // Every non-zero weight capped: the smallest scale that caps them all.
        (1.0 / w[reachable - 1]) as f32
    } else {
        f32::INFINITY
    }
}

/// Prefixes the learnability rule matches its scale on.
pub const LEARNABILITY_WINDOW: usize = 200;

/// An acceptance rate over a run, as `(env_steps, rate)` points in step order: each the rate over
/// the update window that ended at `env_steps` (in an experiment, ADV's `sampler/acceptance_rate`
/// of the same seed).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AcceptanceCurve(pub Vec<(u64, f32)>);

impl AcceptanceCurve {
    /// The curve of a run's update windows, `(env_steps at the window's end, verdicts,
    /// rejections)` in step order, merged until each point rests on at least `min_verdicts`
    /// verdicts (a short tail joins the point before it), so that the rate followed is not that
    /// of two or three episodes.
    pub fn from_windows(windows: &[(u64, u64, u64)], min_verdicts: u64) -> AcceptanceCurve {
        let mut points: Vec<(u64, u64, u64)> = Vec::new();
        let (mut verdicts, mut rejected) = (0, 0);
        for &(step, v, r) in windows {
            verdicts += v;
            rejected += r;
            if verdicts >= min_verdicts.max(1) {
                points.push((step, verdicts, rejected));
                (verdicts, rejected) = (0, 0);
            }
        }
        if verdicts > 0 {
            let step = windows.last().map_or(0, |w| w.0);
            match points.last_mut() {
                Some(last) => *last = (step, last.1 + verdicts, last.2 + rejected),
                None => points.push((step, verdicts, rejected)),
            }
        }
        AcceptanceCurve(
            points
                .into_iter()
                .map(|(step, v, r)| (step, 1.0 - r as f32 / v as f32))
                .collect(),
        )
    }

    /// The rate at `step`: that of the first window that ends at or after `step`, the last one
    /// past the end, 1 for an empty curve.
    pub fn rate_at(&self, step: u64) -> f32 {
        let points = &self.0;
        let i = points.partition_point(|&(s, _)| s < step);
        points
            .get(i)
            .or(points.last())
            .map_or(1.0, |&(_, rate)| rate.clamp(0.0, 1.0))
    }
}

/// How `mu` moves from `mu0` to 1 over stage 2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum MuSchedule {
    /// `mu = mu0` throughout.
    Constant {
        /// The value.
        mu0: f32,
    },
    /// `mu = mu0 + (1 - mu0) * min(step / ramp_steps, 1)`.
    Linear {
        /// Starting value.
        mu0: f32,
        /// Steps until `mu` reaches 1.
        ramp_steps: u64,
    },
}

impl MuSchedule {
    /// `mu` after `step` environment steps.
    pub fn mu(&self, step: u64) -> f32 {
        match *self {
            MuSchedule::Constant { mu0 } => mu0,
            MuSchedule::Linear { mu0, ramp_steps } => {
                let progress = (step as f64 / ramp_steps.max(1) as f64).min(1.0) as f32;
                mu0 + (1.0 - mu0) * progress
            }
        }
    }
}

/// The acceptance rule applied by the Judge stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum AcceptanceRule {
    /// Vanilla Monte Carlo: every episode is accepted (p = 1).
    AlwaysAccept,
    /// Adversarial sampling: `p = min(f^alpha + mu, 1)` with a scheduled `mu`.
    CoachNet {
        /// Exponent on `f`.
        alpha: f32,
        /// The schedule of `mu`.
        schedule: MuSchedule,
        /// `mu` now (set from the schedule every step).
        mu: f32,
    },
    /// The control for rejecting at all: `p` = the curve's rate at this step, whatever the
    /// prefix.
    AtRandom {
        /// The acceptance rate to follow.
        curve: AcceptanceCurve,
        /// The rate now (set every step).
        rate: f32,
    },
    /// The oracle: ADV's `p = min(f^alpha + mu, 1)` and schedule, with `f` the truth: 1 if the
    /// episode failed within `horizon` steps, else 0. The verdict waits until the episode ends or
    /// reaches the horizon, so a success is kept with probability `mu` and a failure always.
    Oracle {
        /// Exponent on `f` (with `f` 0 or 1, it only matters at `alpha = 0`, where `p = 1`).
        alpha: f32,
        /// The schedule of `mu`.
        schedule: MuSchedule,
        /// `mu` now (set from the schedule every step).
        mu: f32,
        /// Steps within which a failure counts, CoachNet's horizon `H`.
        horizon: u32,
    },
    /// Sampling for learnability: `p = min(scale * f (1 - f), 1)`, the scale matched on the last
    /// [`LEARNABILITY_WINDOW`] prefixes so that the acceptance rate follows the curve.
    Learnability {
        /// The acceptance rate to follow.
        curve: AcceptanceCurve,
        /// The target rate now (set every step).
        rate: f32,
        /// `f (1 - f)` of the most recent scored prefixes.
        recent: VecDeque<f32>,
    },
}

impl MuSchedule {
    /// The schedule of a sampler config over a run of `total_steps` (stage 2's budget in an
    /// experiment): a linear ramp runs `mu_ramp_steps`, or `mu_ramp_share` of the run where
    /// that is 0.
    pub fn from_config(config: &SamplerConfig, total_steps: u64) -> MuSchedule {
        match config.mu_schedule {
            MuScheduleKind::Constant => MuSchedule::Constant { mu0: config.mu0 },
            MuScheduleKind::Linear => MuSchedule::Linear {
                mu0: config.mu0,
                ramp_steps: if config.mu_ramp_steps == 0 {
                    ((config.mu_ramp_share * total_steps as f64).round() as u64).max(1)
                } else {
                    config.mu_ramp_steps
                },
            },
        }
    }
}

impl AcceptanceRule {
    /// The rule of a sampler config; `total_steps` is the default ramp length, `curve` the
    /// acceptance rate that the random and learnability rules follow (`None` for the others),
    /// and `horizon` the steps within which the oracle counts a failure (CoachNet's `H`).
    pub fn from_config(
        config: &SamplerConfig,
        total_steps: u64,
        curve: Option<AcceptanceCurve>,
        horizon: u32,
    ) -> AcceptanceRule {
        let curve = curve.unwrap_or_default();
        let schedule = || MuSchedule::from_config(config, total_steps);
        match config.rule {
            SamplerRule::Vmc | SamplerRule::Plr | SamplerRule::Stratum => {
                AcceptanceRule::AlwaysAccept
            }
            SamplerRule::Random => AcceptanceRule::AtRandom {
                rate: curve.rate_at(0),
                curve,
            },
            SamplerRule::Learnability => AcceptanceRule::Learnability {
                rate: curve.rate_at(0),
                curve,
                recent: VecDeque::with_capacity(LEARNABILITY_WINDOW),
            },
            SamplerRule::Coachnet => {
                let schedule = schedule();
                AcceptanceRule::CoachNet {
                    alpha: config.alpha,
                    schedule,
                    mu: schedule.mu(0),
                }
            }
            SamplerRule::Oracle => {
                let schedule = schedule();
                AcceptanceRule::Oracle {
                    alpha: config.alpha,
                    schedule,
                    mu: schedule.mu(0),
                    horizon,
                }
            }
        }
    }

    /// The episode step at which the rule judges an episode that is still running: the prefix
    /// for every rule but the oracle, which waits for the outcome up to its horizon.
    pub fn verdict_step(&self, prefix_len: u32) -> u32 {
        match self {
            AcceptanceRule::Oracle { horizon, .. } => (*horizon).max(prefix_len),
            _ => prefix_len,
        }
    }

    /// Whether the verdict waits past the prefix for the episode's outcome (the oracle).
    pub fn waits_for_outcome(&self) -> bool {
        matches!(self, AcceptanceRule::Oracle { .. })
    }

    /// The acceptance probability for a predicted failure probability `f` (`None` when no
    /// predictor scored the episode: then it is accepted).
    pub fn acceptance_probability(&self, failure_probability: Option<f32>) -> f32 {
        match (self, failure_probability) {
            (AcceptanceRule::AlwaysAccept, _) => 1.0,
            (AcceptanceRule::AtRandom { rate, .. }, _) => *rate,
            (_, None) => 1.0,
            (
                AcceptanceRule::CoachNet { alpha, mu, .. }
                | AcceptanceRule::Oracle { alpha, mu, .. },
                Some(f),
            ) => acceptance_probability(f, *alpha, *mu),
            (AcceptanceRule::Learnability { rate, recent, .. }, Some(f)) => {
                if recent.is_empty() {
                    *rate
                } else {
                    learnability_probability(f, matching_scale(recent.iter().copied(), *rate))
                }
            }
        }
    }

    /// Judges one prefix: its acceptance probability, after which the rule remembers it (the
    /// learnability rule matches its scale on the recent prefixes).
    pub fn judge(&mut self, failure_probability: Option<f32>) -> f32 {
        let p = self.acceptance_probability(failure_probability);
        if let (AcceptanceRule::Learnability { recent, .. }, Some(f)) = (self, failure_probability)
        {
            if recent.len() == LEARNABILITY_WINDOW {
                recent.pop_front();
            }
            recent.push_back(learnability_weight(f));
        }
        p
    }

    /// Moves `mu` (or the followed rate) to its value after `step` environment steps.
    pub fn advance(&mut self, step: u64) {
        match self {
            AcceptanceRule::AlwaysAccept => {}
            AcceptanceRule::CoachNet { schedule, mu, .. }
            | AcceptanceRule::Oracle { schedule, mu, .. } => *mu = schedule.mu(step),
            AcceptanceRule::AtRandom { curve, rate }
            | AcceptanceRule::Learnability { curve, rate, .. } => *rate = curve.rate_at(step),
        }
    }

    /// `mu` now (1 for the rules without one).
    pub fn mu(&self) -> f32 {
        match self {
            AcceptanceRule::CoachNet { mu, .. } | AcceptanceRule::Oracle { mu, .. } => *mu,
            _ => 1.0,
        }
    }

    /// Whether episodes are scored by a predictor.
    pub fn needs_scores(&self) -> bool {
        matches!(
            self,
            AcceptanceRule::CoachNet { .. } | AcceptanceRule::Learnability { .. }
        )
    }

    /// Whether the rule follows an acceptance curve (random and learnability).
    pub fn follows_curve(&self) -> bool {
        matches!(
            self,
            AcceptanceRule::AtRandom { .. } | AcceptanceRule::Learnability { .. }
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sampler(rule: SamplerRule, schedule: MuScheduleKind) -> SamplerConfig {
        SamplerConfig {
            rule,
            prefix_len: 5,
            alpha: 2.0,
            mu0: 0.2,
            mu_schedule: schedule,
            mu_ramp_steps: 0,
            mu_ramp_share: 1.0,
            hard_share: 0.5,
        }
    }

    /// With no ramp length in steps, the ramp runs over `mu_ramp_share` of the run: a quarter
    /// of 1,000 steps takes `mu` from 0.2 to 1 by step 250 (0.6 at 125), and a set
    /// `mu_ramp_steps` wins over the share.
    #[test]
    fn the_mu_ramp_runs_over_its_share_of_the_run() {
        let config = SamplerConfig {
            mu_ramp_share: 0.25,
            ..sampler(SamplerRule::Coachnet, MuScheduleKind::Linear)
        };
        let mut rule = AcceptanceRule::from_config(&config, 1000, None, 300);
        rule.advance(125);
        assert!((rule.mu() - 0.6).abs() < 1e-6, "{}", rule.mu());
        rule.advance(250);
        assert_eq!(rule.mu(), 1.0);
        let steps = SamplerConfig {
            mu_ramp_steps: 500,
            ..config
        };
        let mut rule = AcceptanceRule::from_config(&steps, 1000, None, 300);
        rule.advance(250);
        assert!((rule.mu() - 0.6).abs() < 1e-6, "{}", rule.mu());
    }

    #[test]
    fn vmc_accepts_with_probability_one() {
        let rule = AcceptanceRule::from_config(
            &sampler(SamplerRule::Vmc, MuScheduleKind::Linear),
            100,
            None,
            300,
        );
        assert_eq!(rule.acceptance_probability(None), 1.0);
        assert_eq!(rule.acceptance_probability(Some(0.0)), 1.0);
    }

    #[test]
    fn acceptance_probability_by_hand() {
        // p = min(f^alpha + mu, 1)
        let close = |a: f32, b: f32| (a - b).abs() < 1e-6;
        assert!(close(acceptance_probability(0.5, 1.0, 0.1), 0.6));
        assert!(close(acceptance_probability(0.5, 2.0, 0.1), 0.35));
        assert_eq!(acceptance_probability(0.9, 1.0, 0.5), 1.0, "capped at 1");
        assert!(
            close(acceptance_probability(0.0, 1.0, 0.05), 0.05),
            "f = 0: only mu"
        );
        assert_eq!(acceptance_probability(1.0, 3.0, 0.05), 1.0, "f = 1: always");
        assert_eq!(
            acceptance_probability(0.0, 0.0, 0.05),
            1.0,
            "alpha = 0: f^0 = 1"
        );
        assert_eq!(acceptance_probability(0.3, 0.0, 0.05), 1.0);
        assert_eq!(acceptance_probability(0.2, 1.0, 1.0), 1.0, "mu = 1: VMC");
        assert!((acceptance_probability(0.25, 0.5, 0.0) - 0.5).abs() < 1e-7);
    }

    #[test]
    fn mu_schedules_by_hand() {
        let constant = MuSchedule::Constant { mu0: 0.3 };
        assert_eq!(constant.mu(0), 0.3);
        assert_eq!(constant.mu(1_000_000), 0.3);
        let linear = MuSchedule::Linear {
            mu0: 0.2,
            ramp_steps: 1000,
        };
        assert_eq!(linear.mu(0), 0.2);
        assert!((linear.mu(250) - 0.4).abs() < 1e-6);
        assert!((linear.mu(500) - 0.6).abs() < 1e-6);
        assert_eq!(linear.mu(1000), 1.0);
        assert_eq!(linear.mu(5000), 1.0, "stays at 1");
    }

    #[test]
    fn the_coachnet_rule_follows_its_schedule() {
        let mut rule = AcceptanceRule::from_config(
            &sampler(SamplerRule::Coachnet, MuScheduleKind::Linear),
            100,
            None,
            300,
        );
        assert_eq!(rule.mu(), 0.2);
        assert!((rule.acceptance_probability(Some(0.5)) - 0.45).abs() < 1e-6);
        assert_eq!(
            rule.acceptance_probability(None),
            1.0,
            "unscored episodes are kept"
        );
        rule.advance(50);
        assert!((rule.mu() - 0.6).abs() < 1e-6);
        rule.advance(100);
        assert_eq!(
            rule.acceptance_probability(Some(0.0)),
            1.0,
            "mu = 1 at the end: VMC"
        );
    }

    /// The oracle keeps a failure always and a success with probability `mu`, waits for the
    /// outcome up to its horizon, and follows ADV's schedule.
    #[test]
    fn the_oracle_keeps_failures_and_successes_at_mu() {
        let mut rule = AcceptanceRule::from_config(
            &sampler(SamplerRule::Oracle, MuScheduleKind::Linear),
            100,
            None,
            300,
        );
        assert!(rule.waits_for_outcome() && !rule.needs_scores() && !rule.follows_curve());
        assert_eq!(rule.verdict_step(5), 300, "the horizon, not the prefix");
        assert_eq!(rule.judge(Some(1.0)), 1.0, "a failure is kept");
        assert!((rule.judge(Some(0.0)) - 0.2).abs() < 1e-7, "a success: mu0");
        rule.advance(50);
        assert!((rule.judge(Some(0.0)) - 0.6).abs() < 1e-6, "mu half-way up");
        assert_eq!(rule.judge(Some(1.0)), 1.0);
        // Over many draws a success is kept at mu's rate.
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(7);
        let p = rule.judge(Some(0.0));
        let kept = (0..100_000).filter(|_| rng.random::<f32>() < p).count();
        assert!((kept as f64 / 1e5 - 0.6).abs() < 0.01, "{kept}");
        // Every other rule judges at the prefix.
        let adv = AcceptanceRule::from_config(
            &sampler(SamplerRule::Coachnet, MuScheduleKind::Linear),
            100,
            None,
            300,
        );
        assert_eq!(adv.verdict_step(5), 5);
        assert!(!adv.waits_for_outcome());
        let stratum = AcceptanceRule::from_config(
            &sampler(SamplerRule::Stratum, MuScheduleKind::Linear),
            100,
            None,
            300,
        );
        assert_eq!(
            stratum,
            AcceptanceRule::AlwaysAccept,
            "the stratum rule keeps all"
        );
    }

    #[test]
    fn the_learnability_weight_and_probability_by_hand() {
        assert_eq!(learnability_weight(0.5), 0.25);
        assert!((learnability_weight(0.1) - 0.09).abs() < 1e-7);
        assert_eq!(learnability_weight(0.0), 0.0);
        assert_eq!(learnability_weight(1.0), 0.0);
        assert_eq!(learnability_weight(1.7), 0.0, "clamped to 1");
        assert!((learnability_probability(0.5, 2.0) - 0.5).abs() < 1e-7);
        assert_eq!(learnability_probability(0.5, 8.0), 1.0, "capped at 1");
        assert_eq!(
            learnability_probability(0.0, f32::INFINITY),
            0.0,
            "w = 0: never"
        );
        assert_eq!(learnability_probability(0.2, f32::INFINITY), 1.0);
    }

    #[test]
    fn the_matching_scale_by_hand() {
        // Weights 0.25, 0.09, 0.16 (f = 0.5, 0.1, 0.2); target 0.5: no cap binds,
        // scale = 0.5 * 3 / 0.5 = 3, giving 0.75 + 0.27 + 0.48 = 1.5 = 0.5 * 3.
        let w = [0.25, 0.09, 0.16];
        assert!((matching_scale(w, 0.5) - 3.0).abs() < 1e-6);
        // Target 0.8: 2.4 accepted of 3. Capping 0.25 (k = 1): scale = 1.4 / 0.25 = 5.6, and
        // 5.6 * 0.25 = 1.4 >= 1, 5.6 * 0.16 = 0.896 < 1: consistent.
        let s = matching_scale(w, 0.8);
        assert!((s - 5.6).abs() < 1e-5, "{s}");
        let mean: f32 = w.iter().map(|&x| (s * x).min(1.0)).sum::<f32>() / 3.0;
        assert!((mean - 0.8).abs() < 1e-6);
        // A target the weights cannot reach: half are zero.
        assert_eq!(matching_scale([0.25, 0.0], 0.75), f32::INFINITY);
        // Exactly reachable: every non-zero weight capped.
        assert_eq!(matching_scale([0.25, 0.0], 0.5), 4.0);
        assert_eq!(matching_scale(w, 0.0), 0.0);
        assert_eq!(matching_scale([], 0.5), 0.0);
    }

    #[test]
    fn an_acceptance_curve_gives_the_rate_of_the_window_holding_the_step() {
        let curve = AcceptanceCurve(vec![(100, 0.9), (200, 0.6), (300, 0.8)]);
        assert_eq!(curve.rate_at(0), 0.9);
        assert_eq!(curve.rate_at(100), 0.9);
        assert_eq!(curve.rate_at(101), 0.6);
        assert_eq!(curve.rate_at(300), 0.8);
        assert_eq!(curve.rate_at(10_000), 0.8, "past the end: the last");
        assert_eq!(AcceptanceCurve::default().rate_at(5), 1.0);
    }

    #[test]
    fn an_acceptance_curve_merges_windows_until_it_has_enough_verdicts() {
        // (step, verdicts, rejected): 2 + 0 + 3 = 5 verdicts by step 300 (2 rejected), then 6 by
        // step 400 (3 rejected), then a tail of 1 that joins the last point.
        let windows = [
            (100, 2, 2),
            (200, 0, 0),
            (300, 3, 0),
            (400, 6, 3),
            (500, 1, 1),
        ];
        let curve = AcceptanceCurve::from_windows(&windows, 5);
        assert_eq!(curve.0, vec![(300, 0.6), (500, 1.0 - 4.0 / 7.0)]);
        let single = AcceptanceCurve::from_windows(&[(100, 2, 1), (200, 1, 0)], 10);
        assert_eq!(single.0, vec![(200, 1.0 - 1.0 / 3.0)]);
        assert!(
            AcceptanceCurve::from_windows(&[(100, 0, 0)], 10)
                .0
                .is_empty()
        );
    }

    #[test]
    fn the_random_rule_ignores_the_prefix_and_follows_its_curve() {
        let curve = AcceptanceCurve(vec![(100, 0.9), (200, 0.6)]);
        let mut rule = AcceptanceRule::from_config(
            &sampler(SamplerRule::Random, MuScheduleKind::Linear),
            200,
            Some(curve),
            300,
        );
        assert!(!rule.needs_scores());
        assert_eq!(rule.judge(Some(0.99)), 0.9);
        assert_eq!(rule.judge(None), 0.9);
        rule.advance(150);
        assert_eq!(rule.judge(Some(0.0)), 0.6);
    }

    #[test]
    fn the_learnability_rule_matches_its_rate_on_recent_prefixes() {
        let curve = AcceptanceCurve(vec![(1000, 0.5)]);
        let mut rule = AcceptanceRule::from_config(
            &sampler(SamplerRule::Learnability, MuScheduleKind::Linear),
            1000,
            Some(curve),
            300,
        );
        assert!(rule.needs_scores());
        // Nothing seen yet: the target rate itself.
        assert_eq!(rule.judge(Some(0.5)), 0.5);
        rule.judge(Some(0.1));
        rule.judge(Some(0.2));
        // Recent weights 0.25, 0.09, 0.16: scale 3, so f = 0.5 gets 0.75, f = 0.1 gets 0.27.
        assert!((rule.acceptance_probability(Some(0.5)) - 0.75).abs() < 1e-6);
        assert!((rule.acceptance_probability(Some(0.1)) - 0.27).abs() < 1e-6);
        assert_eq!(
            rule.acceptance_probability(Some(1.0)),
            0.0,
            "sure failures: never"
        );
        assert_eq!(rule.acceptance_probability(None), 1.0, "unscored: kept");
    }
}
