//! How sure the stage-2 comparison of one arm with a baseline arm (VMC, or a control arm for ADV)
//! is at each checkpoint: failure rates and the IQM of the test return with 95 % intervals from a
//! bootstrap over training seeds and their held-out episodes, the arm/baseline failure ratio and
//! the difference of mean returns with their intervals (seeds paired: every arm starts from the
//! same stage-1 agent), and the probability that the arm fails less than the baseline over seeds.
//! Where every evaluation of both arms ran on the same held-out scenarios, the ratio and the
//! difference also get intervals with scenarios paired too (seeds and scenarios resampled as
//! crossed factors).
//!
//! About 460 lines of code and 240 of tests by hand, in one file on purpose: every comparison
//! draws its resamples from one stream per checkpoint and baseline, so a change to one
//! interval is read beside the others it shares a stream with.

use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use serde::Serialize;

use crate::config::Arm;
use crate::stats::{
    Interval, Pairing, iqm, mean, nested_bootstrap, paired_bootstrap, pooled_mean,
    probability_of_improvement,
};
use crate::train::summary::CheckpointEvaluation;

/// Bootstrap resamples per interval.
pub const BOOTSTRAP_REPS: usize = 2000;
/// Interval confidence.
pub const CONFIDENCE: f64 = 0.95;
/// The bootstrap's seed: the same runs give the same report.
const BOOTSTRAP_SEED: u64 = 0x5eed_2021;

/// The comparison of one arm with a baseline arm at one checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckpointIntervals {
    /// The arm compared with the baseline.
    pub arm: Arm,
    /// The arm it is compared with: VMC, or a control arm when the question is whether ADV's
    /// ranking does more than rejecting at all.
    pub baseline: Arm,
    /// Stage-2 environment steps at the checkpoint.
    pub env_steps: u64,
    /// Training seeds in the comparison (those where both runs have finished).
    pub seeds: usize,
    /// The baseline's held-out failure rate.
    pub baseline_failure_rate: Interval,
    /// The arm's held-out failure rate.
    pub arm_failure_rate: Interval,
    /// The arm's failure rate over the baseline's (below 1: the arm fails less); not finite
    /// when the baseline never fails.
    pub failure_ratio: Interval,
    /// Interquartile mean of the baseline's held-out returns.
    pub baseline_return_iqm: Interval,
    /// Interquartile mean of the arm's held-out returns.
    pub arm_return_iqm: Interval,
    /// The arm's mean held-out return minus the baseline's, in return units (above 0: the arm
    /// returns more); the test of "the mean test return is not lower".
    pub mean_return_difference: Interval,
    /// The probability that a training seed's agent of the arm fails less than a seed's
    /// baseline agent (ties half): 0.5 when neither is better.
    pub probability_fails_less: f64,
    /// [`Self::failure_ratio`] with the held-out scenarios paired as well as the seeds: each
    /// resample draws seeds and scenarios, the same for both arms, so that how hard a scenario
    /// is counts once, not once per arm. `None` unless every evaluation of both arms ran on
    /// the same scenario seeds in the same order.
    pub failure_ratio_scenarios_paired: Option<Interval>,
    /// [`Self::mean_return_difference`] with the scenarios paired, as above.
    pub mean_return_difference_scenarios_paired: Option<Interval>,
}

/// What the interval of `arm`'s failure rate over `baseline`'s says, in words.
pub fn ratio_verdict(arm: Arm, baseline: Arm, failure_ratio: &Interval) -> String {
    let (arm, baseline) = (arm.title(), baseline.title());
    match RatioSide::of(failure_ratio) {
        RatioSide::Undefined => format!("not resolved ({baseline} did not fail)"),
        RatioSide::Below => format!("{arm} fails less than {baseline}, resolved at 95 %"),
        RatioSide::Above => format!("{arm} fails more than {baseline}, resolved at 95 %"),
        RatioSide::HoldsOne => HOLDS_ONE.into(),
    }
}

impl CheckpointIntervals {
    /// What the failure ratio's interval says, in words.
    pub fn verdict(&self) -> String {
        ratio_verdict(self.arm, self.baseline, &self.failure_ratio)
    }

