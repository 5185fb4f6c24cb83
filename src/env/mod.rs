//! The public environment contract.
//!
//! An environment implements [`Environment`]: its [`EnvSpec`], spawning one instance's bodies
//! through an [`InstanceBuilder`], and actuating, observing and resetting an instance through a
//! [`PhysicsView`] of its own world, from a seeded [`Scenario`](crate::seed::Scenario).
//! [`EnvironmentPlugin`](crate::envs::plugin::EnvironmentPlugin) runs any such type, and
//! [`EnvFactory::environment`](crate::envs::factory::EnvFactory::environment) hands it to every
//! driver. CartPole, the locomotion robots and `examples/pendulum.rs` are written this way.
//!
//! The advanced path is the raw ECS contract the trait is built on, for an environment that
//! needs systems of its own. Such an environment is a Bevy [`Plugin`](bevy::app::Plugin) that
//! 1. inserts its [`EnvSpec`] resource in `build`;
//! 2. spawns the bodies of every [`EnvInstance`] in `Startup` (instances are spawned by the
//!    pipeline in `PreStartup`) into the instance's physics world ([`InstanceWorld`]: give each
//!    body `RapierContextEntityLink(world)`), and keeps whatever handles it needs on the
//!    instance entity;
//! 3. adds one system to each of [`Stage::Actuate`](crate::schedule::Stage::Actuate) (turn
//!    [`Action`] into forces), [`Stage::Observe`](crate::schedule::Stage::Observe) (write
//!    [`Observation`] and [`StepOutcome`]) and [`Stage::Reset`](crate::schedule::Stage::Reset)
//!    (consume a [`ResetRequest`], set up the seeded scenario and write its first
//!    [`Observation`]).
//!
//! Either way the pipeline touches only these shared components, never an environment's
//! bodies. An instance whose [`ResetRequest`] is pending is not running: Act, Observe and the
//! learner skip it until the Reset stage has set it up. The step limit (truncation) is enforced
//! by the pipeline from [`EnvSpec::max_episode_steps`]; environments report only `terminated`.

pub mod articulation;
pub mod environment;
pub mod pristine;
pub mod spec;
pub mod view;

pub use environment::{Environment, Outcome, Readouts, ScenarioFamilies, Stratum};
pub use spec::*;
pub use view::{BodyContacts, BodyState, InstanceBuilder, PhysicsView};
