//! The episode contract: what every instance's episode is, how it ends, the step counters, the
//! verdict message of the Judge stage, and the log of finished episodes that a driver drains.
//!
//! These are the types the pipeline, the agent, CoachNet and telemetry share; none of them
//! holds logic beyond bookkeeping.

use bevy::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

use crate::env::{PhysicsSettings, ResetRequest};
use crate::level_replay::LevelSampler;
use crate::sampler::AcceptanceRule;
use crate::seed::training_scenario_seed;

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
}

impl ScenarioSource {
    /// The seed for `instance`'s episode number `counter`, or `None` if the list ran out.
    pub fn next_seed(&mut self, instance: usize, counter: u64) -> Option<u64> {
        match self {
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
