//! An arm's failure profile: rliable's performance profile (Agarwal et al. 2021), read for
//! failures. At each threshold τ, the share of training seeds whose agent failed on at most τ of
//! its held-out episodes, with a pointwise interval from the same nested bootstrap as the rest of
//! the report (seeds, then each seed's episodes).
//!
//! A failure ratio says how much less an arm fails on average; the profile says for which
//! seeds. An arm whose curve lies above another's everywhere fails less on every share of
//! seeds; one that only lifts the curve's right end rescues the worst seeds and leaves the
//! others as they were; curves that cross say the average hides a trade.

use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use serde::Serialize;

use crate::config::Arm;
use crate::report::intervals::{BOOTSTRAP_REPS, CONFIDENCE, comparison_seed, groups};
use crate::stats::{Interval, mean, nested_bootstrap_each, share_at_most};
use crate::train::summary::CheckpointEvaluation;

/// Steps of the threshold grid over [0, 1]: every hundredth, so that with 100 held-out episodes
/// per seed each possible failure rate is a threshold and the curve is the exact step function.
pub const PROFILE_STEPS: usize = 100;

/// One arm's failure profile at one checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FailureProfile {
    /// The arm.
    pub arm: Arm,
    /// The checkpoint, in environment steps of stage 2.
    pub env_steps: u64,
    /// Training seeds in the profile.
    pub seeds: usize,
    /// The thresholds τ, failure rates from 0 to 1 (`PROFILE_STEPS + 1` of them).
    pub thresholds: Vec<f64>,
    /// At each threshold, the share of seeds whose held-out failure rate is at most τ, with its
    /// 95 % interval; non-decreasing in τ, and 1 at τ = 1.
    pub share: Vec<Interval>,
}

/// The thresholds of [`FailureProfile::thresholds`].
pub fn profile_thresholds() -> Vec<f64> {
    (0..=PROFILE_STEPS)
        .map(|j| j as f64 / PROFILE_STEPS as f64)
        .collect()
}

/// At each of `thresholds`, the share of seeds (one group of 0/1 failures each) whose failure
/// rate is at most it.
fn shares(failed: &[Vec<f64>], thresholds: &[f64]) -> Vec<f64> {
    let rates: Vec<f64> = failed.iter().map(|s| mean(s)).collect();
    thresholds
        .iter()
        .map(|&t| share_at_most(&rates, t))
        .collect()
}

/// `arm`'s failure profile from each seed's evaluation at `env_steps`; `None` when there is no
/// seed, or an evaluation holds no per-episode outcomes.
pub fn failure_profile(
    arm: Arm,
    env_steps: u64,
    evals: &[&CheckpointEvaluation],
) -> Option<FailureProfile> {
    if evals.is_empty() {
        return None;
    }
    let failed = groups(evals, |f, _| if f { 1.0 } else { 0.0 })?;
    let thresholds = profile_thresholds();
    // A stream of its own, apart from every comparison's at the checkpoint.
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(comparison_seed(arm, env_steps) ^ 0x9f0f_11e0);
    let share = nested_bootstrap_each(&failed, BOOTSTRAP_REPS, CONFIDENCE, &mut rng, |g| {
        shares(g, &thresholds)
    });
    Some(FailureProfile {
        arm,
        env_steps,
        seeds: failed.len(),
        thresholds,
        share,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::intervals::tests::evaluation;

    /// Three seeds failing on 1, 2 and 0 of 4 held-out episodes: rates 0.25, 0.5 and 0, so the
    /// profile is 1/3 from τ = 0, 2/3 from 0.25 and 1 from 0.5.
    #[test]
    fn a_failure_profile_by_hand() {
        let evals = [
            evaluation(&[true, false, false, false]),
            evaluation(&[true, true, false, false]),
            evaluation(&[false, false, false, false]),
        ];
        let refs: Vec<&CheckpointEvaluation> = evals.iter().collect();
        let p = failure_profile(Arm::Adv, 100, &refs).unwrap();
        assert_eq!((p.arm, p.env_steps, p.seeds), (Arm::Adv, 100, 3));
        assert_eq!(p.thresholds.len(), PROFILE_STEPS + 1);
        assert_eq!((p.thresholds[0], p.thresholds[25]), (0.0, 0.25));
        let at = |t: usize| p.share[t].estimate;
        assert_eq!((at(0), at(24)), (1.0 / 3.0, 1.0 / 3.0));
        assert_eq!((at(25), at(49)), (2.0 / 3.0, 2.0 / 3.0));
        assert_eq!((at(50), at(PROFILE_STEPS)), (1.0, 1.0));
        for s in &p.share {
            assert!(s.low <= s.estimate && s.estimate <= s.high, "{s:?}");
        }
        // Every resample has every failure rate at most 1.
        let last = p.share[PROFILE_STEPS];
        assert_eq!((last.low, last.high), (1.0, 1.0));
        // Resampled episodes can make any seed fail on none of its episodes or on all of them,
        // so at τ = 0 the band spans more than the estimate.
        assert!(p.share[0].low < 1.0 / 3.0 && p.share[0].high > 1.0 / 3.0);
        // Without outcomes, or without seeds, there is no profile.
        let mut bare = evals[0].clone();
        bare.episodes.clear();
        assert!(failure_profile(Arm::Adv, 100, &[&bare]).is_none());
        assert!(failure_profile(Arm::Adv, 100, &[]).is_none());
    }
}
