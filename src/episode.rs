//! The episode contract: what every instance's episode is, how it ends, the step counters, the
//! verdict message of the Judge stage, and the log of finished episodes that a driver drains.
//!
//! These are the types the pipeline, the agent, CoachNet and telemetry share; none of them
//! holds logic beyond bookkeeping.

use bevy::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::sync::Arc;

use crate::env::{PhysicsSettings, ResetRequest, Stratum};
use crate::level_replay::LevelSampler;
use crate::sampler::AcceptanceRule;
use crate::seed::{splitmix64, training_scenario_seed};

/// A step limit below the environment's own: an episode that reaches this many control steps
/// ends as truncated. For Apps that need only an episode's first steps (the rollouts that label
/// CoachNet's records run to its horizon `H`, not to the environment's limit); absent, the
/// limit is [`EnvSpec::max_episode_steps`](crate::env::EnvSpec::max_episode_steps) alone.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Eq)]
pub struct EpisodeStepCap(pub u32);

/// Settings of the generic pipeline, fixed for the App's lifetime.
#[derive(Resource, Debug, Clone)]
pub struct PipelineSettings {
    /// Number of environment instances.
    pub n_envs: usize,
    /// Steps after which an episode is judged.
    pub prefix_len: u32,
    /// Seed of the Judge stage's acceptance draws.
    pub judge_seed: u64,
    /// Physics world layout and threads.
    pub physics: PhysicsSettings,
}

/// Where the scenario seeds of new episodes come from.
#[derive(Resource, Debug, Clone, Serialize, Deserialize)]
pub enum ScenarioSource {
    /// Training: seeds derived from (run seed, instance, episode counter).
    Training {
        /// The run's master seed.
        run_seed: u64,
    },
    /// Evaluation or replay: an explicit list, handed out in order. Instances go idle when it
    /// runs out.
    Seeds(VecDeque<u64>),
    /// Training with Prioritized Level Replay: each draw replays a scored seed or takes the
    /// training seed the episode would have had.
    Prioritized {
        /// The run's master seed.
        run_seed: u64,
        /// The buffer and its draws.
        sampler: Box<LevelSampler>,
    },
    /// Training with the hard stratum at a set share: each episode is hard with probability
    /// `hard_share` (a draw of its own from the run seed, instance and counter), and its seed is
    /// the first of a fixed sequence of training seeds that falls in the stratum drawn (see
    /// [`stratified_seed`]).
    Stratified {
        /// The run's master seed.
        run_seed: u64,
        /// Probability that an episode's scenario is from the hard stratum.
        hard_share: f64,
    },
}

impl ScenarioSource {
    /// The seed for `instance`'s episode number `counter`, or `None` if the list ran out.
    /// `strata` classifies seeds for the stratified source (it panics without one: a run checks
    /// that its scenarios have strata before it starts).
    pub fn next_seed(
        &mut self,
        instance: usize,
        counter: u64,
        strata: Option<&ScenarioStrata>,
    ) -> Option<u64> {
        match self {
            ScenarioSource::Stratified {
                run_seed,
                hard_share,
            } => {
                let strata = strata.expect("a stratified source runs with its scenarios' strata");
                Some(stratified_seed(
                    *run_seed,
                    instance,
                    counter,
                    *hard_share,
                    |seed| strata.of(seed),
                ))
            }
            ScenarioSource::Training { run_seed } => {
                Some(training_scenario_seed(*run_seed, instance, counter))
            }
            ScenarioSource::Seeds(queue) => queue.pop_front(),
            ScenarioSource::Prioritized { run_seed, sampler } => {
                Some(sampler.draw(training_scenario_seed(*run_seed, instance, counter)))
            }
        }
    }

    /// The level sampler, when scenarios are prioritized, to read.
    pub fn level_sampler_ref(&self) -> Option<&LevelSampler> {
        match self {
            ScenarioSource::Prioritized { sampler, .. } => Some(sampler),
            _ => None,
        }
    }

    /// The level sampler, when scenarios are prioritized.
    pub fn level_sampler(&mut self) -> Option<&mut LevelSampler> {
        match self {
            ScenarioSource::Prioritized { sampler, .. } => Some(sampler),
            _ => None,
        }
    }
}

/// Candidate seeds [`stratified_seed`] tries before it gives up: far more than a stratum of
/// any share a run accepts needs (a run refuses a stratum it finds in none of its probes).
pub const STRATIFIED_TRIES: u64 = 1 << 20;

