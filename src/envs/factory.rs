//! [`EnvFactory`]: how every driver adds an environment to the Apps it builds.

use bevy::prelude::*;
use std::sync::Arc;

use crate::config::{Config, ScenarioSection};
use crate::env::environment::{Environment, ScenarioFamilies, Stratum};
use crate::env::{EnvSpec, GroundContactFrequency};
use crate::envs::plugin::EnvironmentPlugin;
use crate::episode::ScenarioStrata;
use crate::error::{Error, Result};
use crate::seed::training_scenario_seed;

/// An environment configured for a run: its factory, its section with every default written
/// out, and its scenario distribution in words.
type Configured = (EnvFactory, ScenarioSection, String);

/// Builds an environment's factory for a run's config.
type ScenarioBuilder = Arc<dyn Fn(&Config) -> Result<Configured> + Send + Sync>;

/// An environment's [`Environment::describe_scenario`].
type ScenarioDescriber = Arc<dyn Fn(u64) -> Option<serde_json::Value> + Send + Sync>;

/// An environment's [`Environment::scenario_stratum`].
type StratumOf = Arc<dyn Fn(u64) -> Option<Stratum> + Send + Sync>;

/// What a report says of the scenarios of an environment without families.
const OWN_RESET: &str = "the environment's own reset";

/// What a config sets in place of an environment's own spec and physics (`env.max_episode_steps`,
/// `physics.solver_iterations`, `physics.ground_contact_frequency`); `None`: the environment's.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct SpecOverrides {
    max_episode_steps: Option<u32>,
    solver_iterations: Option<usize>,
    ground_contact_frequency: Option<f32>,
}

/// How to add an environment's plugin to an App. Training, evaluation and replay each build
/// their own App, so the environment is passed around as this factory.
#[derive(Clone)]
pub struct EnvFactory {
    name: String,
    install: Arc<dyn Fn(&mut App) + Send + Sync>,
    scenarios: Option<ScenarioBuilder>,
    describe: Option<ScenarioDescriber>,
    strata: Option<StratumOf>,
    distribution: Arc<str>,
    /// What the config sets in place of the environment's own physics and step limit.
    overrides: SpecOverrides,
    /// The environment-specific `env.*` keys its environment reads (`robot`, `contact_flags`,
    /// `friction_combine`);
    /// a config that sets another is refused.
    env_keys: &'static [&'static str],
}

impl EnvFactory {
    /// A factory for an environment that takes scenario families `S` from the config's
    /// `[scenario]` section: `build` makes the environment for them
    /// ([`configured`](Self::configured)); as it stands, the factory holds the environment with
    /// `S::default()`.
    pub fn with_scenarios<S: ScenarioFamilies, E: Environment + Clone>(
        build: impl Fn(&S) -> E + Send + Sync + 'static,
    ) -> Self {
        let default = build(&S::default());
        EnvFactory::with_config(default, move |_: &Config, families: &S| Ok(build(families)))
    }

    /// [`with_scenarios`](Self::with_scenarios) for an environment that reads more of the
    /// run's config than its families (a locomotion task's `env.robot`): `build` makes it for
    /// a config and its families, and may refuse the config; as it stands, the factory holds
    /// `default`.
    pub fn with_config<S: ScenarioFamilies, E: Environment + Clone>(
        default: E,
        build: impl Fn(&Config, &S) -> Result<E> + Send + Sync + 'static,
    ) -> Self {
        let scenarios: ScenarioBuilder = Arc::new(move |config: &Config| {
            let families: S = config.scenario.parse()?;
            families.validate(config)?;
            let mut factory = EnvFactory::environment(build(config, &families)?);
            factory.distribution = families.describe().into();
            Ok((factory, ScenarioSection::of(&families), families.describe()))
        });
        let families = S::default();
        let mut factory = EnvFactory::environment(default);
        factory.distribution = families.describe().into();
        factory.scenarios = Some(scenarios);
        factory
    }

    /// The factory for a run on `config`, with its `[scenario]` families. An environment that
    /// takes no families refuses a section that holds anything but families that are off.
    pub fn configured(&self, config: &Config) -> Result<EnvFactory> {
        Ok(self.configure(config)?.0)
    }

