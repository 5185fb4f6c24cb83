//! One function per subcommand, in a file per group: each resolves its inputs, refusing bad ones
//! before any work, runs the job through the drivers and prints its result. What they share is
//! in `shared.rs`.

mod coach;
mod experiments;
mod runs;
mod shared;

pub(crate) use coach::{run_coach_eval, run_coach_train, run_predictability};
pub(crate) use experiments::{run_curves, run_experiment, run_job, run_report, run_slurm};
pub(crate) use runs::{
    run_bench, run_config, run_eval, run_export, run_import, run_open_loop, run_replay,
    run_scenarios, run_train,
};
pub(crate) use shared::stoppable_evaluation;
