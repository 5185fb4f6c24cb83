//! `episodes.jsonl`: one line per finished training episode, rejected ones included, with its
//! verdict. The per-episode record the report's training diagnostics are computed from: what
//! share of the kept episodes failed, how hard their scenarios were, and how strongly the keep
//! probability favoured the episodes that went on to fail.

use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::env::Stratum;
use crate::episode::{EpisodeEnd, FinishedEpisode};
use crate::error::{Error, Result};
use crate::run_dir::read_jsonl;

/// The file's name in a run directory.
pub const EPISODES_FILE: &str = "episodes.jsonl";

/// One line of `episodes.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// The run's budget steps when the episode ended.
    pub env_steps: u64,
    /// The agent's age then, in environment steps over all stages (CoachNet's `phi` before
    /// scaling).
    pub age: u64,
    /// The instance that ran it.
    pub instance: usize,
    /// Its scenario seed.
    pub seed: u64,
    /// Steps it ran (the prefix alone, for a rejected one).
    pub length: u32,
    /// Undiscounted return over those steps.
    pub episode_return: f64,
    /// How it ended: `Terminated` (failed), `Truncated`, `NonFinite` or `Rejected`.
    pub end: EpisodeEnd,
    /// CoachNet's predicted failure probability at the verdict, where a predictor scored it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure_probability: Option<f32>,
    /// The probability the verdict kept it with (`None` for one never judged).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub acceptance_probability: Option<f32>,
    /// Its scenario's stratum, where the environment's scenarios have strata.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stratum: Option<Stratum>,
}

impl EpisodeRecord {
    /// The record of `episode`, ended at `env_steps` of a run whose agent was `age_offset` old
    /// when it started.
    pub fn of(episode: &FinishedEpisode, env_steps: u64, age_offset: u64) -> Self {
        EpisodeRecord {
            env_steps,
            age: age_offset + env_steps,
            instance: episode.instance,
            seed: episode.seed,
            length: episode.length,
            episode_return: episode.episode_return,
            end: episode.end,
            failure_probability: episode.failure_probability,
            acceptance_probability: episode.acceptance_probability,
            stratum: episode.stratum,
        }
    }

    /// Kept by its verdict (or never judged), and so trained on.
    pub fn kept(&self) -> bool {
        self.end != EpisodeEnd::Rejected
    }

    /// Failed: terminated before the step limit.
    pub fn failed(&self) -> bool {
        self.end == EpisodeEnd::Terminated
    }
}

/// `episodes.jsonl`, buffered: lines reach the file at [`flush`](Self::flush), which the driver
/// calls before it measures the file for a resume point and at every update.
pub(crate) struct EpisodeFile {
    path: PathBuf,
    file: std::io::BufWriter<std::fs::File>,
}

impl EpisodeFile {
    /// Creates (or truncates) the file, or opens it to append to when `append` (a resumed run's).
    pub(crate) fn open(path: &Path, append: bool) -> Result<Self> {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .write(true)
            .append(append)
            .truncate(!append)
            .open(path)
            .map_err(|e| Error::io(path, e))?;
        Ok(EpisodeFile {
            path: path.to_path_buf(),
            file: std::io::BufWriter::new(file),
        })
    }

    /// Appends one record.
    pub(crate) fn write(&mut self, record: &EpisodeRecord) -> Result<()> {
        let line = serde_json::to_string(record).expect("an episode record serialises");
        writeln!(self.file, "{line}").map_err(|e| Error::io(&self.path, e))
    }

    /// Writes out what is buffered.
    pub(crate) fn flush(&mut self) -> Result<()> {
        self.file.flush().map_err(|e| Error::io(&self.path, e))
    }
}

/// Reads a run's `episodes.jsonl` (empty if absent, as in runs written before it was kept).
pub fn read_episodes(run_dir: &Path) -> Result<Vec<EpisodeRecord>> {
    let path = run_dir.join(EPISODES_FILE);
    if !path.exists() {
        return Ok(Vec::new());
    }
    read_jsonl(&path)
}
