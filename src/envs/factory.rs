//! [`EnvFactory`]: how every driver adds an environment to the Apps it builds.

use bevy::prelude::*;
use std::sync::Arc;

use crate::env::environment::Environment;
use crate::envs::plugin::EnvironmentPlugin;

/// How to add an environment's plugin to an App. Training, evaluation and replay each build
/// their own App, so the environment is passed around as this factory.
#[derive(Clone)]
pub struct EnvFactory {
    name: String,
    install: Arc<dyn Fn(&mut App) + Send + Sync>,
}

impl EnvFactory {
    /// A factory for an [`Environment`], run by [`EnvironmentPlugin`]; its name is its spec's.
    pub fn environment<E: Environment + Clone>(env: E) -> Self {
        let name = env.spec().name;
        EnvFactory::new(name, EnvironmentPlugin { env })
    }

    /// A factory that adds clones of `plugin`: an environment written against the raw ECS
    /// contract. The plugin's [`EnvSpec`](crate::env::EnvSpec) must carry the same `name`.
    pub fn new<P: Plugin + Clone>(name: impl Into<String>, plugin: P) -> Self {
        EnvFactory {
            name: name.into(),
            install: Arc::new(move |app: &mut App| {
                app.add_plugins(plugin.clone());
            }),
        }
    }

    /// The environment's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Adds the environment's plugin to `app`.
    pub fn install(&self, app: &mut App) {
        (self.install)(app)
    }
}
