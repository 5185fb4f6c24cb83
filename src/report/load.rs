//! The report's first phase: the finished runs of every seed and arm, read from their run
//! directories (evaluations, metrics and summaries).

use serde_json::Value;
use std::path::PathBuf;

use crate::coach::metrics::StageOneTable;
use crate::config::Arm;
use crate::error::Result;
use crate::report::diagnostics::{
    StratumFailures, TrainingDiagnostics, stratum_failures, training_diagnostics,
};
use crate::report::plot::read_json;
use crate::run_dir::read_jsonl;
use crate::train::episode_log::{EpisodeRecord, read_episodes};
use crate::train::{CheckpointEvaluation, Summary, read_evaluations};

/// The finished runs of one training seed.
pub struct SeedRuns {
    /// The seed.
    pub seed: u64,
    /// The stage-2 run directory of each finished arm (VMC among them).
    pub arms: Vec<(Arm, PathBuf)>,
    /// CoachNet's quality after stage 1, pooled and per agent version.
    pub coach_eval: StageOneTable,
}

/// One arm's finished runs, seed by seed.
pub(super) struct ArmRuns {
    pub(super) arm: Arm,
    pub(super) seeds: Vec<u64>,
    pub(super) evals: Vec<Vec<CheckpointEvaluation>>,
    pub(super) metrics: Vec<Vec<Value>>,
    pub(super) summaries: Vec<Summary>,
    /// Each run's `episodes.jsonl` (empty for runs written before it was kept).
    pub(super) episodes: Vec<Vec<EpisodeRecord>>,
}

impl ArmRuns {
    pub(super) fn load(arm: Arm, runs: &[SeedRuns]) -> Result<ArmRuns> {
        let mut loaded = ArmRuns {
            arm,
            seeds: Vec::new(),
            evals: Vec::new(),
            metrics: Vec::new(),
            summaries: Vec::new(),
            episodes: Vec::new(),
        };
        for r in runs {
            let Some((_, dir)) = r.arms.iter().find(|(a, _)| *a == arm) else {
                continue;
            };
            loaded.seeds.push(r.seed);
            loaded
                .evals
                .push(read_evaluations(&dir.join("evaluations.jsonl"))?);
            loaded.metrics.push(read_jsonl(&dir.join("metrics.jsonl"))?);
            loaded.summaries.push(read_json(&dir.join("summary.json"))?);
            loaded.episodes.push(read_episodes(dir)?);
        }
        Ok(loaded)
    }

    /// Each of `seeds`' evaluations at `env_steps`; `None` if one is missing.
    pub(super) fn at(&self, seeds: &[u64], env_steps: u64) -> Option<Vec<&CheckpointEvaluation>> {
        seeds
            .iter()
            .map(|s| {
                let k = self.seeds.iter().position(|x| x == s)?;
                self.evals[k].iter().find(|e| e.env_steps == env_steps)
            })
            .collect()
    }

    /// For each of `seeds`, its evaluations at each of `checkpoints`; `None` if one is missing.
    pub(super) fn window(
        &self,
        seeds: &[u64],
        checkpoints: &[u64],
    ) -> Option<Vec<Vec<&CheckpointEvaluation>>> {
        seeds
            .iter()
            .map(|&seed| {
                checkpoints
                    .iter()
                    .map(|&s| Some(self.at(&[seed], s)?[0]))
                    .collect()
            })
            .collect()
    }

    pub(super) fn wall_seconds(&self) -> f64 {
        self.summaries.iter().map(|s| s.wall_seconds).sum()
    }

    /// Prefixes judged and prefixes rejected over all seeds: how much the arm rejected, in
    /// episodes rather than in the steps their prefixes cost.
    pub(super) fn prefixes(&self) -> (u64, u64) {
        self.summaries.iter().fold((0, 0), |(judged, rejected), s| {
            (judged + s.verdicts, rejected + s.episodes_rejected)
        })
    }

    /// The accepted training episodes that finished, and how many of them failed, over all
    /// seeds: what PPO trained on. Read from `metrics.jsonl`, whose every line counts the
    /// episodes that finished since the line before, so the episodes after a run's last update
    /// are not in it.
    pub(super) fn training_episodes(&self) -> (u64, u64) {
        let count = |line: &Value, key: &str| line.get(key).and_then(Value::as_f64).unwrap_or(0.0);
        let (finished, failed) =
            self.metrics
                .iter()
                .flatten()
                .fold((0.0, 0.0), |(finished, failed), line| {
                    (
                        finished + count(line, "charts/episodes"),
                        failed + count(line, "charts/failures"),
                    )
                });
        (finished as u64, failed as u64)
    }

