//! The public environment contract.
//!
//! An environment is a Bevy [`Plugin`](bevy::app::Plugin) that
//! 1. inserts its [`EnvSpec`] resource in `build`;
//! 2. spawns the bodies of every [`EnvInstance`] in `Startup` (instances are spawned by the
//!    pipeline in `PreStartup`) into the instance's physics world
//!    ([`InstanceWorld`](crate::physics::InstanceWorld): give each body
//!    `RapierContextEntityLink(world)`), and keeps whatever handles it needs on the instance
//!    entity;
//! 3. adds one system to each of [`Stage::Actuate`](crate::plugin::Stage::Actuate) (turn
//!    [`Action`] into forces), [`Stage::Observe`](crate::plugin::Stage::Observe) (write
//!    [`Observation`] and [`StepOutcome`]) and [`Stage::Reset`](crate::plugin::Stage::Reset)
//!    (consume a [`ResetRequest`], set up the seeded scenario and write its first
//!    [`Observation`]).
//!
//! The pipeline touches only these shared components, never an environment's bodies. An
//! instance whose [`ResetRequest`] is pending is not running: Act, Observe and the learner skip
//! it until the Reset stage has set it up. The step limit (truncation) is enforced by the
//! pipeline from [`EnvSpec::max_episode_steps`]; environments report only `terminated`.
//!
//! CartPole and the locomotion robots are written against exactly this contract, and
//! `examples/pendulum.rs` shows an environment defined outside the crate.

pub mod articulation;
pub mod cartpole;
pub mod locomotion;
pub mod pristine;
pub mod robot;

use bevy::prelude::*;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

use crate::error::{Error, Result};

/// Static description of an environment. Inserted as a resource by the environment's plugin.
#[derive(Resource, Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvSpec {
    /// Name used in configs and reports.
    pub name: String,
    /// Length of [`Observation`].
    pub observation_dim: usize,
    /// Length of [`Action`]; every component lies in [-1, 1].
    pub action_dim: usize,
    /// Control period in seconds: one `app.update()` advances every instance by this much.
    pub control_dt: f32,
    /// Physics substeps per control step (rapier steps of `control_dt / substeps`).
    pub substeps: usize,
    /// Episodes are truncated (not failed) after this many control steps.
    pub max_episode_steps: u32,
    /// Gravity in m/s^2, world frame (z up for the built-in environments).
    pub gravity: [f32; 3],
    /// Rapier solver iterations per substep.
    pub solver_iterations: usize,
}

/// Marks an environment instance entity. `index` is stable for the whole run, `0..n_envs`.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct EnvInstance {
    /// Position of the instance in every batch, `0..n_envs`.
    pub index: usize,
}

/// The observation of an instance, written by the environment in Observe and Reset.
/// Shape `[EnvSpec::observation_dim]`.
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct Observation(pub Vec<f32>);

/// The action to apply this control step, written by Act, each component in [-1, 1].
/// Shape `[EnvSpec::action_dim]`. Instances that are not running get zeros.
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct Action(pub Vec<f32>);

/// What the last control step produced, written by the environment in Observe.
#[derive(Component, Debug, Clone, Copy, Default, PartialEq)]
pub struct StepOutcome {
    /// Reward for the step just taken.
    pub reward: f32,
    /// The episode failed: a terminal state was reached. Never set for the step limit.
    pub terminated: bool,
    /// The physics produced a NaN or infinity. The episode is ended and its last transition
    /// is dropped, never passed on to a learner.
    pub non_finite: bool,
}

/// A pending reset. The pipeline sets the scenario seed; the environment's Reset system takes
/// it (leaving `None`) and sets the instance up from [`scenario_rng`]`(seed)`.
#[derive(Component, Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ResetRequest(pub Option<u64>);

impl ResetRequest {
    /// Whether the instance is waiting for the Reset stage (and therefore not running).
    pub fn is_pending(&self) -> bool {
        self.0.is_some()
    }
}

/// Forward progress of an instance along the task direction (metres), for locomotion
/// environments. Optional: environments that have no notion of distance leave it out.
#[derive(Component, Debug, Clone, Copy, Default, PartialEq)]
pub struct ForwardDistance(pub f32);

/// Largest evaluation seed. Training scenario seeds have their top bit set, so seeds up to this
/// value are never seen in training.
pub const MAX_EVAL_SEED: u64 = (1 << 63) - 1;

/// The scenario seed of a training episode, from (run seed, instance index, episode counter).
///
/// The top bit is set so that training scenarios never coincide with evaluation seeds.
pub fn training_scenario_seed(run_seed: u64, instance: usize, episode: u64) -> u64 {
    let mut h = splitmix64(run_seed ^ 0x5ce7_a710_0000_0000);
    h = splitmix64(h ^ instance as u64);
    h = splitmix64(h ^ episode);
    h | (1 << 63)
}

/// The random generator that sets up a scenario. Every initial state is a function of its seed.
pub fn scenario_rng(seed: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(seed)
}

/// SplitMix64 finaliser: a bijective 64-bit mix, used to derive independent seeds.
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// How to add an environment's plugin to an App. Training, evaluation and replay each build
/// their own App, so the environment is passed around as this factory.
#[derive(Clone)]
pub struct EnvFactory {
    name: String,
    install: Arc<dyn Fn(&mut App) + Send + Sync>,
}

impl EnvFactory {
    /// A factory that adds clones of `plugin`.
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

/// The environments built into the crate, by config name.
pub fn builtin(name: &str) -> Result<EnvFactory> {
    match name {
        "cartpole" => Ok(EnvFactory::new(
            "cartpole",
            cartpole::CartPolePlugin::default(),
        )),
        "hopper" | "walker2d" | "halfcheetah" => Ok(EnvFactory::new(
            name,
            locomotion::LocomotionPlugin::new(robot::builtin_robot(name)?),
        )),
        _ => Err(Error::UnknownEnv {
            name: name.to_string(),
            known: BUILTIN_ENVS.join(", "),
        }),
    }
}

/// Names accepted by [`builtin`].
pub const BUILTIN_ENVS: &[&str] = &["cartpole", "hopper", "walker2d", "halfcheetah"];

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    #[test]
    fn training_seeds_never_collide_with_evaluation_seeds() {
        for episode in 0..1000 {
            let seed = training_scenario_seed(1, 3, episode);
            assert!(seed > MAX_EVAL_SEED);
        }
    }

    #[test]
    fn scenario_seeds_separate_instances_and_episodes() {
        let a = training_scenario_seed(1, 0, 0);
        assert_ne!(a, training_scenario_seed(1, 1, 0));
        assert_ne!(a, training_scenario_seed(1, 0, 1));
        assert_ne!(a, training_scenario_seed(2, 0, 0));
        assert_eq!(a, training_scenario_seed(1, 0, 0));
    }

    #[test]
    fn scenario_rng_is_a_function_of_the_seed() {
        let x: f32 = scenario_rng(42).random();
        let y: f32 = scenario_rng(42).random();
        let z: f32 = scenario_rng(43).random();
        assert_eq!(x, y);
        assert_ne!(x, z);
    }
}