/// The stratified source's seed for `instance`'s episode `counter`: the episode is hard with
/// probability `hard_share` (a uniform draw from `(run_seed, instance, counter)`), and its seed
/// is the first of the candidates `training_scenario_seed(run_seed ^ k·c, instance, counter)`,
/// `k = 0, 1, ...`, whose stratum is the one drawn. A pure function, so that a resumed run
/// draws what the uninterrupted one did.
///
/// # Panics
/// When none of [`STRATIFIED_TRIES`] candidates falls in the stratum drawn.
pub fn stratified_seed(
    run_seed: u64,
    instance: usize,
    counter: u64,
    hard_share: f64,
    stratum_of: impl Fn(u64) -> Option<Stratum>,
) -> u64 {
    let draw = splitmix64(training_scenario_seed(run_seed ^ 0x57a7, instance, counter));
    let want_hard = ((draw >> 11) as f64 / (1u64 << 53) as f64) < hard_share;
    (0..STRATIFIED_TRIES)
        .map(|k| {
            training_scenario_seed(
                run_seed ^ k.wrapping_mul(0x9e37_79b9_7f4a_7c15),
                instance,
                counter,
            )
        })
        .find(|&seed| stratum_of(seed).is_some_and(|s| s.is_hard() == want_hard))
        .unwrap_or_else(|| {
            panic!(
                "no training scenario of the {} stratum in {STRATIFIED_TRIES} candidates",
                if want_hard { "hard" } else { "easy" }
            )
        })
}

/// The strata of the environment's scenarios ([`Environment::scenario_stratum`](
/// crate::env::Environment::scenario_stratum)), inserted by the environment's factory: what
/// the stratified source draws from and what finished episodes are tagged with.
#[derive(Resource, Clone)]
pub struct ScenarioStrata(pub Arc<dyn Fn(u64) -> Option<Stratum> + Send + Sync>);

impl ScenarioStrata {
    /// The stratum of scenario `seed`, if its environment has strata.
    pub fn of(&self, seed: u64) -> Option<Stratum> {
        (self.0)(seed)
    }
}

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum EpisodeEnd {
    /// A terminal (failure) state: CoachNet's label `c = 1`.
    Terminated,
    /// The step limit: not a failure.
    Truncated,
    /// The physics produced a NaN or infinity; the last transition was dropped.
    NonFinite,
    /// Rejected by the Judge stage after its prefix.
    Rejected,
}

/// The episode an instance is running.
#[derive(Component, Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    /// Scenario seed of the current episode.
    pub seed: u64,
    /// How many episodes this instance has started before this one.
    pub counter: u64,
    /// Control steps taken in this episode.
    pub step: u32,
    /// Undiscounted return so far (raw rewards).
    pub episode_return: f64,
    /// `false` once an evaluation instance has run out of seeds.
    pub active: bool,
    /// The verdict, once given: `Some(true)` accepted, `Some(false)` rejected.
    pub accepted: Option<bool>,
    /// Predicted failure probability at the verdict, if any.
    pub failure_probability: Option<f32>,
    /// The probability the verdict kept the episode with, once judged.
    #[serde(default)]
    pub acceptance_probability: Option<f32>,
    /// Steps past the prefix taken while the verdict waits for the episode's outcome (the
    /// oracle's): counted against the budget only if the episode is kept.
    #[serde(default)]
    pub held_steps: u32,
    /// Set in the step the episode ends.
    pub end: Option<EpisodeEnd>,
}

impl Episode {
    /// A fresh episode with the given seed.
    pub fn start(seed: u64, counter: u64) -> Self {
        Episode {
            seed,
            counter,
            step: 0,
            episode_return: 0.0,
            active: true,
            accepted: None,
            failure_probability: None,
            acceptance_probability: None,
            held_steps: 0,
            end: None,
        }
    }

    /// An instance with nothing left to run.
    pub fn idle(counter: u64) -> Self {
        Episode {
            active: false,
            ..Episode::start(0, counter)
        }
    }
}

/// Environment-step counters. The budget counts every step, rejected prefixes included.
#[derive(Resource, Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StepCounters {
    /// Every environment step taken by a running instance.
    pub env_steps_total: u64,
    /// Steps of accepted episodes: the ones that reach the learner.
    pub env_steps_accepted: u64,
    /// Episodes that ended (any way, rejections included).
    pub episodes_finished: u64,
    /// Episodes rejected after their prefix.
    pub episodes_rejected: u64,
    /// Verdicts given (one per episode that reached its prefix or ended before it).
    #[serde(default)]
    pub verdicts: u64,
    /// Steps simulated beyond the budget: those past the prefix of episodes that a verdict on
    /// the outcome (the oracle's) then rejected. A prefix rule would never have run them.
    #[serde(default)]
    pub env_steps_unbudgeted: u64,
}

