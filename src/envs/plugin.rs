//! [`EnvironmentPlugin`]: any [`Environment`] in the stage sets, and nothing else but wiring.

use bevy::prelude::*;
use bevy_rapier3d::prelude::PhysicsSet;

use crate::env::environment::Environment;
use crate::envs::systems::{
    EnvironmentResource, actuate, capture_pristine_worlds, observe, reset, spawn_instances,
};
use crate::schedule::Stage;

/// Runs an [`Environment`]: its spec and itself as resources, its instances' bodies spawned in
/// `Startup`, and its actuate, observe and reset in their stages. When the environment restores
/// worlds, each separate world is captured after its first physics step.
#[derive(Debug, Clone)]
pub struct EnvironmentPlugin<E> {
    /// The environment.
    pub env: E,
}

impl<E: Environment + Clone> Plugin for EnvironmentPlugin<E> {
    fn build(&self, app: &mut App) {
        app.insert_resource(self.env.spec())
            .insert_resource(EnvironmentResource(self.env.clone()))
            .add_systems(Startup, spawn_instances::<E>);
        if self.env.restores_world() {
            app.add_systems(
                Update,
                capture_pristine_worlds
                    .after(PhysicsSet::StepSimulation)
                    .in_set(Stage::Physics),
            );
        }
        app.add_systems(Update, actuate::<E>.in_set(Stage::Actuate))
            .add_systems(Update, observe::<E>.in_set(Stage::Observe))
            .add_systems(Update, reset::<E>.in_set(Stage::Reset));
    }
}
