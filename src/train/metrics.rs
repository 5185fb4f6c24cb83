//! `metrics.jsonl`: one line per PPO update, with CleanRL's names, from the episodes that
//! finished since the line before.

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value, json};
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::agent::state::UpdateRecord;
use crate::coach::predictor::CoachTrainStats;
use crate::episode::{EpisodeEnd, FinishedEpisode, StepCounters};
use crate::error::{Error, Result};
use crate::level_replay::LevelSampler;

/// Episode figures accumulated between two metrics lines.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub(crate) struct EpisodeWindow {
    pub(crate) returns: Vec<f64>,
    pub(crate) lengths: Vec<f64>,
    pub(crate) failures: u64,
    /// Verdicts given in the window, counted when given: an accepted episode counts in the
    /// window of its verdict, not of its end, so the window's acceptance rate is the rate at
    /// which prefixes were accepted then (the rate the random and learnability arms follow).
    pub(crate) verdicts: u64,
    /// Of those, the rejections.
    pub(crate) rejected: u64,
    pub(crate) scores: Vec<f32>,
    pub(crate) finetunes: Vec<(u64, CoachTrainStats)>,
    pub(crate) stored: u64,
}

impl EpisodeWindow {
    /// A finished episode's return, length and failure; a rejected prefix adds nothing here
    /// (its verdict is counted when given).
    pub(crate) fn add(&mut self, episode: &FinishedEpisode) {
        if episode.end == EpisodeEnd::Rejected {
            return;
        }
        self.returns.push(episode.episode_return);
        self.lengths.push(episode.length as f64);
        if episode.failed() {
            self.failures += 1;
        }
    }
}

pub(crate) fn mean(x: &[f64]) -> Value {
    if x.is_empty() {
        Value::Null
    } else {
        json!(x.iter().sum::<f64>() / x.len() as f64)
    }
}

/// One line of `metrics.jsonl`.
pub(crate) fn metrics_line(
    record: &UpdateRecord,
    counters: &StepCounters,
    window: &EpisodeWindow,
    mu: f32,
    coach_records: Option<u64>,
    levels: Option<&LevelSampler>,
    (sps, elapsed): (f64, f64),
) -> String {
    let s = &record.stats;
    let mut m = Map::new();
    m.insert("update".into(), json!(record.update));
    m.insert("global_step".into(), json!(counters.env_steps_total));
    m.insert(
        "env_steps_accepted".into(),
        json!(counters.env_steps_accepted),
    );
    m.insert("batch_size".into(), json!(record.batch_size));
    m.insert("charts/episode_return".into(), mean(&window.returns));
    m.insert("charts/episode_length".into(), mean(&window.lengths));
    m.insert("charts/episodes".into(), json!(window.returns.len()));
    m.insert("charts/failures".into(), json!(window.failures));
    m.insert("charts/learning_rate".into(), json!(s.learning_rate));
    m.insert("charts/clip_coef".into(), json!(s.clip_coef));
    m.insert("charts/sps".into(), json!(sps));
    m.insert("losses/policy".into(), json!(s.policy_loss));
    m.insert("losses/value".into(), json!(s.value_loss));
    m.insert("losses/entropy".into(), json!(s.entropy));
    m.insert("losses/approx_kl".into(), json!(s.approx_kl));
    m.insert("losses/clipfrac".into(), json!(s.clip_fraction));
    m.insert(
        "losses/explained_variance".into(),
        json!(s.explained_variance),
    );
    m.insert("losses/grad_norm".into(), json!(s.grad_norm));
    // Below `n_epochs * n_minibatches` where `ppo.target_kl` stopped the update early.
    m.insert("losses/minibatch_steps".into(), json!(s.minibatch_steps));
    let acceptance = if window.verdicts == 0 {
        Value::Null
    } else {
        json!(1.0 - window.rejected as f64 / window.verdicts as f64)
    };
    m.insert("sampler/acceptance_rate".into(), acceptance);
    m.insert("sampler/rejected".into(), json!(window.rejected));
    m.insert("sampler/verdicts".into(), json!(window.verdicts));
    m.insert("sampler/mu".into(), json!(mu));
    let scores: Vec<f64> = window.scores.iter().map(|&f| f as f64).collect();
    m.insert("sampler/mean_f".into(), mean(&scores));
    if let Some(levels) = levels {
        let (draws, replays) = levels.draws();
        m.insert("plr/draws".into(), json!(draws));
        m.insert("plr/replays".into(), json!(replays));
        m.insert("plr/buffer_fill".into(), json!(levels.fill()));
    }
    if let Some(records) = coach_records {
        m.insert("coach/records".into(), json!(records));
        m.insert("coach/stored".into(), json!(window.stored));
    }
    if let Some((_, stats)) = window.finetunes.last() {
        m.insert("losses/coach".into(), json!(stats.loss));
        m.insert("losses/coach_bce".into(), json!(stats.bce));
        m.insert("losses/coach_mse".into(), json!(stats.mse));
    }
    m.insert("time/update_seconds".into(), json!(record.seconds));
    m.insert("time/elapsed_seconds".into(), json!(elapsed));
    Value::Object(m).to_string()
}

/// `metrics.jsonl`, written a line at a time: each line reaches the file when it is written, so
/// a killed run keeps every update it logged.
pub(crate) struct MetricsFile {
    path: PathBuf,
    file: std::io::BufWriter<std::fs::File>,
}

impl MetricsFile {
    /// Creates (or truncates) the file.
    pub(crate) fn create(path: &Path) -> Result<Self> {
        let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
        Ok(MetricsFile {
            path: path.to_path_buf(),
            file: std::io::BufWriter::new(file),
        })
    }

    /// Opens the file to append to (a resumed run's).
    pub(crate) fn append(path: &Path) -> Result<Self> {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| Error::io(path, e))?;
        Ok(MetricsFile {
            path: path.to_path_buf(),
            file: std::io::BufWriter::new(file),
        })
    }

    /// Appends one line and flushes it.
    pub(crate) fn write_line(&mut self, line: &str) -> Result<()> {
        writeln!(self.file, "{line}")
            .and_then(|()| self.file.flush())
            .map_err(|e| Error::io(&self.path, e))
    }
}
