//! Predictor quality, as the paper's Table 1 and more: the agent runs one episode per seed
//! (sampling its actions, as when CoachNet's data were collected; learning nothing), every
//! episode is labelled (failed within `H` or not), and both predictors score its prefix.
//!
//! Reported per predictor: mean p(fail) on failed and on successful episodes, ROC AUC, Brier
//! score, and a 10-bin calibration table.

use serde::{Deserialize, Serialize};

use crate::agent::{AgentMode, AgentPlugin};
use crate::app::build_app;
use crate::checkpoint::Checkpoint;
use crate::coach::dataset::EpisodeRecord;
use crate::coach::model::CoachKind;
use crate::coach::plugin::CoachPlugin;
use crate::env::EnvFactory;
use crate::error::Result;
use crate::eval::{run_seed_list, seed_list_pipeline};
use crate::physics::PhysicsSettings;
use crate::systems::coach::{CoachResource, CoachSettings};

/// One bin of the calibration table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationBin {
    /// Lower edge of predicted p(fail).
    pub lower: f64,
    /// Upper edge.
    pub upper: f64,
    /// Episodes whose prediction fell in the bin.
    pub count: usize,
    /// Their mean prediction (`null` when empty).
    pub mean_predicted: Option<f64>,
    /// Their observed failure rate (`null` when empty).
    pub observed_failure_rate: Option<f64>,
}

/// The quality of one predictor on a set of episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PredictorQuality {
    /// Mean p(fail) over the episodes that failed (`null` if none failed).
    pub mean_p_fail_on_failed: Option<f64>,
    /// Mean p(fail) over the episodes that did not (`null` if all failed).
    pub mean_p_fail_on_success: Option<f64>,
    /// Area under the ROC curve (`null` unless both classes occur).
    pub auc: Option<f64>,
    /// Mean squared error of p(fail) against the 0/1 label.
    pub brier: f64,
    /// Ten equal-width bins over [0, 1].
    pub calibration: Vec<CalibrationBin>,
}

/// `coachnet coach-eval`'s result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoachEvalReport {
    /// CoachNet-WSP.
    pub wsp: PredictorQuality,
    /// CoachNet-MLP.
    pub mlp: PredictorQuality,
    /// Episodes run.
    pub episodes: usize,
    /// Of which failed within the horizon.
    pub failed: usize,
    /// The horizon `H`.
    pub horizon: usize,
}