    /// What the mean-return difference's interval says, in words.
    pub fn return_verdict(&self) -> &'static str {
        let d = &self.mean_return_difference;
        if d.low > 0.0 {
            "higher, resolved"
        } else if d.high < 0.0 {
            "lower, resolved"
        } else {
            "not resolved"
        }
    }
}

/// One arm's own held-out failure rate and return IQM at a checkpoint, with their intervals
/// (for the plots' bands); `None` when an evaluation holds no per-episode outcomes.
pub fn arm_intervals(
    env_steps: u64,
    evals: &[&CheckpointEvaluation],
) -> Option<(Interval, Interval)> {
    let failed = groups(evals, |f, _| if f { 1.0 } else { 0.0 })?;
    let returned = groups(evals, |_, r| r)?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(BOOTSTRAP_SEED ^ env_steps ^ 0xa7);
    Some((
        nested_bootstrap(&failed, BOOTSTRAP_REPS, CONFIDENCE, &mut rng, pooled_mean),
        nested_bootstrap(&returned, BOOTSTRAP_REPS, CONFIDENCE, &mut rng, |g| {
            iqm(&g.concat())
        }),
    ))
}

/// Per training seed, the values of one checkpoint's held-out episodes.
pub(super) fn groups(
    evals: &[&CheckpointEvaluation],
    value: impl Fn(bool, f64) -> f64,
) -> Option<Vec<Vec<f64>>> {
    evals
        .iter()
        .map(|e| {
            (!e.episodes.is_empty()).then(|| {
                e.episodes
                    .iter()
                    .map(|ep| value(ep.failed, ep.episode_return))
                    .collect()
            })
        })
        .collect()
}

/// The bootstrap's seed for one comparison: against VMC it is the checkpoint's alone, so adding
/// other baselines leaves the VMC comparisons' intervals as they were.
pub(super) fn comparison_seed(baseline: Arm, env_steps: u64) -> u64 {
    let salt = match baseline {
        Arm::Vmc => 0,
        Arm::Adv => 1,
        Arm::Random => 2,
        Arm::Plr => 3,
        Arm::Learnability => 4,
        Arm::Oracle => 5,
        Arm::Stratum => 6,
        Arm::Specialist => 7,
    };
    BOOTSTRAP_SEED ^ env_steps ^ (salt << 56)
}

/// The comparison at one checkpoint from each seed's evaluation there of `baseline` (`base`)
/// and of `arm` (`arm_evals`), in seed order with the same seeds; `None` when an evaluation
/// holds no per-episode outcomes.
pub fn checkpoint_intervals(
    arm: Arm,
    baseline: Arm,
    env_steps: u64,
    base: &[&CheckpointEvaluation],
    arm_evals: &[&CheckpointEvaluation],
) -> Option<CheckpointIntervals> {
    let seed = comparison_seed(baseline, env_steps);
    paired_comparison(arm, baseline, env_steps, base, arm_evals, seed)
}

/// Whether stage 2 moved one arm's agents at all: the arm at its last checkpoint against the
/// stage-1 agent every arm starts from, on the same seeds and held-out scenarios. Where VMC's
/// own ratio is not below 1, stage 2 did not teach the baseline to fail less, and the arms
/// compare how each way of choosing episodes disturbs an agent that has stopped improving
/// rather than how it steers one that learns.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stage2Progress {
    /// The arm.
    pub arm: Arm,
    /// Stage-2 environment steps at its last checkpoint.
    pub env_steps: u64,
    /// Training seeds with both evaluations.
    pub seeds: usize,
    /// Held-out failure rate of the stage-1 agent (stage 2's step 0).
    pub start_failure_rate: Interval,
    /// Held-out failure rate at the last checkpoint.
    pub end_failure_rate: Interval,
    /// The last checkpoint's failure rate over the start's, seeds paired (below 1: stage 2 made
    /// the arm fail less).
    pub failure_ratio: Interval,
    /// [`Self::failure_ratio`] with the held-out scenarios paired too; `None` unless both
    /// evaluations ran the same scenario seeds.
    pub failure_ratio_scenarios_paired: Option<Interval>,
    /// Mean held-out return at the last checkpoint minus the start's, in return units.
    pub mean_return_difference: Interval,
}

