//! Writing a run's checkpoints, and evaluating them as they are written.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::agent::state::Agent;
use crate::checkpoint;
use crate::checkpoint::CoachContent;
use crate::coach_ecs::state::CoachResource;
use crate::config::Config;
use crate::env::{EnvSpec, PhysicsSettings};
use crate::envs::factory::EnvFactory;
use crate::episode::StepCounters;
use crate::error::{Error, Result};
use crate::eval::{EvalReport, evaluate_checkpoint_episodes};
use crate::train::summary::{CheckpointEvaluation, HeldOutEpisode};

/// Evaluates checkpoints as they are written.
pub(crate) struct Evaluator {
    pub(crate) episodes: usize,
    pub(crate) path: PathBuf,
    /// The last evaluation: the checkpoint's `env_steps_total` and the report.
    pub(crate) last: Option<(u64, EvalReport)>,
}

impl Evaluator {
    pub(crate) fn evaluate(
        &mut self,
        env: &EnvFactory,
        dir: &Path,
        config: &Config,
        age_offset: u64,
    ) -> Result<()> {
        let checkpoint = checkpoint::load(dir)?;
        let mut finished = evaluate_checkpoint_episodes(
            env,
            &checkpoint,
            self.episodes,
            config.eval.seed_start,
            config.eval.n_envs,
            PhysicsSettings::from_config(&config.physics),
        )?;
        let eval = EvalReport::from_episodes(&finished);
        finished.sort_by_key(|e| e.seed);
        let counters = checkpoint.manifest.counters;
        self.last = Some((counters.env_steps_total, eval.clone()));
        let line = CheckpointEvaluation {
            env_steps: counters.env_steps_total,
            env_steps_accepted: counters.env_steps_accepted,
            age: age_offset + counters.env_steps_total,
            eval,
            episodes: finished
                .iter()
                .map(|e| HeldOutEpisode {
                    seed: e.seed,
                    failed: e.failed(),
                    stratum: e.stratum,
                    episode_return: e.episode_return,
                })
                .collect(),
        };
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.path)
            .map_err(|e| Error::io(&self.path, e))?;
        writeln!(
            file,
            "{}",
            serde_json::to_string(&line).expect("evaluation serialises")
        )
        .map_err(|e| Error::io(&self.path, e))?;
        Ok(())
    }

    /// The report of the checkpoint at `env_steps` on `episodes` held-out episodes from the
    /// config's first seed, if this evaluator has just made it: what the summary's evaluation
    /// on the same episodes would give, so it is not run twice.
    pub(crate) fn report_at(&self, env_steps: u64, episodes: usize) -> Option<EvalReport> {
        self.last
            .as_ref()
            .filter(|(steps, _)| *steps == env_steps && episodes == self.episodes)
            .map(|(_, report)| report.clone())
    }

    /// Whether the last evaluation was of the checkpoint at `env_steps`.
    pub(crate) fn has(&self, env_steps: u64) -> bool {
        self.last
            .as_ref()
            .is_some_and(|(steps, _)| *steps == env_steps)
    }
}

/// Saves the final checkpoint, CoachNet's episode store included. A periodic checkpoint at the
/// same step (written without the store) is replaced.
pub(crate) fn final_checkpoint(
    app: &mut bevy::app::App,
    run_dir: &Path,
    spec: &EnvSpec,
    config: &Config,
    age_offset: u64,
) -> Result<PathBuf> {
    let steps = app.world().resource::<StepCounters>().env_steps_total;
    let dir = run_dir.join("checkpoints").join(steps.to_string());
    if dir.exists() && app.world().get_resource::<CoachResource>().is_some() {
        std::fs::remove_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    }
    save_checkpoint(
        app,
        run_dir,
        spec,
        config,
        age_offset,
        CoachContent::Everything,
    )
}

/// Saves `checkpoints/<env_steps_total>/` unless it already exists (a periodic checkpoint that
/// coincides with the final one). Returns its path.
pub(crate) fn save_checkpoint(
    app: &mut bevy::app::App,
    run_dir: &Path,
    spec: &EnvSpec,
    config: &Config,
    age_offset: u64,
    content: checkpoint::CoachContent,
) -> Result<PathBuf> {
    let counters = *app.world().resource::<StepCounters>();
    let dir = run_dir
        .join("checkpoints")
        .join(counters.env_steps_total.to_string());
    if dir.exists() {
        return Ok(dir);
    }
    save_checkpoint_to(app, &dir, spec, config, age_offset, content)?;
    Ok(dir)
}

/// Saves the App's agent (and CoachNet, if there is one) as a checkpoint in `dir`, which must
/// not exist yet.
pub(crate) fn save_checkpoint_to(
    app: &mut bevy::app::App,
    dir: &Path,
    spec: &EnvSpec,
    config: &Config,
    age_offset: u64,
    content: checkpoint::CoachContent,
) -> Result<()> {
    let counters = *app.world().resource::<StepCounters>();
    let world = app.world_mut();
    let mut coach = world.remove_resource::<CoachResource>();
    let result = {
        let mut agent = world.resource_mut::<Agent>();
        checkpoint::save(
            dir,
            agent.state(),
            coach.as_mut().map(|c| (&*c.coach(), content)),
            spec,
            counters,
            age_offset + counters.env_steps_total,
            config,
        )
    };
    if let Some(coach) = coach {
        world.insert_resource(coach);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_last_evaluation_is_reused_only_for_its_checkpoint_and_episode_count() {
        let report = EvalReport {
            episodes: 20,
            failures: 3,
            mean_return: 812.5,
            std_return: 40.0,
            mean_length: 930.0,
            mean_forward_distance: Some(4.2),
            mean_reward_terms: None,
        };
        let mut evaluator = Evaluator {
            episodes: 20,
            path: PathBuf::from("evaluations.jsonl"),
            last: None,
        };
        assert_eq!(evaluator.report_at(3000, 20), None);
        evaluator.last = Some((3000, report.clone()));
        assert_eq!(evaluator.report_at(3000, 20), Some(report));
        assert_eq!(evaluator.report_at(1500, 20), None, "another checkpoint");
        assert_eq!(evaluator.report_at(3000, 50), None, "other episodes");
    }
}
