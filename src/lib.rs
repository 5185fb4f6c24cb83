//! # coachnet
//!
//! CoachNet adversarial sampling for reinforcement learning, as a headless Bevy ECS pipeline.
//!
//! One `app.update()` is one control step of `n_envs` environment instances, run through ordered
//! stages ([`plugin::Stage`]): the policy acts on all observations as one batch, the environment
//! applies forces, bevy_rapier steps the physics with a fixed timestep, the environment observes,
//! a failure predictor scores episode prefixes, the acceptance rule judges them, transitions are
//! recorded (rejected prefixes never reach the learner), ended episodes are reset from seeded
//! scenarios, and PPO (written with burn) learns.
//!
//! Environments are Bevy plugins written against the public contract in [`env`]; the built-in
//! CartPole uses nothing else, and `examples/pendulum.rs` defines one outside the crate.
//!
//! The usual entry points are [`train::train`] and [`eval::evaluate_checkpoint`], driven by a
//! [`config::Config`].
#![warn(missing_docs)]

pub mod agent;
pub mod app;
pub mod bench;
pub mod checkpoint;
pub mod coach;
pub mod config;
pub mod env;
pub mod error;
pub mod eval;
pub mod experiment;
pub mod normalize;
pub mod physics;
pub mod pipeline;
pub mod plugin;
pub mod policy;
pub mod ppo;
pub mod replay;
pub mod report;
pub mod rollout;
pub mod sampler;
pub mod systems;
pub mod telemetry;
pub mod train;

/// The types most users need.
pub mod prelude {
    pub use crate::agent::{AgentMode, AgentPlugin, AgentState};
    pub use crate::app::build_app;
    pub use crate::config::Config;
    pub use crate::env::{
        Action, EnvFactory, EnvInstance, EnvSpec, ForwardDistance, Observation, ResetRequest,
        StepOutcome, scenario_rng,
    };
    pub use crate::error::{Error, Result};
    pub use crate::eval::{EvalReport, evaluate_checkpoint};
    pub use crate::plugin::{CoachNetPlugin, Stage, Telemetry};
    pub use crate::train::{Summary, TrainOptions, train};
}
