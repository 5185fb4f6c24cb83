//! CoachNet in the pipeline: state traces (Score), prefix scoring (Score), episode records
//! (Record), the `mu` schedule (Judge) and fine-tuning (Learn).

use bevy::prelude::*;

use crate::agent::state::{LearnerFault, PolicyStep};
use crate::coach_ecs::state::{
    CoachLog, CoachResource, CoachSettings, CoachTrace, FinetuneClock, PendingLabels, ScoreSource,
    phi,
};
use crate::env::{EnvInstance, ResetRequest};
use crate::episode::{Episode, EpisodeEnd, PipelineSettings, StepCounters, is_running};

/// `Startup`: gives every instance a trace.
pub fn attach_traces(mut commands: Commands, instances: Query<Entity, With<EnvInstance>>) {
    for e in &instances {
        commands.entity(e).insert(CoachTrace::default());
    }
}

/// Score stage: appends this step's state (the observation the policy acted on) and phi.
pub fn trace_states(
    mut coach: ResMut<CoachResource>,
    settings: Res<CoachSettings>,
    counters: Res<StepCounters>,
    mut instances: Query<(&Episode, &ResetRequest, &PolicyStep, &mut CoachTrace)>,
) {
    let horizon = coach.coach().dims.horizon;
    let phi = phi(&settings, &counters);
    for (episode, reset, step, mut trace) in &mut instances {
        if !is_running(episode, reset) {
            continue;
        }
        if episode.step == 1 {
            trace.0.clear();
        }
        trace.0.push(&step.raw_obs, phi, horizon);
    }
}

/// Score stage: one batched forward pass for every episode that has just completed its prefix.
pub fn score_prefixes(
    mut coach: ResMut<CoachResource>,
    source: Res<ScoreSource>,
    pipeline: Res<PipelineSettings>,
    mut log: ResMut<CoachLog>,
    mut instances: Query<(&EnvInstance, &mut Episode, &ResetRequest, &CoachTrace)>,
) {
    let l = pipeline.prefix_len;
    let mut due: Vec<_> = instances
        .iter_mut()
        .filter(|(_, e, r, _)| {
            is_running(e, r) && e.step == l && e.accepted.is_none() && e.end.is_none()
        })
        .collect();
    if due.is_empty() {
        return;
    }
    due.sort_by_key(|row| row.0.index);
    let scores = match *source {
        ScoreSource::Constant(f) => vec![f; due.len()],
        ScoreSource::Coach(kind) => {
            let started = std::time::Instant::now();
            let coach = coach.coach();
            let s = coach.dims.state_dim;
            let prefixes: Vec<(&[f32], &[f32])> = due
                .iter()
                .filter_map(|(_, _, _, trace)| trace.0.prefix(l as usize, s))
                .collect();
            if prefixes.len() != due.len() {
                return;
            }
            let scores = coach.predict(kind, &prefixes);
            log.score_seconds += started.elapsed().as_secs_f64();
            scores
        }
    };
    for ((_, mut episode, _, _), f) in due.into_iter().zip(scores) {
        episode.failure_probability = Some(f);
        log.scores.push(f);
    }
}

/// Record stage: finished episodes (terminated or truncated) become dataset records while
/// collecting, or wait in [`PendingLabels`] for a label from the mean action where it is
/// present; rejected and non-finite episodes leave nothing.
pub fn store_episodes(
    mut coach: ResMut<CoachResource>,
    settings: Res<CoachSettings>,
    mut log: ResMut<CoachLog>,
    mut pending: Option<ResMut<PendingLabels>>,
    mut instances: Query<(&Episode, &mut CoachTrace)>,
) {
    let coach = coach.coach();
    let (h, s) = (coach.dims.horizon, coach.dims.state_dim);
    for (episode, mut trace) in &mut instances {
        let Some(end) = episode.end else {
            continue;
        };
        let recorder = std::mem::take(&mut trace.0);
        if settings.collect && matches!(end, EpisodeEnd::Terminated | EpisodeEnd::Truncated) {
            let mut record =
                recorder.finish(end == EpisodeEnd::Terminated, episode.step as usize, h, s);
            record.seed = episode.seed;
            match pending.as_deref_mut() {
                Some(pending) => pending.0.push(record),
                None => {
                    coach.add_record(record);
                    log.stored += 1;
                }
            }
        }
    }
}

/// Learn stage: fine-tunes the predictor every `M` environment steps on all data.
pub fn finetune(
    mut coach: ResMut<CoachResource>,
    settings: Res<CoachSettings>,
    counters: Res<StepCounters>,
    mut log: ResMut<CoachLog>,
    mut fault: ResMut<LearnerFault>,
    mut next: ResMut<FinetuneClock>,
) {
    let Some(schedule) = settings.finetune else {
        return;
    };
    let due = next.0.get_or_insert(schedule.every);
    if !schedule.is_due(counters.env_steps_total, due) {
        return;
    }
    let started = std::time::Instant::now();
    let result = coach.coach().train(schedule.kind, schedule.steps);
    log.finetune_seconds += started.elapsed().as_secs_f64();
    match result {
        Ok(stats) => log.finetunes.push((counters.env_steps_total, stats)),
        Err(error) => fault.0 = Some(format!("CoachNet fine-tuning: {error}")),
    }
}
