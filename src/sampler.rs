//! Episode acceptance rules, as pure functions of the predicted failure probability.
//!
//! Every episode is judged once, after its first `prefix_len` steps (or earlier, if it ends
//! before that: an episode that has already ended cannot be rejected). Vanilla Monte Carlo is
//! the rule "always accept"; it goes through exactly the same message and bookkeeping as the
//! CoachNet rule, so the two sampling schemes differ only in the acceptance probability.

use crate::config::{MuScheduleKind, SamplerConfig, SamplerRule};

/// CoachNet's acceptance probability `p = min(f^alpha + mu, 1)`, with `f` clamped to [0, 1].
/// `alpha = 0` gives `p = 1` (f^0 = 1, even for f = 0); `mu = 1` gives `p = 1`.
pub fn acceptance_probability(failure_probability: f32, alpha: f32, mu: f32) -> f32 {
    (failure_probability.clamp(0.0, 1.0).powf(alpha) + mu).min(1.0)
}

/// How `mu` moves from `mu0` to 1 over stage 2.
#[derive(Debug, Clone, Copy, PartialEq)]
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
#[derive(Debug, Clone, PartialEq)]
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
}

impl AcceptanceRule {
    /// The rule of a sampler config; `total_steps` is the default ramp length.
    pub fn from_config(config: &SamplerConfig, total_steps: u64) -> AcceptanceRule {
        match config.rule {
            SamplerRule::Vmc => AcceptanceRule::AlwaysAccept,
            SamplerRule::Coachnet => {
                let ramp_steps = if config.mu_ramp_steps == 0 {
                    total_steps
                } else {
                    config.mu_ramp_steps
                };
                let schedule = match config.mu_schedule {
                    MuScheduleKind::Constant => MuSchedule::Constant { mu0: config.mu0 },
                    MuScheduleKind::Linear => MuSchedule::Linear {
                        mu0: config.mu0,
                        ramp_steps,
                    },
                };
                AcceptanceRule::CoachNet {
                    alpha: config.alpha,
                    schedule,
                    mu: schedule.mu(0),
                }
            }
        }
    }

    /// The acceptance probability for a predicted failure probability `f` (`None` when no
    /// predictor scored the episode: then it is accepted).
    pub fn acceptance_probability(&self, failure_probability: Option<f32>) -> f32 {
        match (self, failure_probability) {
            (AcceptanceRule::AlwaysAccept, _) | (_, None) => 1.0,
            (AcceptanceRule::CoachNet { alpha, mu, .. }, Some(f)) => {
                acceptance_probability(f, *alpha, *mu)
            }
        }
    }

    /// Moves `mu` to its scheduled value after `step` environment steps.
    pub fn advance(&mut self, step: u64) {
        if let AcceptanceRule::CoachNet { schedule, mu, .. } = self {
            *mu = schedule.mu(step);
        }
    }

    /// `mu` now (1 for VMC).
    pub fn mu(&self) -> f32 {
        match self {
            AcceptanceRule::AlwaysAccept => 1.0,
            AcceptanceRule::CoachNet { mu, .. } => *mu,
        }
    }

    /// Whether episodes are scored by a predictor.
    pub fn needs_scores(&self) -> bool {
        matches!(self, AcceptanceRule::CoachNet { .. })
    }

    /// The name used in configs and reports.
    pub fn name(&self) -> &'static str {
        match self {
            AcceptanceRule::AlwaysAccept => "vmc",
            AcceptanceRule::CoachNet { .. } => "coachnet",
        }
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
        }
    }

    #[test]
    fn vmc_accepts_with_probability_one() {
        let rule =
            AcceptanceRule::from_config(&sampler(SamplerRule::Vmc, MuScheduleKind::Linear), 100);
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
}