impl Stage2Progress {
    /// What the failure ratio's interval says, in words.
    pub fn verdict(&self) -> &'static str {
        progress_verdict(&self.failure_ratio)
    }
}

/// What the interval of an arm's last-checkpoint failure rate over its stage-1 start says.
pub fn progress_verdict(failure_ratio: &Interval) -> &'static str {
    match RatioSide::of(failure_ratio) {
        RatioSide::Undefined => "not resolved (the stage-1 agent did not fail)",
        RatioSide::Below => "fails less than at the start, resolved at 95 %",
        RatioSide::Above => "fails more than at the start, resolved at 95 %",
        RatioSide::HoldsOne => HOLDS_ONE,
    }
}

/// The verdict of a ratio whose interval holds 1.
const HOLDS_ONE: &str = "not resolved at 95 % (the interval holds 1)";

/// Where a failure ratio's interval lies against 1, which every verdict reads.
enum RatioSide {
    /// An end is not finite: the denominator's rate was 0 in a resample.
    Undefined,
    /// Wholly below 1: resolved, fewer failures.
    Below,
    /// Wholly above 1: resolved, more failures.
    Above,
    /// It holds 1: not resolved.
    HoldsOne,
}

impl RatioSide {
    fn of(r: &Interval) -> RatioSide {
        if !(r.low.is_finite() && r.high.is_finite()) {
            RatioSide::Undefined
        } else if r.high < 1.0 {
            RatioSide::Below
        } else if r.low > 1.0 {
            RatioSide::Above
        } else {
            RatioSide::HoldsOne
        }
    }
}

/// [`Stage2Progress`] from each seed's evaluation at stage 2's start (`start`) and at its last
/// checkpoint (`end`, at `env_steps`), in seed order with the same seeds; `None` when an
/// evaluation holds no per-episode outcomes.
pub fn stage2_progress(
    arm: Arm,
    env_steps: u64,
    start: &[&CheckpointEvaluation],
    end: &[&CheckpointEvaluation],
) -> Option<Stage2Progress> {
    // Its own bootstrap stream, apart from every arm-against-baseline comparison's.
    let seed = comparison_seed(arm, env_steps) ^ 0x57a6_e200;
    let c = paired_comparison(arm, arm, env_steps, start, end, seed)?;
    Some(Stage2Progress {
        arm,
        env_steps,
        seeds: c.seeds,
        start_failure_rate: c.baseline_failure_rate,
        end_failure_rate: c.arm_failure_rate,
        failure_ratio: c.failure_ratio,
        failure_ratio_scenarios_paired: c.failure_ratio_scenarios_paired,
        mean_return_difference: c.mean_return_difference,
    })
}

/// One arm against a baseline over the last few checkpoints of stage 2 rather than at the
/// last alone, from each seed's evaluations at the window's `checkpoints` (`base[s]` and
/// `arm_evals[s]`: seed `s`'s, one per checkpoint, in the same seed order for both).
///
/// A run's held-out failures swing from one checkpoint to the next as its policy moves, so a
/// comparison at one checkpoint rests on where each run happened to be; averaging each held-out
/// scenario's outcome over the window's checkpoints reads where the runs have settled, the way
/// a learning curve's final figure is commonly the mean of its last evaluations. In the result,
/// failure rates are means over the window's checkpoints, the IQM is that of each scenario's
/// mean return, and `env_steps` is the window's last checkpoint. `None` when the window is
/// empty, an evaluation holds no per-episode outcomes, or one seed's checkpoints ran different
/// held-out scenarios.
pub fn window_intervals(
    arm: Arm,
    baseline: Arm,
    checkpoints: &[u64],
    base: &[Vec<&CheckpointEvaluation>],
    arm_evals: &[Vec<&CheckpointEvaluation>],
) -> Option<CheckpointIntervals> {
    let &last = checkpoints.last()?;
    let every: Vec<&CheckpointEvaluation> =
        base.iter().chain(arm_evals).flatten().copied().collect();
    // A stream of its own, apart from the last checkpoint's comparison of the same arms.
    let seed = comparison_seed(baseline, last) ^ 0x3a1d_0000;
    Some(compare_outcomes(
        (arm, baseline, last),
        &Outcomes::averaged(base)?,
        &Outcomes::averaged(arm_evals)?,
        same_scenarios(&every),
        seed,
    ))
}

