//! Episode bookkeeping: spawning instances, counting steps, ending and restarting episodes.

use bevy::prelude::*;

use crate::env::{
    Action, EnvInstance, EnvSpec, ForwardDistance, GroundContactFrequency, InstanceWorld,
    Observation, ResetRequest, RewardTerms, StepOutcome,
};
use crate::episode::{
    ActionTape, Episode, EpisodeEnd, EpisodeLog, EpisodeStepCap, FinishedEpisode, PipelineSettings,
    Sampler, ScenarioSource, ScenarioStrata, StepCounters, is_running,
};
use crate::physics::worlds::spawn_worlds;

/// `PreStartup`: spawns the physics worlds and `n_envs` instance entities, each with its world
/// and its first scenario seed pending.
pub fn spawn_instances(
    mut commands: Commands,
    settings: Res<PipelineSettings>,
    spec: Res<EnvSpec>,
    mut scenarios: ResMut<ScenarioSource>,
    strata: Option<Res<ScenarioStrata>>,
    ground: Option<Res<GroundContactFrequency>>,
) {
    let worlds = spawn_worlds(
        &mut commands,
        &spec,
        &settings.physics,
        ground.map(|g| g.0),
        settings.n_envs,
    );
    for (index, world) in worlds.into_iter().enumerate() {
        let (episode, reset) = match scenarios.next_seed(index, 0, strata.as_deref()) {
            Some(seed) => (Episode::start(seed, 0), ResetRequest(Some(seed))),
            None => (Episode::idle(0), ResetRequest(None)),
        };
        commands.spawn((
            Name::new(format!("instance {index}")),
            EnvInstance { index },
            Observation(vec![0.0; spec.observation_dim]),
            Action(vec![0.0; spec.action_dim]),
            StepOutcome::default(),
            ActionTape::default(),
            reset,
            episode,
            InstanceWorld(world),
        ));
    }
}

/// Actuate: appends each running instance's action to its episode's tape (emptied at the
/// episode's first step).
pub fn record_actions(mut instances: Query<(&Episode, &ResetRequest, &Action, &mut ActionTape)>) {
    for (episode, reset, action, mut tape) in &mut instances {
        if !is_running(episode, reset) {
            continue;
        }
        if episode.step == 0 {
            tape.0.clear();
        }
        tape.0.extend_from_slice(&action.0);
    }
}

/// Score stage, first: counts the step, adds the reward, and decides whether the episode ended
/// (failure, step limit, or non-finite physics). A step past the prefix of an episode still
/// awaiting its verdict (the oracle's) is held, not counted against the budget, until the
/// verdict keeps the episode.
pub fn advance_episodes(
    spec: Res<EnvSpec>,
    settings: Res<PipelineSettings>,
    rule: Res<Sampler>,
    cap: Option<Res<EpisodeStepCap>>,
    mut counters: ResMut<StepCounters>,
    mut instances: Query<(&mut Episode, &ResetRequest, &StepOutcome)>,
) {
    let holds = rule.waits_for_outcome();
    let step_limit = cap.map_or(spec.max_episode_steps, |c| c.0.min(spec.max_episode_steps));
    for (mut episode, reset, outcome) in &mut instances {
        if !is_running(&episode, reset) {
            continue;
        }
        episode.step += 1;
        if holds && episode.accepted.is_none() && episode.step > settings.prefix_len {
            episode.held_steps += 1;
        } else {
            counters.env_steps_total += 1;
        }
        if episode.accepted == Some(true) {
            counters.env_steps_accepted += 1;
        }
        if outcome.non_finite {
            episode.end = Some(EpisodeEnd::NonFinite);
            continue;
        }
        episode.episode_return += outcome.reward as f64;
        if outcome.terminated {
            episode.end = Some(EpisodeEnd::Terminated);
        } else if episode.step >= step_limit {
            episode.end = Some(EpisodeEnd::Truncated);
        }
    }
}

/// What the environment measured of an episode: its forward distance and reward-term sums, for
/// the environments that report them.
type EpisodeMeasures = (
    Option<&'static ForwardDistance>,
    Option<&'static RewardTerms>,
);

/// Record stage, last: logs finished episodes and schedules the next scenario of their
/// instances (or idles them when an evaluation seed list has run out).
pub fn finish_episodes(
    mut counters: ResMut<StepCounters>,
    mut log: ResMut<EpisodeLog>,
    mut scenarios: ResMut<ScenarioSource>,
    strata: Option<Res<ScenarioStrata>>,
    mut instances: Query<(
        &EnvInstance,
        &mut Episode,
        &mut ResetRequest,
        EpisodeMeasures,
    )>,
) {
    let strata = strata.as_deref();
    let mut ended: Vec<_> = instances
        .iter_mut()
        .filter(|(_, episode, _, _)| episode.end.is_some())
        .collect();
    ended.sort_by_key(|(instance, ..)| instance.index);
    for (instance, mut episode, mut reset, (distance, terms)) in ended {
        let end = episode.end.expect("filtered on end");
        counters.episodes_finished += 1;
        if end == EpisodeEnd::Rejected {
            counters.episodes_rejected += 1;
        }
        log.finished.push(FinishedEpisode {
            instance: instance.index,
            seed: episode.seed,
            length: episode.step,
            episode_return: episode.episode_return,
            end,
            failure_probability: episode.failure_probability,
            acceptance_probability: episode.acceptance_probability,
            stratum: strata.and_then(|s| s.of(episode.seed)),
            forward_distance: distance.map(|d| d.0),
            reward_terms: terms.map_or_else(Vec::new, |t| {
                t.names
                    .iter()
                    .map(|n| n.to_string())
                    .zip(t.sums.iter().copied())
                    .collect()
            }),
        });
        let counter = episode.counter + 1;
        match scenarios.next_seed(instance.index, counter, strata) {
            Some(seed) => {
                *episode = Episode::start(seed, counter);
                reset.0 = Some(seed);
            }
            None => {
                *episode = Episode::idle(counter);
                reset.0 = None;
            }
        }
    }
}
