//! [`PhysicsPlugin`]: bevy_rapier in the Physics stage, with a fixed timestep and the
//! instances' worlds stepped in parallel, and nothing else but wiring.

use bevy::platform::collections::HashSet;
use bevy::prelude::*;
use bevy_rapier3d::plugin::RapierContextInitialization;
use bevy_rapier3d::prelude::{NoUserData, PhysicsSet, RapierPhysicsPlugin, TimestepMode};

use crate::env::{EnvSpec, PhysicsSettings};
use crate::physics::worlds::{PhysicsPool, RapierTimers, refuse_unlinked_bodies, step_worlds};

/// bevy_rapier's sync and writeback sets with coachnet's own stepping in between
/// ([`step_worlds`]): a fixed timestep of `EnvSpec::control_dt` in `EnvSpec::substeps` rapier
/// steps per world. The worlds themselves are spawned by the pipeline, one per instance or one
/// shared, so rapier's automatic default context is turned off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhysicsPlugin {
    /// World layout and stepping threads.
    pub settings: PhysicsSettings,
}

impl Plugin for PhysicsPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(self.settings)
            .insert_resource(PhysicsPool::new(self.settings.threads))
            .init_resource::<RapierTimers>()
            .insert_resource(RapierContextInitialization::NoAutomaticRapierContext)
            .add_plugins(
                RapierPhysicsPlugin::<NoUserData>::default()
                    .in_schedule(Update)
                    .with_physics_sets_systems(HashSet::from_iter([
                        PhysicsSet::SyncBackend,
                        PhysicsSet::Writeback,
                    ])),
            )
            .add_systems(PostStartup, refuse_unlinked_bodies)
            .add_systems(Update, step_worlds.in_set(PhysicsSet::StepSimulation));
    }

    fn finish(&self, app: &mut App) {
        let spec = app
            .world()
            .get_resource::<EnvSpec>()
            .cloned()
            .expect("PhysicsPlugin needs an environment plugin that inserts EnvSpec");
        app.insert_resource(TimestepMode::Fixed {
            dt: spec.control_dt,
            substeps: spec.substeps,
        });
    }
}
