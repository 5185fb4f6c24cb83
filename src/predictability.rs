//! How much of an agent's failure does its scenario decide? CoachNet reads the first `l` steps
//! of an episode, so it can only rank scenarios by difficulty if, for a fixed agent, some
//! scenarios fail more often than others. When the failures come from the agent's own action
//! noise later in the episode, every scenario has the same failure probability and no predictor
//! of the prefix can do better than the agent's overall failure rate.
//!
//! The measurement: the agent (sampling its actions, as when CoachNet's data are collected) runs
//! `K` episodes on each of `m` scenario seeds; each episode is labelled as in CoachNet's data
//! (terminated within `H` steps), and [`scenario_predictability`] gives the scenario share of
//! the failure variance.

use crate::agent::state::AgentMode;
use crate::checkpoint::Checkpoint;
use crate::coach::metrics::{ScenarioOutcomes, ScenarioPredictability, scenario_predictability};
use crate::coach_eval::{coach_for, collect_episodes};
use crate::env::PhysicsSettings;
use crate::envs::factory::EnvFactory;
use crate::episode::EpisodeEnd;
use crate::error::Result;

/// Runs the agent of `checkpoint` `repeats` times on each seed, learning nothing, and measures
/// how much of its failure within `coach.horizon` the scenario decides. `mode` is
/// [`AgentMode::Explore`] (sampled actions: the episodes CoachNet learns from) or
/// [`AgentMode::Evaluate`] (mean actions: every repeat is the same episode, so the share is 1
/// whenever some scenarios fail and others do not; a check of the measurement itself). With
/// `coach` (a checkpoint holding CoachNet) every episode's prefix is also scored by its
/// predictors, so that their within-version AUC and the ceiling come from the same episodes.
#[allow(clippy::too_many_arguments)]
pub fn measure_predictability(
    env: &EnvFactory,
    checkpoint: &Checkpoint,
    seeds: &[u64],
    repeats: usize,
    n_envs: usize,
    physics: PhysicsSettings,
    mode: AgentMode,
    coach: Option<&Checkpoint>,
) -> Result<ScenarioPredictability> {
    let horizon = checkpoint.config.coach.horizon;
    let runs: Vec<u64> = seeds
        .iter()
        .flat_map(|&seed| std::iter::repeat_n(seed, repeats))
        .collect();
    // A CoachNet that cannot read these episodes is refused before any episode runs.
    let coach = coach
        .map(|coach| coach_for(checkpoint, coach))
        .transpose()?;
    let (records, finished) = collect_episodes(env, checkpoint, &runs, n_envs, physics, mode)?;
    let coach_report = coach.map(|coach| coach.score(&records).report(horizon));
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
    let mut report = scenario_predictability(scenarios, horizon)?;
    report.coach = coach_report;
    Ok(report)
}