/// Per training seed, each held-out scenario's failure (0 or 1, or a share of checkpoints) and
/// return: what every comparison resamples.
struct Outcomes {
    failed: Vec<Vec<f64>>,
    returned: Vec<Vec<f64>>,
}

impl Outcomes {
    /// One checkpoint's episodes per seed; `None` when an evaluation holds no per-episode
    /// outcomes.
    fn of(evals: &[&CheckpointEvaluation]) -> Option<Outcomes> {
        Some(Outcomes {
            failed: groups(evals, |f, _| if f { 1.0 } else { 0.0 })?,
            returned: groups(evals, |_, r| r)?,
        })
    }

    /// Each seed's outcomes averaged per held-out scenario over several checkpoints
    /// (`per_seed[s]`: seed `s`'s evaluations, one per checkpoint): the share of those
    /// checkpoints at which the scenario's episode failed, and its mean return. `None` when an
    /// evaluation holds no per-episode outcomes, or a seed's checkpoints ran different
    /// scenarios.
    fn averaged(per_seed: &[Vec<&CheckpointEvaluation>]) -> Option<Outcomes> {
        let mut out = Outcomes {
            failed: Vec::new(),
            returned: Vec::new(),
        };
        for evals in per_seed {
            if evals.is_empty() || !same_scenarios(evals) {
                return None;
            }
            let one = Outcomes::of(evals)?;
            let k = evals.len() as f64;
            let average = |columns: &[Vec<f64>]| -> Vec<f64> {
                (0..columns[0].len())
                    .map(|j| columns.iter().map(|c| c[j]).sum::<f64>() / k)
                    .collect()
            };
            out.failed.push(average(&one.failed));
            out.returned.push(average(&one.returned));
        }
        Some(out)
    }
}

/// The comparison of `arm_evals` with `base`, seed for seed, its bootstrap drawn from `seed`.
fn paired_comparison(
    arm: Arm,
    baseline: Arm,
    env_steps: u64,
    base: &[&CheckpointEvaluation],
    arm_evals: &[&CheckpointEvaluation],
    seed: u64,
) -> Option<CheckpointIntervals> {
    let crossed = same_scenarios(&[base, arm_evals].concat());
    Some(compare_outcomes(
        (arm, baseline, env_steps),
        &Outcomes::of(base)?,
        &Outcomes::of(arm_evals)?,
        crossed,
        seed,
    ))
}

