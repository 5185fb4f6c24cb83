//! The Judge stage: one verdict per episode, through [`EpisodeVerdict`].

use bevy::prelude::*;
use rand::RngExt;
use rand::rngs::Xoshiro256PlusPlus;

use crate::env::{EnvInstance, ResetRequest};
use crate::episode::{
    Episode, EpisodeEnd, EpisodeVerdict, PipelineSettings, Sampler, StepCounters, VerdictReason,
    is_running,
};

/// The random generator of the acceptance draws, seeded from the pipeline settings.
#[derive(Resource)]
pub struct JudgeRng(pub Xoshiro256PlusPlus);

/// Judge stage, first: the rule's schedule (`mu`, or the followed acceptance rate) moves to
/// the step count.
pub fn advance_rule(mut rule: ResMut<Sampler>, counters: Res<StepCounters>) {
    rule.advance(counters.env_steps_total);
}

/// Judges every running episode that has just reached the rule's verdict step (its prefix, or
/// for the oracle its outcome: its end or CoachNet's horizon), and accepts outright every
/// episode that ended before its prefix. Rejected episodes are marked ended, so the Record stage
/// drops their transitions and the Reset stage restarts their instance at once.
///
/// The budget counts a rejected episode's prefix and nothing after it, as a prefix rule's would:
/// the steps the oracle held past the prefix count when it keeps the episode, and otherwise go
/// to [`StepCounters::env_steps_unbudgeted`].
pub fn judge_episodes(
    settings: Res<PipelineSettings>,
    mut rule: ResMut<Sampler>,
    mut rng: ResMut<JudgeRng>,
    mut counters: ResMut<StepCounters>,
    mut verdicts: MessageWriter<EpisodeVerdict>,
    mut instances: Query<(Entity, &EnvInstance, &mut Episode, &ResetRequest)>,
) {
    let verdict_step = rule.verdict_step(settings.prefix_len);
    let mut due: Vec<_> = instances
        .iter_mut()
        .filter(|(_, _, episode, reset)| {
            is_running(episode, reset)
                && episode.accepted.is_none()
                && (episode.end.is_some() || episode.step >= verdict_step)
        })
        .collect();
    due.sort_by_key(|(_, instance, ..)| instance.index);
    for (entity, instance, mut episode, _) in due {
        // An episode that ended by its verdict step is kept as it is; the oracle, which judges
        // outcomes, keeps that way only those that ended within their prefix.
        let ended_first = episode.end.is_some()
            && (!rule.waits_for_outcome() || episode.step <= settings.prefix_len);
        let (p, accepted, reason) = if ended_first {
            (1.0, true, VerdictReason::EndedBeforePrefix)
        } else {
            let (score, reason) = if rule.waits_for_outcome() {
                let failed = episode.end == Some(EpisodeEnd::Terminated);
                (Some(if failed { 1.0 } else { 0.0 }), VerdictReason::Outcome)
            } else {
                (episode.failure_probability, VerdictReason::Prefix)
            };
            let p = rule.judge(score);
            let accepted = p >= 1.0 || rng.0.random::<f32>() < p;
            (p, accepted, reason)
        };
        episode.accepted = Some(accepted);
        episode.acceptance_probability = Some(p);
        counters.verdicts += 1;
        let held = std::mem::take(&mut episode.held_steps) as u64;
        if accepted {
            counters.env_steps_total += held;
            counters.env_steps_accepted += episode.step as u64;
        } else {
            counters.env_steps_unbudgeted += held;
            episode.end = Some(EpisodeEnd::Rejected);
        }
        verdicts.write(EpisodeVerdict {
            entity,
            instance: instance.index,
            scenario_seed: episode.seed,
            episode_step: episode.step,
            failure_probability: episode.failure_probability,
            acceptance_probability: p,
            accepted,
            reason,
        });
    }
}
