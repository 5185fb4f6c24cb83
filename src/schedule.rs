//! The stages of one control step, as Bevy system sets.
//!
//! One `app.update()` is one control step of every instance. The stages run in the `Update`
//! schedule, chained in this order:
//!
//! ```text
//! Act -> Actuate -> Physics -> Observe -> Score -> Judge -> Record -> Reset -> Learn
//! ```
//!
//! and [`Telemetry`] runs in `Last`. Physics holds bevy_rapier's own sets (sync, step,
//! writeback) with a fixed timestep of `EnvSpec::control_dt`, split into `EnvSpec::substeps`
//! rapier steps.

use bevy::prelude::*;

/// The stages of one control step, in order.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stage {
    /// The policy reads every observation as one batch and writes actions.
    Act,
    /// The environment turns actions into forces and torques.
    Actuate,
    /// bevy_rapier: sync, `substeps` simulation steps, writeback.
    Physics,
    /// The environment writes observations, rewards and terminations.
    Observe,
    /// Episode bookkeeping, then the failure predictor scores prefixes that just reached `l`.
    Score,
    /// The acceptance rule turns scores into verdicts.
    Judge,
    /// Transitions go to pending buffers or the rollout; finished episodes are logged.
    Record,
    /// Ended and rejected instances get a new seeded scenario.
    Reset,
    /// Learner updates.
    Learn,
}

impl Stage {
    /// Every stage in execution order.
    pub const ORDER: [Stage; 9] = [
        Stage::Act,
        Stage::Actuate,
        Stage::Physics,
        Stage::Observe,
        Stage::Score,
        Stage::Judge,
        Stage::Record,
        Stage::Reset,
        Stage::Learn,
    ];

    /// Chains the stages in the `Update` schedule, in [`Stage::ORDER`].
    pub fn configure_order(app: &mut App) {
        app.configure_sets(
            Update,
            (
                Stage::Act,
                Stage::Actuate,
                Stage::Physics,
                Stage::Observe,
                Stage::Score,
                Stage::Judge,
                Stage::Record,
                Stage::Reset,
                Stage::Learn,
            )
                .chain(),
        );
    }
}

/// Logging stage, run in `Last` after the control step. A disabled stream costs nothing.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Telemetry;

/// Sub-order of the Record stage: learners record transitions before episodes are closed.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RecordSet {
    /// Learners turn the step into transitions (pending or rollout).
    Transitions,
    /// Finished episodes are logged and their instances scheduled for reset.
    Episodes,
}
