//! Episode acceptance: the rule, and the verdict message that the Judge stage sends.
//!
//! Every episode is judged once, after its first `prefix_len` steps (or earlier, if it ends
//! before that: an episode that has already ended cannot be rejected). Vanilla Monte Carlo is
//! the rule "always accept"; it goes through exactly the same message and bookkeeping as the
//! CoachNet rule, so the two sampling schemes differ only in the acceptance probability.

use bevy::prelude::*;
use serde::{Deserialize, Serialize};

/// The acceptance rule applied by the Judge stage.
#[derive(Resource, Debug, Clone, PartialEq)]
pub enum AcceptanceRule {
    /// Vanilla Monte Carlo: every episode is accepted (p = 1).
    AlwaysAccept,
}

impl AcceptanceRule {
    /// Builds the rule named in the config (`vmc`).
    pub fn from_name(name: &str) -> Option<AcceptanceRule> {
        match name {
            "vmc" => Some(AcceptanceRule::AlwaysAccept),
            _ => None,
        }
    }

    /// The acceptance probability for a predicted failure probability `f` (`None` when no
    /// predictor scored the episode).
    pub fn acceptance_probability(&self, _failure_probability: Option<f32>) -> f32 {
        match self {
            AcceptanceRule::AlwaysAccept => 1.0,
        }
    }

    /// The name used in configs and reports.
    pub fn name(&self) -> &'static str {
        match self {
            AcceptanceRule::AlwaysAccept => "vmc",
        }
    }
}

/// Why an episode got its verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum VerdictReason {
    /// Judged by the rule after `prefix_len` steps.
    Prefix,
    /// The episode ended before its prefix was complete, so it is kept as it is.
    EndedBeforePrefix,
}

/// The Judge stage's decision on one episode, sent once per episode.
#[derive(Message, Debug, Clone, PartialEq)]
pub struct EpisodeVerdict {
    /// The instance entity.
    pub entity: Entity,
    /// The instance index.
    pub instance: usize,
    /// The episode's scenario seed.
    pub scenario_seed: u64,
    /// Steps taken when the verdict was given.
    pub episode_step: u32,
    /// Predicted failure probability, if a predictor scored the episode.
    pub failure_probability: Option<f32>,
    /// Acceptance probability given to the episode.
    pub acceptance_probability: f32,
    /// The outcome of the draw.
    pub accepted: bool,
    /// Why.
    pub reason: VerdictReason,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vmc_accepts_with_probability_one() {
        let rule = AcceptanceRule::from_name("vmc").unwrap();
        assert_eq!(rule.acceptance_probability(None), 1.0);
        assert_eq!(rule.acceptance_probability(Some(0.0)), 1.0);
        assert!(AcceptanceRule::from_name("bogus").is_none());
    }
}
