//! The training driver: runs the App until the step budget is spent, writing the run directory.
//!
//! ```text
//! <run>/config.toml          the resolved config, every default written out
//! <run>/metrics.jsonl        one line per PPO update
//! <run>/episodes.jsonl       one line per finished training episode, with its verdict
//! <run>/checkpoints/<step>/  periodic and final checkpoints
//! <run>/summary.json         totals, wall time and the held-out evaluation
//! <run>/resume/              the latest resume point, until the run has finished
//! ```

pub mod checkpoints;
pub mod episode_log;
pub mod mean_labels;
pub mod metrics;
pub mod resume;
pub mod run;
pub mod summary;

pub use run::{
    CoachSetup, RunOutcome, RunSetup, TrainOptions, check_strata, finished_run, run, train,
};
pub use summary::{CheckpointEvaluation, Summary, WALL_CLOCK_KEYS, read_evaluations};
