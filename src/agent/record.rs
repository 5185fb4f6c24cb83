//! The Record stage, learner side: this step's transitions go to the pending buffer of their
//! instance, or straight to the rollout once the episode is accepted. A verdict flushes the
//! pending prefix (accepted) or drops it (rejected).

use bevy::prelude::*;

use crate::agent::state::{Agent, PendingTransition, PolicyStep};
use crate::env::{EnvInstance, Observation, ResetRequest, StepOutcome};
use crate::episode::{Episode, EpisodeEnd, EpisodeVerdict, is_running};
use crate::rl::rollout::Transition;

/// Builds this step's transition for every running instance and routes it by verdict.
pub fn record_transitions(
    mut agent: ResMut<Agent>,
    mut verdicts: MessageReader<EpisodeVerdict>,
    instances: Query<(
        &EnvInstance,
        &Episode,
        &ResetRequest,
        &StepOutcome,
        &Observation,
        &PolicyStep,
    )>,
) {
    let agent = agent.state();
    let mut judged: Vec<Option<bool>> = vec![None; agent.pending.len()];
    for verdict in verdicts.read() {
        judged[verdict.instance] = Some(verdict.accepted);
    }
    let mut rows: Vec<_> = instances
        .iter()
        .filter(|(_, episode, reset, ..)| is_running(episode, reset))
        .collect();
    rows.sort_by_key(|row| row.0.index);

    for (instance, episode, _, outcome, next_obs, step) in rows {
        let index = instance.index;
        if episode.end == Some(EpisodeEnd::NonFinite) {
            // The state after this step is not finite: drop the step, and cut the episode at the
            // last finite observation (the one this step started from).
            agent.truncate_last(index, &step.raw_input);
            agent.settle(index, judged[index].or(episode.accepted));
            continue;
        }
        let truncated = episode.end == Some(EpisodeEnd::Truncated);
        let pending = PendingTransition {
            raw_obs: step.raw_input.clone(),
            raw_reward: outcome.reward,
            raw_final_obs: truncated.then(|| agent.raw_input(&next_obs.0, episode.step)),
            transition: Transition {
                obs: step.obs.clone(),
                action: step.action.clone(),
                log_prob: step.log_prob,
                value: step.value,
                reward: outcome.reward,
                terminated: episode.end == Some(EpisodeEnd::Terminated),
                truncated,
                final_obs: None,
                scenario_seed: episode.seed,
            },
        };
        match judged[index] {
            Some(accepted) => {
                agent.pending[index].push(pending);
                agent.settle(index, Some(accepted));
            }
            None if episode.accepted == Some(true) => agent.commit(index, pending),
            None => agent.pending[index].push(pending),
        }
    }
}
