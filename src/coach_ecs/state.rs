//! CoachNet's ECS state: the predictors as a resource, what a run does with them, each
//! instance's trace, and the log a driver drains.

use bevy::platform::cell::SyncCell;
use bevy::prelude::*;
use serde::{Deserialize, Serialize};

use crate::coach::dataset::{EpisodeRecord, EpisodeRecorder};
use crate::coach::predictor::{Coach, CoachTrainStats};
use crate::config::CoachKind;
use crate::episode::StepCounters;

/// CoachNet's state, as a resource (burn modules are `Send`, not `Sync`).
#[derive(Resource)]
pub struct CoachResource(pub SyncCell<Coach>);

impl CoachResource {
    /// Wraps CoachNet's state.
    pub fn new(coach: Coach) -> Self {
        CoachResource(SyncCell::new(coach))
    }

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

/// The step count at which fine-tuning is next due (`None` until the first step sets it to one
/// period): a resource rather than a system's local, so that a resume point can hold it.
#[derive(Resource, Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FinetuneClock(pub Option<u64>);

/// Finished episodes' records waiting for the label of a rollout under the mean action
/// (`coach.label_action = "mean"`): present only then. The Record stage queues them here in
/// place of the store; the driver labels them after the control step and stores them, in order.
#[derive(Resource, Debug, Default)]
pub struct PendingLabels(pub Vec<EpisodeRecord>);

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
    /// Control steps simulated, over the whole run, by the rollouts that labelled records from
    /// the mean action: simulation apart from the budget, which no learner sees.
    pub label_steps: u64,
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