/// Scores `predictions` against `labels`.
pub fn quality(predictions: &[f32], labels: &[bool]) -> PredictorQuality {
    let mean_of = |want: bool| -> Option<f64> {
        let v: Vec<f64> = predictions
            .iter()
            .zip(labels)
            .filter(|(_, l)| **l == want)
            .map(|(&p, _)| p as f64)
            .collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let n = predictions.len().max(1) as f64;
    let brier = predictions
        .iter()
        .zip(labels)
        .map(|(&p, &l)| (p as f64 - if l { 1.0 } else { 0.0 }).powi(2))
        .sum::<f64>()
        / n;
    let calibration = (0..10)
        .map(|b| {
            let (lower, upper) = (b as f64 / 10.0, (b + 1) as f64 / 10.0);
            let in_bin: Vec<(f64, bool)> = predictions
                .iter()
                .zip(labels)
                .map(|(&p, &l)| (p as f64, l))
                .filter(|(p, _)| *p >= lower && (*p < upper || (b == 9 && *p <= upper)))
                .collect();
            let count = in_bin.len();
            CalibrationBin {
                lower,
                upper,
                count,
                mean_predicted: (count > 0)
                    .then(|| in_bin.iter().map(|(p, _)| p).sum::<f64>() / count as f64),
                observed_failure_rate: (count > 0)
                    .then(|| in_bin.iter().filter(|(_, l)| *l).count() as f64 / count as f64),
            }
        })
        .collect();
    PredictorQuality {
        mean_p_fail_on_failed: mean_of(true),
        mean_p_fail_on_success: mean_of(false),
        auc: roc_auc(predictions, labels),
        brier,
        calibration,
    }
}

/// ROC AUC as the Mann-Whitney statistic: the probability that a random failed episode scores
/// above a random successful one, ties counting half. `None` unless both classes occur.
pub fn roc_auc(predictions: &[f32], labels: &[bool]) -> Option<f64> {
    let pos: Vec<f32> = predictions
        .iter()
        .zip(labels)
        .filter(|(_, l)| **l)
        .map(|(&p, _)| p)
        .collect();
    let neg: Vec<f32> = predictions
        .iter()
        .zip(labels)
        .filter(|(_, l)| !**l)
        .map(|(&p, _)| p)
        .collect();
    if pos.is_empty() || neg.is_empty() {
        return None;
    }
    let mut wins = 0.0;
    for &p in &pos {
        for &q in &neg {
            wins += if p > q {
                1.0
            } else if p == q {
                0.5
            } else {
                0.0
            };
        }
    }
    Some(wins / (pos.len() * neg.len()) as f64)
}

/// Runs one episode per seed with the checkpoint's agent (in `mode`: [`AgentMode::Explore`]
/// samples its actions, [`AgentMode::Evaluate`] takes their mean; it learns nothing) and returns
/// the labelled CoachNet records and the finished episodes, each in finishing order.
pub fn collect_episodes(
    env: &EnvFactory,
    checkpoint: &Checkpoint,
    seeds: &[u64],
    n_envs: usize,
    physics: PhysicsSettings,
    mode: AgentMode,
) -> Result<(Vec<EpisodeRecord>, Vec<crate::pipeline::FinishedEpisode>)> {
    let n_envs = n_envs.clamp(1, seeds.len().max(1));
    // Only the trace recording is used: sizes from the config, no trained weights needed.
    let config = &checkpoint.config;
    let mut coach = crate::coach::Coach::new(
        &config.coach,
        checkpoint.manifest.shape.observation_dim,
        config.sampler.prefix_len,
        config.seed,
    )?;
    coach.dataset = crate::coach::dataset::CoachDataset::new(
        seeds.len().max(1),
        coach.dims.horizon,
        coach.dims.state_dim,
    );
    let pipeline = seed_list_pipeline(seeds, n_envs, coach.dims.prefix_len as u32, physics);
    let mut max_steps = 0u64;
    let mut app = build_app(env, pipeline, |app, spec| {
        max_steps = spec.max_episode_steps as u64;
        let agent = checkpoint.to_agent(spec, n_envs, mode)?;
        app.add_plugins(AgentPlugin::new(agent));
        app.add_plugins(CoachPlugin {
            coach: std::sync::Mutex::new(Some(coach)),
            settings: CoachSettings {
                age_offset: checkpoint.manifest.age,
                age_frozen: true,
                phi_scale: checkpoint.config.coach.phi_scale,
                collect: true,
                finetune: None,
            },
            scores: None,
        });
        Ok(())
    })?;
    let finished = run_seed_list(&mut app, seeds.len(), n_envs, max_steps)?;
    let mut coach_res = app
        .world_mut()
        .remove_resource::<CoachResource>()
        .expect("coach resource");
    let records: Vec<EpisodeRecord> = coach_res.coach().dataset.records.iter().cloned().collect();
    Ok((records, finished))
}

/// Both predictors' p(fail) on a set of episodes, with their labels.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ScoredEpisodes {
    /// CoachNet-WSP's predictions.
    pub wsp: Vec<f32>,
    /// CoachNet-MLP's predictions.
    pub mlp: Vec<f32>,
    /// Failed within the horizon.
    pub labels: Vec<bool>,
}

impl ScoredEpisodes {
    /// Appends another set.
    pub fn extend(&mut self, other: ScoredEpisodes) {
        self.wsp.extend(other.wsp);
        self.mlp.extend(other.mlp);
        self.labels.extend(other.labels);
    }

    /// The quality report of these episodes.
    pub fn report(&self, horizon: usize) -> CoachEvalReport {
        CoachEvalReport {
            wsp: quality(&self.wsp, &self.labels),
            mlp: quality(&self.mlp, &self.labels),
            episodes: self.labels.len(),
            failed: self.labels.iter().filter(|&&l| l).count(),
            horizon,
        }
    }
}

