//! What a training run leaves to be read: `summary.json` and the lines of
//! `evaluations.jsonl`.

use serde::{Deserialize, Serialize};
use std::path::Path;

use crate::env::Stratum;
use crate::error::Result;
use crate::eval::EvalReport;
use crate::pipeline::clock::{StageSeconds, TimeBreakdown};
use crate::run_dir::read_jsonl;

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Environment name.
    pub env: String,
    /// Acceptance rule (`vmc`).
    pub sampler: String,
    /// Master seed.
    pub seed: u64,
    /// Every environment step taken, rejected prefixes included.
    pub env_steps_total: u64,
    /// Steps of accepted episodes (the ones the learner saw).
    pub env_steps_accepted: u64,
    /// Episodes finished during training.
    pub episodes: u64,
    /// Episodes rejected after their prefix.
    pub episodes_rejected: u64,
    /// Verdicts given by the Judge stage.
    pub verdicts: u64,
    /// Steps simulated beyond `env_steps_total`: those past the prefix of the episodes that
    /// the oracle ran to their outcome and then rejected (0, and left out, for every other
    /// rule). What the oracle's knowledge cost in simulation.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub env_steps_unbudgeted: u64,
    /// Steps simulated beyond `env_steps_total` by the mean-action rollouts that labelled
    /// CoachNet's records (`coach.label_action = "mean"`; 0, and left out, otherwise): what the
    /// test's label cost in simulation. No learner sees them.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub coach_label_steps: u64,
    /// PPO updates.
    pub updates: u64,
    /// Wall-clock seconds of the training loop (periodic checkpoint writing and evaluation
    /// excluded).
    pub wall_seconds: f64,
    /// CPU seconds of the process (user and system, every thread) over the same intervals as
    /// `wall_seconds`: what the run cost, without the waits for a core that a shared machine
    /// adds to the wall time. Counts the whole process, so it is a run's own only where the
    /// process runs one run at a time (as `coachnet job` and `--jobs N` do). `null` where the
    /// platform does not report it, or in summaries written before it was kept.
    #[serde(default)]
    pub cpu_seconds: Option<f64>,
    /// `env_steps_total / wall_seconds`, end to end (stepping, inference, updates).
    pub env_steps_per_second: f64,
    /// Wall-clock seconds spent writing and evaluating periodic checkpoints during the run.
    pub evaluation_seconds: f64,
    /// Of `wall_seconds`: CoachNet scoring prefixes.
    pub coach_score_seconds: f64,
    /// Of `wall_seconds`: CoachNet fine-tuning.
    pub coach_finetune_seconds: f64,
    /// Of `wall_seconds`: each stage of the control step.
    #[serde(default)]
    pub stage_seconds: StageSeconds,
    /// Of `wall_seconds`: simulation, inference, learner updates and bookkeeping.
    #[serde(default)]
    pub time_breakdown: TimeBreakdown,
    /// The agent's age at the end, in environment steps over all stages.
    pub age: u64,
    /// Step at which CoachNet's data collection started (stage 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collection_started_at: Option<u64>,
    /// The final checkpoint, relative to the run directory.
    pub checkpoint: String,
    /// Held-out evaluation of the final checkpoint.
    pub eval: EvalReport,
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

/// Keys of `metrics.jsonl` and `summary.json` that depend on the wall clock; everything else is
/// a function of the config and seed.
pub const WALL_CLOCK_KEYS: &[&str] = &[
    "charts/sps",
    "time/update_seconds",
    "time/elapsed_seconds",
    "wall_seconds",
    "cpu_seconds",
    "env_steps_per_second",
    "evaluation_seconds",
    "coach_score_seconds",
    "coach_finetune_seconds",
    "stage_seconds",
    "time_breakdown",
];

/// One line of `evaluations.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointEvaluation {
    /// Environment steps of this run at the checkpoint.
    pub env_steps: u64,
    /// Accepted steps of this run at the checkpoint.
    pub env_steps_accepted: u64,
    /// The agent's age over all stages.
    pub age: u64,
    /// The held-out evaluation.
    pub eval: EvalReport,
    /// Each held-out episode, in seed order: what the report's intervals resample.
    #[serde(default)]
    pub episodes: Vec<HeldOutEpisode>,
}

/// One held-out episode of a checkpoint's evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HeldOutEpisode {
    /// Its scenario seed.
    pub seed: u64,
    /// Terminated before the step limit.
    pub failed: bool,
    /// Its scenario's stratum, where the environment's scenarios have strata.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stratum: Option<Stratum>,
    /// Undiscounted return.
    pub episode_return: f64,
}

/// Reads `evaluations.jsonl` (empty if absent).
pub fn read_evaluations(path: &Path) -> Result<Vec<CheckpointEvaluation>> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    read_jsonl(path)
}