    /// What the arm's runs trained on, from their `episodes.jsonl`; `None` where a run has no
    /// episode log (written before it was kept).
    pub(super) fn training_diagnostics(&self) -> Option<TrainingDiagnostics> {
        if self.episodes.iter().any(Vec::is_empty) {
            return None;
        }
        let pooled: Vec<EpisodeRecord> = self.episodes.iter().flatten().cloned().collect();
        Some(training_diagnostics(&pooled))
    }

    /// Test failures by stratum at `env_steps`, pooled over the seeds; `None` where the
    /// scenarios have no strata or a seed has no evaluation there.
    pub(super) fn stratum_failures(&self, env_steps: u64) -> Option<StratumFailures> {
        let evals = self.at(&self.seeds, env_steps)?;
        stratum_failures(evals.iter().flat_map(|e| &e.episodes))
    }

    /// Steps the runs simulated, summed: the budget, and the steps past the prefix of the
    /// episodes the oracle ran to their outcome and rejected.
    pub(super) fn steps_simulated(&self) -> (u64, u64) {
        self.summaries.iter().fold((0, 0), |(budget, beyond), s| {
            (budget + s.env_steps_total, beyond + s.env_steps_unbudgeted)
        })
    }

    /// The runs' CPU seconds summed; `None` if one of them did not measure it.
    pub(super) fn cpu_seconds(&self) -> Option<f64> {
        self.summaries.iter().map(|s| s.cpu_seconds).sum()
    }
}

/// The checkpoint period of `env_steps` in a run of `budget` steps checkpointed every `every`:
/// its index, or `u64::MAX` for the final checkpoint (at or past the budget).
fn checkpoint_period(env_steps: u64, every: u64, budget: u64) -> u64 {
    if env_steps >= budget {
        u64::MAX
    } else {
        env_steps / every.max(1)
    }
}

/// Moves each evaluation of `evals` that is not at a step of `grid` (the baseline's
/// checkpoints) to the grid's step of the same checkpoint period, where there is one.
///
/// A rule that holds steps past the prefix (the oracle) counts them at the verdict, so its
/// budget moves in jumps and its checkpoints fall a few steps past the baseline's (50,001 for
/// 50,016, 200,225 for the final 200,000): the same checkpoint, compared as one.
pub(super) fn align_checkpoints(
    evals: &mut [CheckpointEvaluation],
    grid: &[u64],
    every: u64,
    budget: u64,
) {
    for e in evals {
        if grid.contains(&e.env_steps) {
            continue;
        }
        let period = checkpoint_period(e.env_steps, every, budget);
        if let Some(&step) = grid
            .iter()
            .find(|&&g| checkpoint_period(g, every, budget) == period)
        {
            e.env_steps = step;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::EvalReport;

    fn at(env_steps: u64) -> CheckpointEvaluation {
        CheckpointEvaluation {
            env_steps,
            env_steps_accepted: 0,
            age: 0,
            eval: EvalReport::from_episodes(&[]),
            episodes: Vec::new(),
        }
    }

    /// A 200-step run checkpointed every 50: the baseline's checkpoints at 0, 52, 100, 150 and
    /// 200; another run's at 0, 50, 101, 163 and 207 are taken at the baseline's, and one in a
    /// period the baseline has no checkpoint of stays where it is.
    #[test]
    fn checkpoints_a_few_steps_apart_are_taken_as_the_same_by_hand() {
        let grid = [0, 52, 100, 150, 200];
        let mut evals: Vec<_> = [0, 50, 101, 163, 207].into_iter().map(at).collect();
        align_checkpoints(&mut evals, &grid, 50, 200);
        let steps: Vec<u64> = evals.iter().map(|e| e.env_steps).collect();
        assert_eq!(steps, vec![0, 52, 100, 150, 200]);
        let mut lone = vec![at(75)];
        align_checkpoints(&mut lone, &[0, 200], 50, 200);
        assert_eq!(lone[0].env_steps, 75);
    }
}