/// The comparison of `arm`'s outcomes with `base`'s (the same seeds, in order), its bootstrap
/// drawn from `seed`; `crossed` when every seed of both ran the same scenarios in the same
/// order, so that the scenarios can be paired too.
fn compare_outcomes(
    (arm, baseline, env_steps): (Arm, Arm, u64),
    base: &Outcomes,
    arm_outcomes: &Outcomes,
    crossed: bool,
    seed: u64,
) -> CheckpointIntervals {
    let (base_fail, arm_fail) = (&base.failed, &arm_outcomes.failed);
    let (base_ret, arm_ret) = (&base.returned, &arm_outcomes.returned);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let rate = |g: &[Vec<f64>], rng: &mut Xoshiro256PlusPlus| {
        nested_bootstrap(g, BOOTSTRAP_REPS, CONFIDENCE, rng, pooled_mean)
    };
    let return_iqm = |g: &[Vec<f64>], rng: &mut Xoshiro256PlusPlus| {
        nested_bootstrap(g, BOOTSTRAP_REPS, CONFIDENCE, rng, |g| iqm(&g.concat()))
    };
    let seed_rates = |g: &[Vec<f64>]| -> Vec<f64> { g.iter().map(|s| -mean(s)).collect() };
    let compare = |a: &[Vec<f64>],
                   b: &[Vec<f64>],
                   pairing,
                   rng: &mut Xoshiro256PlusPlus,
                   statistic: Statistic| {
        paired_bootstrap(a, b, pairing, BOOTSTRAP_REPS, CONFIDENCE, rng, statistic)
    };
    CheckpointIntervals {
        arm,
        baseline,
        env_steps,
        seeds: base_fail.len(),
        baseline_failure_rate: rate(base_fail, &mut rng),
        arm_failure_rate: rate(arm_fail, &mut rng),
        failure_ratio: compare(
            arm_fail,
            base_fail,
            Pairing::Seeds,
            &mut rng,
            ratio_of_means,
        ),
        baseline_return_iqm: return_iqm(base_ret, &mut rng),
        arm_return_iqm: return_iqm(arm_ret, &mut rng),
        // Drawn last, so that the intervals above stay those of the same seed without it.
        mean_return_difference: compare(
            arm_ret,
            base_ret,
            Pairing::Seeds,
            &mut rng,
            difference_of_means,
        ),
        probability_fails_less: probability_of_improvement(
            &seed_rates(arm_fail),
            &seed_rates(base_fail),
        ),
        // Drawn after every interval above, which so stay as they were without these.
        failure_ratio_scenarios_paired: crossed.then(|| {
            compare(
                arm_fail,
                base_fail,
                Pairing::SeedsAndScenarios,
                &mut rng,
                ratio_of_means,
            )
        }),
        mean_return_difference_scenarios_paired: crossed.then(|| {
            compare(
                arm_ret,
                base_ret,
                Pairing::SeedsAndScenarios,
                &mut rng,
                difference_of_means,
            )
        }),
    }
}

/// A statistic of an arm's values and a baseline's, each per seed.
type Statistic = fn(&[Vec<f64>], &[Vec<f64>]) -> f64;

/// The arm's pooled mean over the baseline's (`arm`, `baseline`: values per seed).
fn ratio_of_means(arm: &[Vec<f64>], baseline: &[Vec<f64>]) -> f64 {
    pooled_mean(arm) / pooled_mean(baseline)
}

/// The arm's pooled mean minus the baseline's.
fn difference_of_means(arm: &[Vec<f64>], baseline: &[Vec<f64>]) -> f64 {
    pooled_mean(arm) - pooled_mean(baseline)
}

/// Whether every evaluation in `evals` ran on the same scenario seeds, in the same order.
fn same_scenarios(evals: &[&CheckpointEvaluation]) -> bool {
    evals.windows(2).all(|w| {
        let [a, b] = [w[0], w[1]].map(|e| e.episodes.iter().map(|ep| ep.seed));
        a.eq(b)
    })
}

/// A figure to three decimals, or `–` where there is none.
pub fn figure_cell(x: Option<f64>) -> String {
    x.map_or("–".into(), |v| format!("{v:.3}"))
}

