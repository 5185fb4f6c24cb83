//! The `coachnet` command line, for the built-in environments or for a binary of your own.
//!
//! A binary of your own registers its environments beside (or instead of) the built-in ones
//! and gets every subcommand for them:
//!
//! ```no_run
//! use coachnet::prelude::*;
//!
//! fn main() -> anyhow::Result<()> {
//!     // `.with(EnvFactory::environment(MyEnv))` for each environment of yours.
//!     coachnet::cli::main(EnvRegistry::builtin())
//! }
//! ```
//!
//! This is the binary side of the crate, so its errors are `anyhow`'s, with context.

mod args;
mod commands;

use anyhow::Result;
use clap::Parser;

use crate::cli::args::{Cli, Command, ExperimentArgs};
use crate::cli::commands::{
    run_bench, run_coach_eval, run_coach_train, run_config, run_curves, run_eval, run_experiment,
    run_export, run_import, run_job, run_open_loop, run_predictability, run_replay, run_report,
    run_scenarios, run_slurm, run_train, stoppable_evaluation,
};
use crate::config::DEFAULT_EXPERIMENT;
use crate::registry::EnvRegistry;

/// The training seeds of the main job (the run with no subcommand).
const MAIN_JOB_SEEDS: &str = "1,2";

/// Parses the process's arguments and runs the subcommand on `registry`'s environments.
pub fn main(registry: EnvRegistry) -> Result<()> {
    run(Cli::parse(), &registry)
}

/// Runs the command line `args` (the program name first) on `registry`'s environments.
pub fn run_args<I, T>(args: I, registry: &EnvRegistry) -> Result<()>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    run(Cli::try_parse_from(args)?, registry)
}

fn run(cli: Cli, registry: &EnvRegistry) -> Result<()> {
    match cli.command {
        None => run_experiment(
            registry,
            ExperimentArgs {
                config: DEFAULT_EXPERIMENT.into(),
                seeds: MAIN_JOB_SEEDS.into(),
                out: None,
                overrides: Vec::new(),
                quiet: false,
                rerun: "off".into(),
                plan: false,
                // A job per seed side by side, as far as there are cores, with the cores split
                // between them: the figures are the same as in one process.
                jobs: std::thread::available_parallelism()
                    .map_or(1, |n| n.get())
                    .min(MAIN_JOB_SEEDS.split(',').count()),
                json: false,
                stage1_from: None,
            },
        ),
        Some(Command::Train(args)) => run_train(registry, args),
        Some(Command::Eval(args)) => stoppable_evaluation(|| run_eval(registry, args)),
        Some(Command::Config(args)) => run_config(registry, args),
        Some(Command::Bench(args)) => run_bench(registry, args),
        Some(Command::Experiment(args)) => run_experiment(registry, args),
        Some(Command::Job(args)) => run_job(registry, args),
        Some(Command::Report(args)) => run_report(registry, args),
        Some(Command::Curves(args)) => run_curves(args),
        Some(Command::Slurm(args)) => run_slurm(args),
        Some(Command::CoachEval(args)) => stoppable_evaluation(|| run_coach_eval(registry, args)),
        Some(Command::CoachTrain(args)) => run_coach_train(args),
        Some(Command::Import(args)) => run_import(registry, args),
        Some(Command::Export(args)) => run_export(registry, args),
        Some(Command::Replay(args)) => stoppable_evaluation(|| run_replay(registry, args)),
        Some(Command::OpenLoop(args)) => run_open_loop(registry, args),
        Some(Command::Predictability(args)) => {
            stoppable_evaluation(|| run_predictability(registry, args))
        }
        Some(Command::Scenarios(args)) => run_scenarios(registry, args),
    }
}
