//! [`EnvFactory`]: how every driver adds an environment to the Apps it builds.

use bevy::prelude::*;
use std::sync::Arc;

use crate::config::ScenarioConfig;
use crate::env::environment::Environment;
use crate::envs::plugin::EnvironmentPlugin;
use crate::error::{Error, Result};

/// Builds an environment's factory for a `[scenario]` section.
type ScenarioBuilder = Arc<dyn Fn(&ScenarioConfig) -> EnvFactory + Send + Sync>;

/// An environment's [`Environment::describe_scenario`].
type ScenarioDescriber = Arc<dyn Fn(u64) -> Option<serde_json::Value> + Send + Sync>;

/// How to add an environment's plugin to an App. Training, evaluation and replay each build
/// their own App, so the environment is passed around as this factory.
#[derive(Clone)]
pub struct EnvFactory {
    name: String,
    install: Arc<dyn Fn(&mut App) + Send + Sync>,
    scenarios: Option<ScenarioBuilder>,
    describe: Option<ScenarioDescriber>,
}

impl EnvFactory {
    /// A factory for an environment that takes the config's scenario families: `build` makes
    /// the environment for a `[scenario]` section ([`configured`](Self::configured)); as it
    /// stands, the factory holds the environment with every family off.
    pub fn with_scenarios<E: Environment + Clone>(
        build: impl Fn(&ScenarioConfig) -> E + Send + Sync + 'static,
    ) -> Self {
        let build = Arc::new(build);
        let scenarios: ScenarioBuilder = {
            let build = build.clone();
            Arc::new(move |scenario: &ScenarioConfig| {
                let mut factory = EnvFactory::environment(build(scenario));
                factory.scenarios = None;
                factory
            })
        };
        let mut factory = EnvFactory::environment(build(&ScenarioConfig::default()));
        factory.scenarios = Some(scenarios);
        factory
    }

    /// The factory for a run whose config has `scenario`: the environment with those families,
    /// or this one when every family is off. An environment that takes no scenario families
    /// refuses a section with any of them on.
    pub fn configured(&self, scenario: &ScenarioConfig) -> Result<EnvFactory> {
        match &self.scenarios {
            Some(build) => {
                let mut factory = build(scenario);
                factory.scenarios = self.scenarios.clone();
                Ok(factory)
            }
            None if scenario.any_enabled() => Err(Error::OutOfRange {
                key: "scenario".into(),
                value: "a section with a family on".into(),
                allowed: format!(
                    "every family off: environment `{}` takes no scenario families (the \
                     locomotion tasks do)",
                    self.name
                ),
            }),
            None => Ok(self.clone()),
        }
    }

    /// A factory for an [`Environment`], run by [`EnvironmentPlugin`]; its name is its spec's.
    pub fn environment<E: Environment + Clone>(env: E) -> Self {
        let name = env.spec().name;
        let describer = env.clone();
        let mut factory = EnvFactory::new(name, EnvironmentPlugin { env });
        factory.describe = Some(Arc::new(move |seed| describer.describe_scenario(seed)));
        factory
    }

    /// A factory that adds clones of `plugin`: an environment written against the raw ECS
    /// contract. The plugin's [`EnvSpec`](crate::env::EnvSpec) must carry the same `name`.
    pub fn new<P: Plugin + Clone>(name: impl Into<String>, plugin: P) -> Self {
        EnvFactory {
            name: name.into(),
            install: Arc::new(move |app: &mut App| {
                app.add_plugins(plugin.clone());
            }),
            scenarios: None,
            describe: None,
        }
    }

    /// The environment's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// What a reset on scenario `seed` draws ([`Environment::describe_scenario`]); `None` for
    /// an environment that does not say, or one written against the raw ECS contract.
    pub fn describe_scenario(&self, seed: u64) -> Option<serde_json::Value> {
        self.describe.as_ref().and_then(|describe| describe(seed))
    }

    /// Adds the environment's plugin to `app`.
    pub fn install(&self, app: &mut App) {
        (self.install)(app)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::cartpole::{CartPole, initial_state};
    use crate::envs::locomotion::env::Locomotion;
    use crate::envs::locomotion::robot::builtin_robot;
    use crate::seed::Scenario;

    #[derive(Clone)]
    struct BarePlugin;

    impl Plugin for BarePlugin {
        fn build(&self, _app: &mut App) {}
    }

    /// An environment's factory describes a scenario as the environment draws it, a configured
    /// factory with the config's families, and a raw ECS plugin not at all.
    #[test]
    fn a_factory_describes_the_scenarios_its_environment_draws() {
        let cartpole = EnvFactory::environment(CartPole::default());
        let record = cartpole.describe_scenario(7).unwrap();
        let drawn = initial_state(&mut Scenario::new(7));
        assert_eq!(record["seed"], 7);
        assert_eq!(record["state"], serde_json::json!(drawn));
        assert_ne!(record, cartpole.describe_scenario(8).unwrap());

        let robot = builtin_robot("hopper").unwrap();
        let hopper = EnvFactory::with_scenarios(move |scenario| {
            Locomotion::with_scenario(robot.clone(), scenario.clone())
        });
        assert!(hopper.describe_scenario(7).unwrap()["terrain"].is_null());
        let mut scenario = ScenarioConfig::default();
        scenario.terrain.enabled = true;
        let on = hopper
            .configured(&scenario)
            .unwrap()
            .describe_scenario(7)
            .unwrap();
        assert_eq!(
            on["terrain"]["blocks"].as_array().unwrap().len(),
            scenario.terrain.blocks
        );
        // The joint offsets are the reset's, whatever the families.
        assert_eq!(
            on["joint_offsets"],
            hopper.describe_scenario(7).unwrap()["joint_offsets"]
        );

        assert_eq!(
            EnvFactory::new("bare", BarePlugin).describe_scenario(7),
            None
        );
    }
}
