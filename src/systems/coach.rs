//! CoachNet in the pipeline: state traces (Score), prefix scoring (Score), episode records
//! (Record), the `mu` schedule (Judge) and fine-tuning (Learn).

use bevy::platform::cell::SyncCell;
use bevy::prelude::*;

use crate::agent::PolicyStep;
use crate::coach::dataset::EpisodeRecorder;
use crate::coach::model::CoachKind;
use crate::coach::{Coach, CoachTrainStats};
use crate::env::{EnvInstance, ResetRequest};
use crate::pipeline::{Episode, EpisodeEnd, PipelineSettings, StepCounters};
use crate::sampler::AcceptanceRule;
use crate::systems::episodes::is_running;
use crate::systems::learn::LearnerFault;

/// CoachNet's state, as a resource (burn modules are `Send`, not `Sync`).
#[derive(Resource)]
pub struct CoachResource(pub SyncCell<Coach>);

impl CoachResource {
    /// Exclusive access.
    pub fn coach(&mut self) -> &mut Coach {
        self.0.get()
    }
}

/// Where prefix scores come from.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub enum ScoreSource {
    /// The CoachNet predictor of this kind.
    Coach(CoachKind),
    /// A fixed failure probability for every prefix (a stub, for tests and ablations).
    Constant(f32),
}

/// What the coach systems do in this run.
#[derive(Resource, Debug, Clone, PartialEq)]
pub struct CoachSettings {
    /// Agent age (env steps) before this run started, for phi.
    pub age_offset: u64,
    /// The agent does not learn in this App (evaluation): its age stays `age_offset`.
    pub age_frozen: bool,
    /// phi = age / phi_scale.
    pub phi_scale: f64,
    /// Store finished episodes in the dataset.
    pub collect: bool,
    /// When to fine-tune the predictor that scores prefixes; `None`: never.
    pub finetune: Option<FinetuneSchedule>,
}

/// CoachNet's fine-tuning during stage 2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FinetuneSchedule {
    /// The predictor to fine-tune.
    pub kind: CoachKind,
    /// Every this many environment steps (`M`).
    pub every: u64,
    /// Optimiser steps per pass.
    pub steps: usize,
    /// The run's step budget: a pass that falls due at or after it is skipped, because the run
    /// ends at that step and nothing it samples would use the new predictor.
    pub budget: u64,
}

impl FinetuneSchedule {
    /// Whether a pass runs at `env_steps_total`, with `next_due` the step of the next pass
    /// (advanced by `every` once reached). Steps come in jumps of `n_envs`, so a pass runs at
    /// the first step at or past its due step.
    pub fn is_due(&self, env_steps_total: u64, next_due: &mut u64) -> bool {
        if env_steps_total < *next_due {
            return false;
        }
        *next_due += self.every;
        env_steps_total < self.budget
    }
}

/// Per-instance trace of the current episode.
#[derive(Component, Debug, Clone, Default)]
pub struct CoachTrace(pub EpisodeRecorder);

/// Fine-tuning passes since the driver last drained them.
#[derive(Resource, Debug, Default)]
pub struct CoachLog {
    /// `(env_steps_total, stats)` per pass.
    pub finetunes: Vec<(u64, CoachTrainStats)>,
    /// Predicted failure probabilities of the prefixes scored since the last drain.
    pub scores: Vec<f32>,
    /// Records stored since the last drain.
    pub stored: u64,
    /// Wall seconds spent scoring prefixes, over the whole run.
    pub score_seconds: f64,
    /// Wall seconds spent fine-tuning, over the whole run.
    pub finetune_seconds: f64,
}

/// `Startup`: gives every instance a trace.
pub fn attach_traces(mut commands: Commands, instances: Query<Entity, With<EnvInstance>>) {
    for e in &instances {
        commands.entity(e).insert(CoachTrace::default());
    }
}

/// The agent's age as CoachNet's phi.
pub fn phi(settings: &CoachSettings, counters: &StepCounters) -> f32 {
    let steps = if settings.age_frozen {
        0
    } else {
        counters.env_steps_total
    };
    ((settings.age_offset + steps) as f64 / settings.phi_scale) as f32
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

/// Judge stage, first: `mu` follows its schedule.
pub fn advance_mu(mut rule: ResMut<AcceptanceRule>, counters: Res<StepCounters>) {
    rule.advance(counters.env_steps_total);
}

/// Record stage: finished episodes (terminated or truncated) become dataset records while
/// collecting; rejected and non-finite episodes leave nothing.
pub fn store_episodes(
    mut coach: ResMut<CoachResource>,
    settings: Res<CoachSettings>,
    mut log: ResMut<CoachLog>,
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
            let record =
                recorder.finish(end == EpisodeEnd::Terminated, episode.step as usize, h, s);
            coach.add_record(record);
            log.stored += 1;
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
    mut next: Local<Option<u64>>,
) {
    let Some(schedule) = settings.finetune else {
        return;
    };
    let due = next.get_or_insert(schedule.every);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finetuning_runs_every_m_steps_but_not_at_the_last_step() {
        let schedule = FinetuneSchedule {
            kind: CoachKind::Wsp,
            every: 1000,
            steps: 5,
            budget: 3000,
        };
        let mut next = schedule.every;
        let ran: Vec<u64> = (0..=3000u64)
            .step_by(7)
            .chain([3000])
            .filter(|&step| schedule.is_due(step, &mut next))
            .collect();
        // 1000 and 2000 are not multiples of 7: the first steps past them.
        assert_eq!(ran, vec![1001, 2002]);
    }
}