    /// [`configured`](Self::configured), with the section as the environment reads it, every
    /// default written out (what a run directory's `config.toml` holds), and the scenario
    /// distribution in words.
    pub fn configure(&self, config: &Config) -> Result<Configured> {
        self.refuse_unread_env_keys(config)?;
        let (mut factory, section, words) = self.configure_scenarios(config)?;
        factory.env_keys = self.env_keys;
        factory.overrides = SpecOverrides {
            max_episode_steps: config.env.max_episode_steps,
            solver_iterations: config.physics.solver_iterations,
            ground_contact_frequency: config.physics.ground_contact_frequency,
        };
        Ok((factory, section, words))
    }

    /// Declares the environment-specific `env.*` keys (`robot`, `contact_flags`) that `build`
    /// reads; a config that sets one it does not read is refused, never ignored.
    pub fn reading_env_keys(mut self, keys: &'static [&'static str]) -> Self {
        self.env_keys = keys;
        self
    }

    fn refuse_unread_env_keys(&self, config: &Config) -> Result<()> {
        let set = [
            ("robot", config.env.robot.is_some()),
            ("contact_flags", config.env.contact_flags.is_some()),
            ("friction_combine", config.env.friction_combine.is_some()),
            (
                "mjcf_soft_constraints",
                config.env.mjcf_soft_constraints.is_some(),
            ),
            ("mjcf_reading", config.env.mjcf_reading.is_some()),
            ("link_damping", config.env.link_damping.is_some()),
        ];
        for (key, is_set) in set {
            if is_set && !self.env_keys.contains(&key) {
                return Err(Error::OutOfRange {
                    key: format!("env.{key}"),
                    value: "a value".into(),
                    allowed: format!(
                        "nothing: environment `{}` does not read it (the locomotion tasks do)",
                        self.name
                    ),
                });
            }
        }
        Ok(())
    }

    fn configure_scenarios(&self, config: &Config) -> Result<Configured> {
        match &self.scenarios {
            Some(build) => {
                let (mut factory, section, words) = build(config)?;
                factory.scenarios = self.scenarios.clone();
                Ok((factory, section, words))
            }
            None if !config.scenario.all_off() => Err(Error::OutOfRange {
                key: "scenario".into(),
                value: format!(
                    "a section with {}",
                    match config.scenario.enabled_families().as_slice() {
                        [] => "keys other than families that are off".to_string(),
                        on => format!("{} on", on.join(", ")),
                    }
                ),
                allowed: format!(
                    "no family: environment `{}` takes no scenario families (the locomotion \
                     tasks do)",
                    self.name
                ),
            }),
            None => Ok((
                self.clone(),
                config.scenario.clone(),
                self.distribution.to_string(),
            )),
        }
    }

    /// The scenario distribution of this factory's environment, in words, for reports.
    pub fn distribution(&self) -> &str {
        &self.distribution
    }

    /// A factory for an [`Environment`], run by [`EnvironmentPlugin`]; its name is its spec's.
    pub fn environment<E: Environment + Clone>(env: E) -> Self {
        let name = env.spec().name;
        let describer = env.clone();
        let env_for_strata = env.clone();
        let mut factory = EnvFactory::new(name, EnvironmentPlugin { env });
        factory.describe = Some(Arc::new(move |seed| describer.describe_scenario(seed)));
        let classifier = env_for_strata;
        factory.strata = Some(Arc::new(move |seed| classifier.scenario_stratum(seed)));
        factory
    }

    /// A factory that adds clones of `plugin`: an environment written against the raw ECS
    /// contract. The plugin's [`EnvSpec`] must carry the same `name`.
    pub fn new<P: Plugin + Clone>(name: impl Into<String>, plugin: P) -> Self {
        EnvFactory {
            name: name.into(),
            install: Arc::new(move |app: &mut App| {
                app.add_plugins(plugin.clone());
            }),
            scenarios: None,
            describe: None,
            strata: None,
            distribution: OWN_RESET.into(),
            overrides: SpecOverrides::default(),
            env_keys: &[],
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

    /// The stratum of scenario `seed` ([`Environment::scenario_stratum`]); `None` where the
    /// scenarios have no strata.
    pub fn scenario_stratum(&self, seed: u64) -> Option<Stratum> {
        self.strata.as_ref().and_then(|stratum_of| stratum_of(seed))
    }

    /// Whether this environment's scenarios fall in strata, judged on the first `probes`
    /// training scenario seeds of `run_seed`: how many of them were hard, or `None` when none
    /// had a stratum.
    pub fn hard_scenarios_among(&self, run_seed: u64, probes: u64) -> Option<u64> {
        let mut classified = false;
        let mut hard = 0;
        for k in 0..probes {
            if let Some(stratum) = self.scenario_stratum(training_scenario_seed(run_seed, 0, k)) {
                classified = true;
                hard += u64::from(stratum.is_hard());
            }
        }
        classified.then_some(hard)
    }

    /// Adds the environment's plugin to `app`, what the config sets in place of the spec's own
    /// (its step limit and solver iterations) to the spec the plugin inserted, the config's
    /// ground contact frequency, and the strata of its scenarios where it has them
    /// ([`ScenarioStrata`]).
    pub fn install(&self, app: &mut App) {
        (self.install)(app);
        let o = self.overrides;
        if let Some(mut spec) = app.world_mut().get_resource_mut::<EnvSpec>() {
            spec.max_episode_steps = o.max_episode_steps.unwrap_or(spec.max_episode_steps);
            spec.solver_iterations = o.solver_iterations.unwrap_or(spec.solver_iterations);
        }
        if let Some(frequency) = o.ground_contact_frequency {
            app.insert_resource(GroundContactFrequency(frequency));
        }
        if let Some(strata) = &self.strata {
            let strata = strata.clone();
            app.insert_resource(ScenarioStrata(Arc::new(move |seed| strata(seed))));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::cartpole::{CartPole, initial_state};
    use crate::envs::locomotion::env::Locomotion;
    use crate::envs::locomotion::robot::builtin_robot;
    use crate::envs::locomotion::scenario_config::ScenarioConfig;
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
        let hopper = EnvFactory::with_scenarios(move |scenario: &ScenarioConfig| {
            Locomotion::with_scenario(robot.clone(), scenario.clone())
        });
        assert!(hopper.describe_scenario(7).unwrap()["terrain"].is_null());
        let mut scenario = ScenarioConfig::default();
        scenario.terrain.enabled = true;
        let config = Config {
            scenario: ScenarioSection::of(&scenario),
            ..Config::default()
        };
        let on = hopper
            .configured(&config)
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

    /// A plain environment takes a section of families that are off (a config written out in
    /// full) and refuses one with a family on, naming it; a configured one writes its section
    /// back with every default.
    #[test]
    fn sections_by_environment() {
        let cartpole = EnvFactory::environment(CartPole::default());
        let mut config = Config {
            scenario: ScenarioSection::of(&ScenarioConfig::default()),
            ..Config::default()
        };
        let (_, section, words) = cartpole.configure(&config).unwrap();
        assert_eq!(section, config.scenario);
        assert_eq!(words, OWN_RESET);
        config.scenario = toml::from_str("[terrain]\nenabled = true\n").unwrap();
        let message = cartpole.configure(&config).err().unwrap().to_string();
        assert!(
            message.contains("terrain on") && message.contains("cartpole"),
            "{message}"
        );

        let robot = builtin_robot("hopper").unwrap();
        let hopper = EnvFactory::with_scenarios(move |scenario: &ScenarioConfig| {
            Locomotion::with_scenario(robot.clone(), scenario.clone())
        });
        let (_, section, words) = hopper.configure(&config).unwrap();
        let mut expected = ScenarioConfig::default();
        expected.terrain.enabled = true;
        assert_eq!(
            section,
            ScenarioSection::of(&expected),
            "every default written out"
        );
        assert!(words.starts_with("terrain ("), "{words}");
        config.scenario = toml::from_str("[terrain]\nhard_shar = 0.5\n").unwrap();
        let message = hopper.configure(&config).err().unwrap().to_string();
        assert!(
            message.contains("scenario.terrain") && message.contains("hard_shar"),
            "{message}"
        );
    }
}
