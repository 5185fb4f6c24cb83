//! The environments a binary knows by name: the built-in ones, and any a user's own binary
//! registers beside them.

use crate::config::ContactFlags::CurrentStep;
use crate::config::FrictionCombine::Max;
use crate::config::{Config, MjcfOptions};
use crate::envs::cartpole::CartPole;
use crate::envs::factory::EnvFactory;
use crate::envs::locomotion::env::Locomotion;
use crate::envs::locomotion::robot::builtin_robot;
use crate::envs::locomotion::robot_file::{builtin_ant, load_robot};
use crate::envs::locomotion::scenario_config::ScenarioConfig;
use crate::error::{Error, Result};

/// Names of the environments built into the crate.
pub const BUILTIN_ENVS: &[&str] = &["cartpole", "hopper", "walker2d", "halfcheetah", "ant"];

/// The environment built into the crate under `name`.
pub fn builtin(name: &str) -> Result<EnvFactory> {
    match name {
        "cartpole" => Ok(EnvFactory::environment(CartPole::default())),
        "hopper" | "walker2d" | "halfcheetah" | "ant" => {
            let robot = match name {
                "ant" => builtin_ant()?,
                _ => builtin_robot(name)?,
            };
            let default = Locomotion::with_scenario(robot.clone(), ScenarioConfig::default());
            Ok(EnvFactory::with_config(
                default,
                move |config: &Config, scenario: &ScenarioConfig| {
                    let robot = match &config.env.robot {
                        Some(path) => load_robot(path, &robot, config.env.mjcf_options())?,
                        None if config.env.mjcf_options() != MjcfOptions::default() => {
                            return Err(Error::InvalidConfig(
                                "env.mjcf_reading and env.mjcf_soft_constraints say how an MJCF \
                                 robot file is read: set env.robot to the file, or leave them out"
                                    .into(),
                            ));
                        }
                        None => robot.clone(),
                    };
                    Ok(Locomotion::with_scenario(robot, scenario.clone())
                        .with_contact_flags(config.env.contact_flags.unwrap_or(CurrentStep))
                        .with_friction_combine(config.env.friction_combine.unwrap_or(Max))
                        .with_link_damping(config.env.link_damping.unwrap_or(0.0)))
                },
            )
            .reading_env_keys(&[
                "robot",
                "contact_flags",
                "friction_combine",
                "mjcf_soft_constraints",
                "mjcf_reading",
                "link_damping",
            ]))
        }
        _ => Err(Error::UnknownEnv {
            name: name.to_string(),
            known: BUILTIN_ENVS.join(", "),
        }),
    }
}

/// Environments by config name (`env.name`): configs, checkpoints and every subcommand find
/// their environment here.
#[derive(Clone, Default)]
pub struct EnvRegistry {
    envs: Vec<EnvFactory>,
}

impl EnvRegistry {
    /// No environment at all.
    pub fn empty() -> Self {
        EnvRegistry::default()
    }

    /// The environments built into the crate.
    pub fn builtin() -> Self {
        let envs = BUILTIN_ENVS
            .iter()
            .map(|name| builtin(name).expect("every built-in environment builds"))
            .collect();
        EnvRegistry { envs }
    }

    /// Adds `env`, replacing one of the same name.
    pub fn with(mut self, env: EnvFactory) -> Self {
        self.envs.retain(|e| e.name() != env.name());
        self.envs.push(env);
        self
    }

    /// The environment called `name`, or an error that lists the registered ones.
    pub fn get(&self, name: &str) -> Result<EnvFactory> {
        self.envs
            .iter()
            .find(|e| e.name() == name)
            .cloned()
            .ok_or_else(|| Error::UnknownEnv {
                name: name.to_string(),
                known: if self.envs.is_empty() {
                    "none".into()
                } else {
                    self.names().join(", ")
                },
            })
    }

    /// The environment of a run's config: `env.name`, with the config's scenario families.
    pub fn for_config(&self, config: &Config) -> Result<EnvFactory> {
        self.get(&config.env.name)?.configured(config)
    }

    /// `config` with its `[scenario]` section as its environment reads it, every default
    /// written out (as a run directory's `config.toml` keeps it), and its environment: what a
    /// command that starts a run resolves first.
    pub fn resolve(&self, mut config: Config) -> Result<(Config, EnvFactory)> {
        let (env, section, _) = self.get(&config.env.name)?.configure(&config)?;
        config.scenario = section;
        Ok((config, env))
    }

    /// Registered names, in registration order.
    pub fn names(&self) -> Vec<&str> {
        self.envs.iter().map(EnvFactory::name).collect()
    }
}
