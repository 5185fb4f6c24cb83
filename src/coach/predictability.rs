//! How much of an agent's failure does its scenario decide? CoachNet reads the first `l` steps
//! of an episode, so it can only rank scenarios by difficulty if, for a fixed agent, some
//! scenarios fail more often than others. When the failures come from the agent's own action
//! noise later in the episode, every scenario has the same failure probability and no predictor
//! of the prefix can do better than the agent's overall failure rate.
//!
//! The measurement: the agent (sampling its actions, as when CoachNet's data are collected) runs
//! `K` episodes on each of `m` scenario seeds; each episode is labelled as in CoachNet's data
//! (terminated within `H` steps). The scenario share of the failure variance is the intraclass
//! correlation of the labels: the variance of the scenarios' true failure probabilities over
//! the variance of one label, `p(1 - p)`.

use serde::{Deserialize, Serialize};

use crate::agent::AgentMode;
use crate::checkpoint::Checkpoint;
use crate::coach::quality::collect_episodes;
use crate::env::EnvFactory;
use crate::error::{Error, Result};
use crate::physics::PhysicsSettings;
use crate::pipeline::EpisodeEnd;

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

/// Runs the agent of `checkpoint` `repeats` times on each seed, learning nothing, and measures
/// how much of its failure within `coach.horizon` the scenario decides. `mode` is
/// [`AgentMode::Explore`] (sampled actions: the episodes CoachNet learns from) or
/// [`AgentMode::Evaluate`] (mean actions: every repeat is the same episode, so the share is 1
/// whenever some scenarios fail and others do not; a check of the measurement itself).
pub fn measure_predictability(
    env: &EnvFactory,
    checkpoint: &Checkpoint,
    seeds: &[u64],
    repeats: usize,
    n_envs: usize,
    physics: PhysicsSettings,
    mode: AgentMode,
) -> Result<ScenarioPredictability> {
    let horizon = checkpoint.config.coach.horizon;
    let runs: Vec<u64> = seeds
        .iter()
        .flat_map(|&seed| std::iter::repeat_n(seed, repeats))
        .collect();
    let (_, finished) = collect_episodes(env, checkpoint, &runs, n_envs, physics, mode)?;
    let mut scenarios: Vec<ScenarioOutcomes> = seeds
        .iter()
        .map(|&seed| ScenarioOutcomes {
            seed,
            episodes: 0,
            failures: 0,
        })
        .collect();
    scenarios.sort_by_key(|s| s.seed);
    scenarios.dedup_by_key(|s| s.seed);
    for episode in &finished {
        if episode.end == EpisodeEnd::NonFinite {
            continue;
        }
        let Ok(i) = scenarios.binary_search_by_key(&episode.seed, |s| s.seed) else {
            continue;
        };
        scenarios[i].episodes += 1;
        if episode.end == EpisodeEnd::Terminated && episode.length as usize <= horizon {
            scenarios[i].failures += 1;
        }
    }
    scenario_predictability(scenarios, horizon)
}

#[cfg(test)]
mod tests {
    use super::*;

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
