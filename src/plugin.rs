//! [`CoachNetPlugin`]: the stage sets of one control step, and nothing else but wiring.
//!
//! One `app.update()` is one control step of every instance. The stages run in the `Update`
//! schedule, chained in this order:
//!
//! ```text
//! Act -> Actuate -> Physics -> Observe -> Score -> Judge -> Record -> Reset -> Learn
//! ```
//!
//! and [`Telemetry`] runs in `Last`. Physics holds bevy_rapier's own sets (sync, step, writeback)
//! with a fixed timestep of `EnvSpec::control_dt`, split into `EnvSpec::substeps` rapier steps.

use bevy::platform::collections::HashSet;
use bevy::prelude::*;
use bevy_rapier3d::plugin::RapierContextInitialization;
use bevy_rapier3d::prelude::{NoUserData, PhysicsSet, RapierPhysicsPlugin, TimestepMode};

use crate::env::EnvSpec;
use crate::physics::{PhysicsPool, RapierTimers, step_worlds};
use crate::pipeline::{EpisodeLog, PipelineSettings, ScenarioSource, StepCounters};
use crate::sampler::{AcceptanceRule, EpisodeVerdict};
use crate::systems::judge::JudgeRng;
use crate::systems::{episodes, judge};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;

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

/// The generic pipeline: stage sets, physics, instances, episode bookkeeping and the verdict
/// path. Add an environment plugin (which inserts [`EnvSpec`]) and, to learn, an
/// [`AgentPlugin`](crate::agent::AgentPlugin).
pub struct CoachNetPlugin {
    /// Instance count, prefix length and judge seed.
    pub settings: PipelineSettings,
    /// Where scenario seeds come from.
    pub scenarios: ScenarioSource,
    /// The acceptance rule of the Judge stage.
    pub rule: AcceptanceRule,
}

impl Plugin for CoachNetPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(self.settings.clone())
            .insert_resource(self.scenarios.clone())
            .insert_resource(self.rule.clone())
            .insert_resource(JudgeRng(Xoshiro256PlusPlus::seed_from_u64(
                self.settings.judge_seed,
            )))
            .init_resource::<StepCounters>()
            .init_resource::<EpisodeLog>()
            .add_message::<EpisodeVerdict>()
            .insert_resource(self.settings.physics)
            .insert_resource(PhysicsPool::new(self.settings.physics.threads))
            .init_resource::<RapierTimers>()
            // The pipeline spawns the physics worlds itself (one per instance, or one shared).
            .insert_resource(RapierContextInitialization::NoAutomaticRapierContext)
            .add_plugins(
                RapierPhysicsPlugin::<NoUserData>::default()
                    .in_schedule(Update)
                    .with_physics_sets_systems(HashSet::from_iter([
                        PhysicsSet::SyncBackend,
                        PhysicsSet::Writeback,
                    ])),
            )
            .add_systems(Update, step_worlds.in_set(PhysicsSet::StepSimulation))
            .configure_sets(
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
            )
            .configure_sets(
                Update,
                (
                    PhysicsSet::SyncBackend,
                    PhysicsSet::StepSimulation,
                    PhysicsSet::Writeback,
                )
                    .in_set(Stage::Physics),
            )
            .configure_sets(
                Update,
                (RecordSet::Transitions, RecordSet::Episodes)
                    .chain()
                    .in_set(Stage::Record),
            )
            .configure_sets(Last, Telemetry)
            .add_systems(PreStartup, episodes::spawn_instances)
            .add_systems(Update, episodes::advance_episodes.in_set(Stage::Score))
            .add_systems(Update, judge::judge_episodes.in_set(Stage::Judge))
            .add_systems(
                Update,
                episodes::finish_episodes.in_set(RecordSet::Episodes),
            );
    }

    fn finish(&self, app: &mut App) {
        let spec = app
            .world()
            .get_resource::<EnvSpec>()
            .cloned()
            .expect("CoachNetPlugin needs an environment plugin that inserts EnvSpec");
        app.insert_resource(TimestepMode::Fixed {
            dt: spec.control_dt,
            substeps: spec.substeps,
        });
    }
}
