//! The paper's experiment as a plan of jobs: per training seed, stage 1 (PPO until the return
//! threshold, collecting CoachNet's data, then training both predictors) with CoachNet's
//! quality on held-out seeds (Table 1); then from the same stage-1 checkpoint each stage-2 arm
//! with an equal step budget (`experiment.arms`: VMC, ADV and the controls), every checkpoint
//! evaluated on held-out seeds; then the report.
//!
//! [`plan`] lays the jobs out, [`jobs`] runs one, [`adopt`] takes finished stage-1 runs from
//! another experiment, [`local`] runs a plan on this machine (in this
//! process, or `N` processes at a time), [`slurm`] writes it as Slurm job arrays, and [`shared`]
//! holds what every job reads alike. A job that
//! has finished is never run again, so the same command continues a killed experiment.

pub mod adopt;
pub mod jobs;
pub mod local;
pub mod plan;
pub mod shared;
pub mod slurm;

pub use adopt::adopt_stage1;
pub use jobs::{JobContext, JobOutcome, report_finished, run_job};
pub use local::{Processes, run_experiment, run_in_process, run_in_processes};
pub use plan::{Opening, Plan, load_experiment, open_experiment};
pub use shared::{coach_eval_seeds, env_spec, telemetry_root, telemetry_roots};