/// Runs the agent of `agent` on one episode per seed (sampling its actions, as when CoachNet's
/// data were collected) and scores every prefix with the predictors of `coach`.
pub fn score_episodes(
    env: &EnvFactory,
    agent: &Checkpoint,
    coach: &Checkpoint,
    seeds: &[u64],
    n_envs: usize,
    physics: PhysicsSettings,
) -> Result<ScoredEpisodes> {
    let (records, _) = collect_episodes(env, agent, seeds, n_envs, physics, AgentMode::Explore)?;
    let coach = coach.to_coach(coach.config.seed)?;
    Ok(ScoredEpisodes {
        wsp: coach.predict_records(CoachKind::Wsp, &records),
        mlp: coach.predict_records(CoachKind::Mlp, &records),
        labels: records.iter().map(|r| r.failed).collect(),
    })
}

/// Table 1: the predictors of `coach` on one episode per seed of the agent of `agent` (the same
/// checkpoint, or an earlier agent version of the same run).
pub fn coach_eval(
    env: &EnvFactory,
    agent: &Checkpoint,
    coach: &Checkpoint,
    seeds: &[u64],
    n_envs: usize,
    physics: PhysicsSettings,
) -> Result<CoachEvalReport> {
    let scored = score_episodes(env, agent, coach, seeds, n_envs, physics)?;
    Ok(scored.report(coach.config.coach.horizon))
}

fn cell(x: Option<f64>) -> String {
    x.map_or("–".to_string(), |v| format!("{v:.3}"))
}

/// The report as Markdown: Table 1, then AUC, Brier and calibration.
pub fn to_markdown(report: &CoachEvalReport) -> String {
    let mut md = String::new();
    md.push_str(&format!(
        "{} episodes, {} failed within H = {} steps.\n\n",
        report.episodes, report.failed, report.horizon
    ));
    md.push_str("| predictor | mean p(fail), failed | mean p(fail), successful | ROC AUC | Brier |\n|---|---|---|---|---|\n");
    for (name, q) in [("CoachNet-WSP", &report.wsp), ("CoachNet-MLP", &report.mlp)] {
        md.push_str(&format!(
            "| {name} | {} | {} | {} | {:.3} |\n",
            cell(q.mean_p_fail_on_failed),
            cell(q.mean_p_fail_on_success),
            cell(q.auc),
            q.brier
        ));
    }
    md.push_str("\nCalibration (predicted p(fail) bins: episodes, mean prediction, observed failure rate):\n\n| bin | WSP n | WSP mean p | WSP observed | MLP n | MLP mean p | MLP observed |\n|---|---|---|---|---|---|---|\n");
    for (w, m) in report.wsp.calibration.iter().zip(&report.mlp.calibration) {
        md.push_str(&format!(
            "| {:.1}–{:.1} | {} | {} | {} | {} | {} | {} |\n",
            w.lower,
            w.upper,
            w.count,
            cell(w.mean_predicted),
            cell(w.observed_failure_rate),
            m.count,
            cell(m.mean_predicted),
            cell(m.observed_failure_rate)
        ));
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auc_by_hand() {
        // Failed: 0.9, 0.4; successful: 0.5, 0.1. Pairs: (0.9>0.5) (0.9>0.1) (0.4<0.5) (0.4>0.1).
        let auc = roc_auc(&[0.9, 0.4, 0.5, 0.1], &[true, true, false, false]).unwrap();
        assert!((auc - 0.75).abs() < 1e-12);
        assert_eq!(
            roc_auc(&[0.3, 0.3], &[true, false]),
            Some(0.5),
            "a tie counts half"
        );
        assert_eq!(roc_auc(&[0.3, 0.2], &[true, true]), None);
    }

    #[test]
    fn brier_means_and_calibration_by_hand() {
        let q = quality(&[0.95, 0.4, 0.55, 0.15], &[true, true, false, false]);
        assert!((q.brier - (0.0025 + 0.36 + 0.3025 + 0.0225) / 4.0).abs() < 1e-6);
        assert!((q.mean_p_fail_on_failed.unwrap() - 0.675).abs() < 1e-6);
        assert!((q.mean_p_fail_on_success.unwrap() - 0.35).abs() < 1e-6);
        assert_eq!(q.calibration.len(), 10);
        assert_eq!(q.calibration[9].count, 1);
        assert_eq!(q.calibration[9].observed_failure_rate, Some(1.0));
        assert_eq!(q.calibration[5].count, 1, "0.55 falls in [0.5, 0.6)");
        assert_eq!(q.calibration[5].observed_failure_rate, Some(0.0));
        assert_eq!(q.calibration[2].count, 0);
        assert_eq!(q.calibration[2].mean_predicted, None);
    }
}
