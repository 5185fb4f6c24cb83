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

/// Judges every running episode that has just completed its prefix, and accepts outright every
/// episode that ended before it. Rejected episodes are marked ended, so the Record stage drops
/// their prefix and the Reset stage restarts their instance at once.
pub fn judge_episodes(
    settings: Res<PipelineSettings>,
    mut rule: ResMut<Sampler>,
    mut rng: ResMut<JudgeRng>,
    mut counters: ResMut<StepCounters>,
    mut verdicts: MessageWriter<EpisodeVerdict>,
    mut instances: Query<(Entity, &EnvInstance, &mut Episode, &ResetRequest)>,
) {
    let mut due: Vec<_> = instances
        .iter_mut()
        .filter(|(_, _, episode, reset)| {
            is_running(episode, reset)
                && episode.accepted.is_none()
                && (episode.end.is_some() || episode.step >= settings.prefix_len)
        })
        .collect();
    due.sort_by_key(|(_, instance, ..)| instance.index);
    for (entity, instance, mut episode, _) in due {
        let (p, accepted, reason) = if episode.end.is_some() {
            (1.0, true, VerdictReason::EndedBeforePrefix)
        } else {
            let p = rule.judge(episode.failure_probability);
            let accepted = p >= 1.0 || rng.0.random::<f32>() < p;
            (p, accepted, VerdictReason::Prefix)
        };
        episode.accepted = Some(accepted);
        counters.verdicts += 1;
        if accepted {
            counters.env_steps_accepted += episode.step as u64;
        } else {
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
