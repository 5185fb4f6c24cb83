//! # coachnet
//!
//! CoachNet adversarial sampling for reinforcement learning, as a headless Bevy ECS pipeline.
//!
//! One `app.update()` is one control step of `n_envs` environment instances, run through ordered
//! stages ([`schedule::Stage`]): the policy acts on all observations as one batch, the environment
//! applies forces, bevy_rapier steps the physics with a fixed timestep, the environment observes,
//! a failure predictor scores episode prefixes, the acceptance rule judges them, transitions are
//! recorded (rejected prefixes never reach the learner), ended episodes are reset from seeded
//! scenarios, and PPO (written with burn) learns.
//!
//! An environment implements [`env::Environment`] (its spec, and spawning, actuating,
//! observing and resetting one instance through a view of its own physics world); the
//! built-in CartPole and locomotion robots use nothing else, and `examples/pendulum.rs` defines
//! one outside the crate. [`cli`] gives a binary of your own every subcommand for its
//! environments.
//!
//! The usual entry points are [`train::train`] and [`eval::evaluate_checkpoint`], driven by a
//! [`config::Config`]. `src/` is in layers that import only downward: foundation, maths,
//! the ECS contract, feature plugins, drivers, and the command line (see the module list).
//!
//! CartPole from its preset for 4,096 environment steps (8 instances × 256 steps per rollout),
//! into a run directory of its own:
//!
//! ```
//! use coachnet::prelude::*;
//!
//! let overrides = ["total_steps=4096".to_string(), "eval.episodes=2".to_string()];
//! let config = Config::resolve("cartpole", &overrides)?;
//! let env = EnvRegistry::builtin().for_config(&config)?;
//! let scratch = tempfile::tempdir()?;
//! let run = scratch.path().join("cartpole");
//! let summary = train(&config, &env, &run, &TrainOptions { progress: false })?;
//! assert_eq!(summary.env_steps_total, 4096);
//! assert!(summary.updates >= 1, "PPO learned from its rollouts");
//! assert!(run.join("metrics.jsonl").is_file() && run.join("summary.json").is_file());
//! # Ok::<(), anyhow::Error>(())
//! ```
#![warn(missing_docs)]

// Foundation: errors, seeds, and the config as pure data.
pub mod config;
pub mod cpu_time;
pub mod error;
pub mod interrupt;
pub mod seed;

// Maths, with no Bevy: the PPO learner, CoachNet's predictors and data, the acceptance rules,
// and the statistics of a comparison.
pub mod coach;
pub mod level_replay;
pub mod rl;
pub mod sampler;
pub mod stats;

// The ECS contract, types and sets only: stages, environment components, episodes, and the
// parts of a resume point that each plugin registers.
pub mod env;
pub mod episode;
pub mod resume_part;
pub mod schedule;

// Feature plugins: each a folder with its types, its systems and a plugin that only wires.
pub mod agent;
pub mod coach_ecs;
pub mod envs;
pub mod physics;
pub mod pipeline;
pub mod telemetry;

// Drivers: building Apps, the environment registry, run directories and every job.
pub mod app;
pub mod app_point;
pub mod bench;
pub mod checkpoint;
pub mod coach_eval;
pub mod coach_retrain;
pub mod eval;
pub mod eval_resume;
pub mod experiment;
pub mod open_loop;
pub mod policy_import;
pub mod predictability;
pub mod registry;
pub mod replay;
pub mod report;
pub mod run_dir;
pub mod train;

// The command line, for the `coachnet` binary and for binaries of your own.
pub mod cli;

/// The README's code, compiled as doctests so that the front door never shows code that does
/// not build.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;

/// Everything an environment and a training script need, in one import: Bevy's and
/// bevy_rapier's preludes, and coachnet's own types (which take precedence where names meet,
/// so `Result` is coachnet's).
pub mod prelude {
    pub use bevy::prelude::*;
    pub use bevy_rapier3d::prelude::*;
    // Both preludes name a `Real`; an environment means rapier's scalar.
    pub use bevy_rapier3d::prelude::Real;

    pub use crate::agent::state::{AgentMode, AgentState};
    pub use crate::app::build_app;
    pub use crate::config::Config;
    pub use crate::env::articulation::JointState;
    pub use crate::env::{
        Action, BodyContacts, BodyShape, BodyState, EnvInstance, EnvSpec, Environment,
        ForwardDistance, InstanceBuilder, Observation, Outcome, PhysicsView, Readouts,
        ResetRequest, StepOutcome, Visual,
    };
    pub use crate::envs::factory::EnvFactory;
    pub use crate::error::{Error, Result};
    pub use crate::eval::{EvalReport, evaluate_checkpoint};
    pub use crate::pipeline::plugin::CoachNetPlugin;
    pub use crate::registry::EnvRegistry;
    pub use crate::schedule::{Stage, Telemetry};
    pub use crate::seed::{Scenario, scenario_rng};
    pub use crate::train::{Summary, TrainOptions, train};
}
