//! [`CoachNetPlugin`]: the stage sets of one control step, and nothing else but wiring.

use bevy::prelude::*;
use bevy_rapier3d::prelude::PhysicsSet;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;

use crate::episode::{
    EpisodeLog, EpisodeVerdict, PipelineSettings, Resimulating, Sampler, ScenarioSource,
    StepCounters,
};
use crate::physics::plugin::PhysicsPlugin;
use crate::pipeline::clock::add_stage_clock;
use crate::pipeline::episodes::{
    advance_episodes, finish_episodes, record_actions, spawn_instances,
};
use crate::pipeline::judge::{JudgeRng, advance_rule, judge_episodes};
use crate::pipeline::resume;
use crate::resume_part::RegisterResumePart;
use crate::sampler::AcceptanceRule;
use crate::schedule::{RecordSet, Stage, Telemetry};

/// The generic pipeline: stage sets, physics, instances, episode bookkeeping, the verdict path
/// and the stage clock. Add an environment plugin (which inserts [`EnvSpec`](crate::env::EnvSpec)) and, to
/// learn, an [`AgentPlugin`](crate::agent::plugin::AgentPlugin).
#[derive(Debug, Clone)]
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
            .insert_resource(Sampler(self.rule.clone()))
            .insert_resource(JudgeRng(Xoshiro256PlusPlus::seed_from_u64(
                self.settings.judge_seed,
            )))
            .init_resource::<StepCounters>()
            .init_resource::<EpisodeLog>()
            .add_message::<EpisodeVerdict>()
            .add_plugins(PhysicsPlugin {
                settings: self.settings.physics,
            })
            .register_resume_part(resume::part());
        Stage::configure_order(app);
        app.configure_sets(
            Update,
            (
                Stage::Act,
                Stage::Score,
                Stage::Judge,
                Stage::Record,
                Stage::Learn,
            )
                .distributive_run_if(not(resource_exists::<Resimulating>)),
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
        .configure_sets(Last, Telemetry.run_if(not(resource_exists::<Resimulating>)))
        .add_systems(PreStartup, spawn_instances)
        .add_systems(Update, record_actions.in_set(Stage::Actuate))
        .add_systems(Update, advance_episodes.in_set(Stage::Score))
        .add_systems(
            Update,
            (advance_rule, judge_episodes).chain().in_set(Stage::Judge),
        )
        .add_systems(Update, finish_episodes.in_set(RecordSet::Episodes));
        add_stage_clock(app);
    }
}
