//! The paper's experiment as a plan of jobs: per training seed, stage 1 (PPO until the return
//! threshold, collecting CoachNet's data, then training both predictors) with CoachNet's
//! quality on held-out seeds (Table 1); then from the same stage-1 checkpoint each stage-2 arm
//! with an equal step budget (`experiment.arms`: VMC, ADV and the controls), every checkpoint
//! evaluated on held-out seeds; then the report.
//!
//! [`plan`] lays the jobs out, [`jobs`] runs one, [`local`] runs a plan on this machine (in this
//! process, or `N` processes at a time), and [`slurm`] writes it as Slurm job arrays. A job that
//! has finished is never run again, so the same command continues a killed experiment.

pub mod jobs;
pub mod local;
pub mod plan;
pub mod slurm;

use std::path::Path;

use crate::config::{Arm, Config};
use crate::env::EnvSpec;
use crate::envs::factory::EnvFactory;
use crate::error::{Error, Result};
use crate::train::TrainOptions;

pub use jobs::{JobContext, JobOutcome, report_finished, run_job};
pub use local::{Processes, run_in_process, run_in_processes};
pub use plan::{Opening, Plan, load_experiment, open_experiment};

/// The spec of an environment (built in a throw-away App).
pub fn env_spec(env: &EnvFactory) -> Result<EnvSpec> {
    let mut app = bevy::app::App::new();
    env.install(&mut app);
    app.world()
        .get_resource::<EnvSpec>()
        .cloned()
        .ok_or_else(|| {
            Error::InvalidConfig(format!("environment `{}` inserts no EnvSpec", env.name()))
        })
}

/// Seeds of the coach evaluation: held out from training and from the per-checkpoint
/// evaluation (which uses `eval.seed_start ..`).
pub fn coach_eval_seeds(config: &Config) -> Vec<u64> {
    let start = config.eval.seed_start + 500_000;
    (start..start + config.experiment.coach_eval_episodes as u64).collect()
}

/// The entity-path prefix of one run of an experiment in its Rerun recording.
pub fn telemetry_root(seed: u64, stage: &str) -> String {
    format!("seed-{seed}/{stage}/")
}

/// Every run's entity-path prefix in an experiment over `seeds` and `arms`, in the order they
/// run.
pub fn telemetry_roots(seeds: &[u64], arms: &[Arm]) -> Vec<String> {
    seeds
        .iter()
        .flat_map(|&seed| {
            std::iter::once(telemetry_root(seed, "stage1"))
                .chain(arms.iter().map(move |arm| telemetry_root(seed, arm.name())))
        })
        .collect()
}

/// Runs (or continues) the whole experiment into `out` in this process, and writes the report.
/// `out` must be new, empty, or hold the same experiment.
pub fn run_experiment(
    config: &Config,
    env: &EnvFactory,
    seeds: &[u64],
    out: &Path,
    options: &TrainOptions,
    telemetry: Option<&rerun::RecordingStream>,
) -> Result<Plan> {
    let (plan, _) = open_experiment(out, config, seeds)?;
    let ctx = JobContext {
        out,
        config,
        env,
        options: options.clone(),
        telemetry,
    };
    run_in_process(&ctx, &plan)?;
    Ok(plan)
}