/// One finished episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FinishedEpisode {
    /// Instance index.
    pub instance: usize,
    /// Scenario seed.
    pub seed: u64,
    /// Steps taken.
    pub length: u32,
    /// Undiscounted return (raw rewards).
    pub episode_return: f64,
    /// How it ended.
    pub end: EpisodeEnd,
    /// Predicted failure probability at the verdict, if any.
    pub failure_probability: Option<f32>,
    /// The probability the verdict kept it with (`None` for an episode never judged).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub acceptance_probability: Option<f32>,
    /// Its scenario's stratum, where the environment's scenarios have strata.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stratum: Option<Stratum>,
    /// Forward distance reached, for locomotion environments.
    pub forward_distance: Option<f32>,
    /// The return broken into the environment's reward terms, `(name, sum over the episode)`;
    /// empty for environments that do not name their terms.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub reward_terms: Vec<(String, f64)>,
}

impl FinishedEpisode {
    /// Terminated before the step limit.
    pub fn failed(&self) -> bool {
        self.end == EpisodeEnd::Terminated
    }
}

/// Episodes finished since the driver last drained the log.
#[derive(Resource, Debug, Default)]
pub struct EpisodeLog {
    /// In the order they finished (instance index order within one step).
    pub finished: Vec<FinishedEpisode>,
}

/// The actions an instance has applied since its episode's reset, `[step, action_dim]`
/// row-major: with the scenario seed, all it takes to bring the instance's physics back to
/// where the episode is, since a reset leaves nothing of the episode before (see
/// [`Resimulating`]).
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct ActionTape(pub Vec<f32>);

/// While this resource exists, a control step runs only Actuate, Physics, Observe and Reset
/// (and neither acts, scores, judges, records nor learns): the driver feeds recorded actions
/// to re-simulate the episodes in flight when a run resumes from a resume point.
#[derive(Resource, Debug, Clone, Copy, Default)]
pub struct Resimulating;

/// Whether an instance took a step this update: active and not waiting for its reset.
pub fn is_running(episode: &Episode, reset: &ResetRequest) -> bool {
    episode.active && !reset.is_pending()
}

/// The acceptance rule of the Judge stage, as a resource.
#[derive(Resource, Debug, Clone, PartialEq, Deref, DerefMut, Serialize, Deserialize)]
pub struct Sampler(pub AcceptanceRule);

/// Why an episode got its verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum VerdictReason {
    /// Judged by the rule after `prefix_len` steps.
    Prefix,
    /// The episode ended before its prefix was complete, so it is kept as it is.
    EndedBeforePrefix,
    /// Judged on its own outcome, read once it ended or reached the predictor's horizon: the
    /// oracle, which knows the truth that a predictor estimates.
    Outcome,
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

    /// A toy stratification: a seed is hard when its low 4 bits are 0 (1 in 16).
    fn toy(seed: u64) -> Option<Stratum> {
        Some(if seed & 0xf == 0 {
            Stratum::Hard
        } else {
            Stratum::Easy
        })
    }

    /// The stratified source's share of hard scenarios holds over many draws, whatever the
    /// natural share, and each seed is the one the pure function gives again.
    #[test]
    fn the_stratified_share_holds_over_many_draws() {
        for share in [0.0, 0.2, 0.5, 0.9] {
            let n = 20_000;
            let hard = (0..n)
                .filter(|&k| {
                    let seed = stratified_seed(3, (k % 4) as usize, k / 4, share, toy);
                    toy(seed) == Some(Stratum::Hard)
                })
                .count();
            let got = hard as f64 / n as f64;
            // Binomial standard deviation at most 0.0036 at n = 20,000: 4 of them.
            assert!((got - share).abs() < 0.015, "share {share}: {got}");
        }
        let a = stratified_seed(3, 1, 9, 0.5, toy);
        assert_eq!(a, stratified_seed(3, 1, 9, 0.5, toy), "a pure function");
        assert_ne!(a, stratified_seed(4, 1, 9, 0.5, toy), "of the run seed");
        assert!(a >> 63 == 1, "a training seed, apart from evaluation seeds");
        // With every seed easy, a share of 0 still finds one at once.
        let easy = |_| Some(Stratum::Easy);
        let seed = stratified_seed(3, 0, 0, 0.0, easy);
        assert_eq!(seed, training_scenario_seed(3, 0, 0), "the first candidate");
    }

    #[test]
    fn a_source_of_training_seeds_ignores_strata() {
        let mut source = ScenarioSource::Training { run_seed: 5 };
        assert_eq!(
            source.next_seed(2, 7, None),
            Some(training_scenario_seed(5, 2, 7))
        );
        let strata = ScenarioStrata(Arc::new(toy));
        let mut stratified = ScenarioSource::Stratified {
            run_seed: 5,
            hard_share: 1.0,
        };
        let seed = stratified.next_seed(2, 7, Some(&strata)).unwrap();
        assert_eq!(strata.of(seed), Some(Stratum::Hard), "share 1: always hard");
    }
}
