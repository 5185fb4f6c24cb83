//! Step traces: every step of every evaluated episode as one line of JSON, so that a policy's
//! trajectory here can be set beside the same policy's in another simulator, step by step.
//!
//! A line is `{"seed", "step", "observation", "action", "reward", "end"}`: the scenario seed,
//! the step's index in its episode (from 0), the observation the action was chosen on
//! (`[observation_dim]`, the environment's, before any normalisation), the action as applied
//! (`[action_dim]`, clipped to [-1, 1]), the step's raw reward, and how the episode ended at
//! this step (`null` while it goes on; otherwise `Terminated`, `Truncated` or `NonFinite`).
//! Lines of the instances running side by side interleave; `seed` and `step` order them.

use bevy::prelude::*;
use serde::Serialize;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::env::{Action, EnvInstance, Observation, ResetRequest, StepOutcome};
use crate::episode::{Episode, EpisodeEnd, is_running};
use crate::error::{Error, Result};

/// The open trace file, and each instance's observation and action of the step in flight.
#[derive(Resource)]
pub struct StepTrace {
    path: PathBuf,
    writer: BufWriter<File>,
    in_flight: Vec<Option<(Vec<f32>, Vec<f32>)>>,
    error: Option<std::io::Error>,
}

#[derive(Serialize)]
struct TraceLine<'a> {
    seed: u64,
    step: u32,
    observation: &'a [f32],
    action: &'a [f32],
    reward: f32,
    end: Option<EpisodeEnd>,
}

impl StepTrace {
    /// Creates (or truncates) the trace file at `path` for `n_envs` instances.
    pub fn create(path: &Path, n_envs: usize) -> Result<Self> {
        let file = File::create(path).map_err(|e| Error::io(path, e))?;
        Ok(StepTrace {
            path: path.to_path_buf(),
            writer: BufWriter::new(file),
            in_flight: vec![None; n_envs],
            error: None,
        })
    }

    /// Opens the trace file at `path` for `n_envs` instances, appending to what it holds (a
    /// trace written by several Apps in turn).
    pub fn append(path: &Path, n_envs: usize) -> Result<Self> {
        let file = std::fs::OpenOptions::new()
            .append(true)
            .create(true)
            .open(path)
            .map_err(|e| Error::io(path, e))?;
        Ok(StepTrace {
            path: path.to_path_buf(),
            writer: BufWriter::new(file),
            in_flight: vec![None; n_envs],
            error: None,
        })
    }

    /// Flushes the file; the first write error, if any, is returned here.
    pub fn finish(mut self) -> Result<()> {
        if let Some(error) = self.error.take() {
            return Err(Error::io(&self.path, error));
        }
        self.writer.flush().map_err(|e| Error::io(&self.path, e))
    }

    fn write(&mut self, line: &TraceLine<'_>) {
        if self.error.is_some() {
            return;
        }
        let mut text = serde_json::to_string(line).expect("a trace line serialises");
        text.push('\n');
        if let Err(error) = self.writer.write_all(text.as_bytes()) {
            self.error = Some(error);
        }
    }
}

/// Actuate stage: keeps each running instance's observation (the one its action was chosen on)
/// and its action until the step's outcome is known.
pub fn capture_steps(
    mut trace: ResMut<StepTrace>,
    instances: Query<(&EnvInstance, &Episode, &ResetRequest, &Observation, &Action)>,
) {
    for (instance, episode, reset, observation, action) in &instances {
        if is_running(episode, reset) {
            trace.in_flight[instance.index] = Some((observation.0.clone(), action.0.clone()));
        }
    }
}

/// Record stage: writes the line of every step that an instance took in this control step.
pub fn write_steps(
    mut trace: ResMut<StepTrace>,
    instances: Query<(&EnvInstance, &Episode, &StepOutcome)>,
) {
    let mut rows: Vec<_> = instances.iter().collect();
    rows.sort_by_key(|row| row.0.index);
    for (instance, episode, outcome) in rows {
        if let Some((observation, action)) = trace.in_flight[instance.index].take() {
            trace.write(&TraceLine {
                seed: episode.seed,
                step: episode.step.saturating_sub(1),
                observation: &observation,
                action: &action,
                reward: outcome.reward,
                end: episode.end,
            });
        }
    }
}