/// `x [low, high]`, with `–` for what is not finite.
pub fn cell(i: &Interval, digits: usize) -> String {
    let f = |v: f64| {
        if v.is_finite() {
            format!("{v:.digits$}")
        } else {
            "–".into()
        }
    };
    format!("{} [{}, {}]", f(i.estimate), f(i.low), f(i.high))
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::eval::EvalReport;
    use crate::train::summary::HeldOutEpisode;

    fn refs(v: &[CheckpointEvaluation]) -> Vec<&CheckpointEvaluation> {
        v.iter().collect()
    }

    /// One checkpoint's evaluation with these outcomes: return 10 on a failure, 100 otherwise.
    pub(in crate::report) fn evaluation(failures: &[bool]) -> CheckpointEvaluation {
        CheckpointEvaluation {
            env_steps: 100,
            env_steps_accepted: 100,
            age: 100,
            eval: EvalReport {
                episodes: failures.len(),
                failures: failures.iter().filter(|&&f| f).count(),
                mean_return: 0.0,
                std_return: 0.0,
                mean_length: 0.0,
                mean_forward_distance: None,
                mean_reward_terms: None,
            },
            episodes: failures
                .iter()
                .enumerate()
                .map(|(i, &failed)| HeldOutEpisode {
                    seed: i as u64,
                    failed,
                    stratum: None,
                    episode_return: if failed { 10.0 } else { 100.0 },
                })
                .collect(),
        }
    }

    /// VMC fails on 4 of 8 episodes in each of three seeds, ADV on 1 of 8: rates 0.5 and
    /// 0.125, ratio 0.25, every seed's ADV agent better than every seed's VMC agent.
    #[test]
    fn the_comparison_at_a_checkpoint_by_hand() {
        let vmc: Vec<CheckpointEvaluation> = (0..3)
            .map(|_| evaluation(&[true, true, true, true, false, false, false, false]))
            .collect();
        let adv: Vec<CheckpointEvaluation> = (0..3)
            .map(|_| evaluation(&[true, false, false, false, false, false, false, false]))
            .collect();
        let c = checkpoint_intervals(Arm::Adv, Arm::Vmc, 100, &refs(&vmc), &refs(&adv)).unwrap();
        assert_eq!(c.baseline_failure_rate.estimate, 0.5);
        assert_eq!(c.arm_failure_rate.estimate, 0.125);
        assert_eq!(c.failure_ratio.estimate, 0.25);
        assert_eq!(c.probability_fails_less, 1.0);
        assert_eq!(c.seeds, 3);
        // Returns 10 on failures and 100 otherwise: VMC's pooled IQM is that of 12 tens and
        // 12 hundreds (the middle 12: six of each), ADV's all hundreds.
        assert_eq!(c.baseline_return_iqm.estimate, 55.0);
        assert_eq!(c.arm_return_iqm.estimate, 100.0);
        assert!(c.baseline_failure_rate.low < 0.5 && c.baseline_failure_rate.high > 0.5);
        // Mean returns: VMC (4 × 10 + 4 × 100) / 8 = 55, ADV (10 + 7 × 100) / 8 = 88.75.
        assert_eq!(c.mean_return_difference.estimate, 33.75);
        assert!(c.mean_return_difference.low <= 33.75 && c.mean_return_difference.high >= 33.75);
        assert_eq!(c.baseline, Arm::Vmc);
        assert_eq!(c.verdict(), "ADV fails less than VMC, resolved at 95 %");
        assert_eq!(c.return_verdict(), "higher, resolved");
        // The other way round: the ratio inverts and the difference changes sign.
        let back = checkpoint_intervals(Arm::Vmc, Arm::Adv, 100, &refs(&adv), &refs(&vmc)).unwrap();
        assert_eq!(back.failure_ratio.estimate, 4.0);
        assert_eq!(back.mean_return_difference.estimate, -33.75);
        assert_eq!(back.verdict(), "VMC fails more than ADV, resolved at 95 %");
        assert_eq!(back.return_verdict(), "lower, resolved");
        // A control arm as the baseline is named as the report's sentences name it.
        let control =
            checkpoint_intervals(Arm::Adv, Arm::Random, 100, &refs(&vmc), &refs(&adv)).unwrap();
        assert_eq!(
            control.verdict(),
            "ADV fails less than random rejection, resolved at 95 %"
        );
        // Against itself: ratio 1 and difference 0, neither resolved.
        let same =
            checkpoint_intervals(Arm::Random, Arm::Adv, 100, &refs(&adv), &refs(&adv)).unwrap();
        assert_eq!(same.failure_ratio.estimate, 1.0);
        assert_eq!(same.probability_fails_less, 0.5);
        assert_eq!(
            same.verdict(),
            "not resolved at 95 % (the interval holds 1)"
        );
        assert_eq!(
            c,
            checkpoint_intervals(Arm::Adv, Arm::Vmc, 100, &refs(&vmc), &refs(&adv)).unwrap()
        );
        // An arm's own intervals are those of its side of the comparison, estimate for estimate.
        let (rate, iqm) = arm_intervals(100, &refs(&adv)).unwrap();
        assert_eq!(rate.estimate, 0.125);
        assert_eq!(iqm.estimate, 100.0);
        assert!(rate.low <= 0.125 && rate.high >= 0.125);
        // Old evaluations without per-episode outcomes give no intervals.
        let mut bare = vmc[0].clone();
        bare.episodes.clear();
        assert!(checkpoint_intervals(Arm::Adv, Arm::Vmc, 100, &[&bare], &[&adv[0]]).is_none());
        assert!(arm_intervals(100, &[&bare]).is_none());
    }

    /// The stage-1 agent fails on 4 of 8 held-out episodes in each of three seeds and the arm's
    /// last checkpoint on 1 of 8: rates 0.5 and 0.125, ratio 0.25, mean return up from 55 to
    /// 88.75. An arm that did not move gets ratio 1, unresolved.
    #[test]
    fn stage2_progress_by_hand() {
        let start: Vec<CheckpointEvaluation> = (0..3)
            .map(|_| evaluation(&[true, true, true, true, false, false, false, false]))
            .collect();
        let end: Vec<CheckpointEvaluation> = (0..3)
            .map(|_| evaluation(&[true, false, false, false, false, false, false, false]))
            .collect();
        let p = stage2_progress(Arm::Vmc, 100, &refs(&start), &refs(&end)).unwrap();
        assert_eq!((p.arm, p.env_steps, p.seeds), (Arm::Vmc, 100, 3));
        assert_eq!(p.start_failure_rate.estimate, 0.5);
        assert_eq!(p.end_failure_rate.estimate, 0.125);
        assert_eq!(p.failure_ratio.estimate, 0.25);
        assert_eq!(p.mean_return_difference.estimate, 33.75);
        assert_eq!(
            p.verdict(),
            "fails less than at the start, resolved at 95 %"
        );
        // The same scenario seeds at both ends: scenarios paired as well.
        assert_eq!(p.failure_ratio_scenarios_paired.unwrap().estimate, 0.25);
        let back = stage2_progress(Arm::Adv, 100, &refs(&end), &refs(&start)).unwrap();
        assert_eq!(back.failure_ratio.estimate, 4.0);
        assert_eq!(
            back.verdict(),
            "fails more than at the start, resolved at 95 %"
        );
        let still = stage2_progress(Arm::Vmc, 100, &refs(&start), &refs(&start)).unwrap();
        assert_eq!(still.failure_ratio.estimate, 1.0);
        assert_eq!(
            still.verdict(),
            "not resolved at 95 % (the interval holds 1)"
        );
        // Its own bootstrap stream: not the one VMC's comparisons draw at that checkpoint.
        let against =
            checkpoint_intervals(Arm::Adv, Arm::Vmc, 100, &refs(&start), &refs(&end)).unwrap();
        assert_eq!(against.failure_ratio.estimate, p.failure_ratio.estimate);
        assert_ne!(against.failure_ratio, p.failure_ratio);
        let never = vec![evaluation(&[false; 8]); 3];
        let p = stage2_progress(Arm::Vmc, 100, &refs(&never), &refs(&end)).unwrap();
        assert_eq!(p.verdict(), "not resolved (the stage-1 agent did not fail)");
    }

    /// Over a window of two checkpoints VMC fails on 4 and then 2 of 8 episodes in each of
    /// three seeds, ADV on 1 and 1: window rates 0.375 and 0.125, ratio 1/3; mean returns
    /// (55 + 77.5) / 2 = 66.25 and 88.75, a difference of 22.5. A window of one checkpoint
    /// gives that checkpoint's estimates, on a stream of its own.
    #[test]
    fn a_window_of_checkpoints_by_hand() {
        let vmc_first = evaluation(&[true, true, true, true, false, false, false, false]);
        let vmc_second = evaluation(&[true, true, false, false, false, false, false, false]);
        let adv_one = evaluation(&[true, false, false, false, false, false, false, false]);
        let vmc: Vec<Vec<&CheckpointEvaluation>> =
            (0..3).map(|_| vec![&vmc_first, &vmc_second]).collect();
        let adv: Vec<Vec<&CheckpointEvaluation>> =
            (0..3).map(|_| vec![&adv_one, &adv_one]).collect();
        let c = &window_intervals(Arm::Adv, Arm::Vmc, &[50, 100], &vmc, &adv).unwrap();
        assert_eq!(
            (c.arm, c.baseline, c.env_steps, c.seeds),
            (Arm::Adv, Arm::Vmc, 100, 3)
        );
        assert_eq!(c.baseline_failure_rate.estimate, 0.375);
        assert_eq!(c.arm_failure_rate.estimate, 0.125);
        assert!((c.failure_ratio.estimate - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(c.mean_return_difference.estimate, 22.5);
        assert_eq!(c.probability_fails_less, 1.0);
        // The per-scenario averages: the first two scenarios fail at both checkpoints (return
        // 10), the next two at one (55), the rest at neither (100); the IQM of 6 tens, 6
        // fifty-fives and 12 hundreds is the mean of the middle 12: 6 × 55 + 6 × 100.
        assert_eq!(c.baseline_return_iqm.estimate, 77.5);
        // Every evaluation ran the same scenarios: the scenarios are paired too.
        assert!(c.failure_ratio_scenarios_paired.is_some());
        // One checkpoint: that checkpoint's estimates, drawn on another bootstrap stream.
        let one = window_intervals(
            Arm::Adv,
            Arm::Vmc,
            &[100],
            &vec![vec![&vmc_first]; 3],
            &vec![vec![&adv_one]; 3],
        )
        .unwrap();
        let at = checkpoint_intervals(Arm::Adv, Arm::Vmc, 100, &[&vmc_first; 3], &[&adv_one; 3])
            .unwrap();
        assert_eq!(one.failure_ratio.estimate, at.failure_ratio.estimate);
        assert_eq!(
            one.mean_return_difference.estimate,
            at.mean_return_difference.estimate
        );
        assert_ne!(one, at, "the window's bootstrap stream is its own");
        // A seed whose checkpoints ran other scenarios cannot be averaged per scenario.
        let mut elsewhere = vmc_second.clone();
        for episode in &mut elsewhere.episodes {
            episode.seed += 100;
        }
        let mixed = vec![vec![&vmc_first, &elsewhere]; 3];
        assert!(window_intervals(Arm::Adv, Arm::Vmc, &[50, 100], &mixed, &adv).is_none());
        assert!(window_intervals(Arm::Adv, Arm::Vmc, &[], &vmc, &adv).is_none());
    }

    /// Both arms fail on the same four of eight scenarios in every seed: with the scenarios
    /// paired, every resample draws the same cells for both, so the ratio is exactly 1 and the
    /// return difference exactly 0, where resampling each arm's episodes on its own spreads
    /// them. Evaluations on other scenario seeds get no such interval.
    #[test]
    fn scenarios_paired_only_where_both_arms_ran_the_same_scenarios() {
        let outcomes = [true, false, true, false, true, false, true, false];
        let vmc: Vec<CheckpointEvaluation> = (0..4).map(|_| evaluation(&outcomes)).collect();
        let adv = vmc.clone();
        let c = checkpoint_intervals(Arm::Adv, Arm::Vmc, 100, &refs(&vmc), &refs(&adv)).unwrap();
        let paired = c.failure_ratio_scenarios_paired.unwrap();
        assert_eq!((paired.estimate, paired.low, paired.high), (1.0, 1.0, 1.0));
        assert!(
            c.failure_ratio.low < 0.9 && c.failure_ratio.high > 1.1,
            "{c:?}"
        );
        let difference = c.mean_return_difference_scenarios_paired.unwrap();
        assert_eq!(
            (difference.estimate, difference.low, difference.high),
            (0.0, 0.0, 0.0)
        );
        assert!(c.mean_return_difference.high - c.mean_return_difference.low > 10.0);
        // The intervals drawn before these are those of the same seed without them.
        let mut shifted = adv.clone();
        for episode in &mut shifted[1].episodes {
            episode.seed += 100;
        }
        let unpaired =
            checkpoint_intervals(Arm::Adv, Arm::Vmc, 100, &refs(&vmc), &refs(&shifted)).unwrap();
        assert!(unpaired.failure_ratio_scenarios_paired.is_none());
        assert!(unpaired.mean_return_difference_scenarios_paired.is_none());
        assert_eq!(unpaired.failure_ratio, c.failure_ratio);
        assert_eq!(unpaired.mean_return_difference, c.mean_return_difference);
    }
}
