//! Open-loop replay: a step trace's recorded actions applied in order, from the same scenarios,
//! with no policy in the loop, and this simulator's own steps traced.
//!
//! The instrument for comparing simulators and physics settings step by step: one action
//! sequence (recorded here by `eval --trace`, or in another simulator in the same format) drives
//! the same initial state under whatever the config sets (a robot file, another step limit),
//! and the resulting trace sits beside the other simulator's. Replayed under the config it was
//! recorded with, a trace from here reproduces itself line for line: the physics is
//! deterministic, and the actions are the ones the policy chose.
//!
//! The trace read is the one [`trace`](crate::telemetry::trace) writes; only each line's
//! `seed`, `step` and `action` are read. Each seed's episode runs until it ends, or until its
//! recorded actions run out (then it is truncated at that length).

use bevy::prelude::*;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::io::BufRead;
use std::path::Path;

use crate::app::build_app;
use crate::env::{Action, PhysicsSettings, ResetRequest};
use crate::envs::factory::EnvFactory;
use crate::episode::{Episode, EpisodeStepCap, FinishedEpisode, is_running};
use crate::error::{Error, Result};
use crate::eval::{run_seed_list, seed_list_pipeline};
use crate::schedule::Stage;
use crate::telemetry::plugin::StepTracePlugin;
use crate::telemetry::trace::StepTrace;

/// Each scenario seed's actions, in step order: `actions[seed][t]` is `[action_dim]`.
#[derive(Resource, Debug, Clone, Default, PartialEq)]
pub struct RecordedActions(pub BTreeMap<u64, Vec<Vec<f32>>>);

#[derive(Deserialize)]
struct ActionLine {
    seed: u64,
    step: u32,
    action: Vec<f32>,
}

impl RecordedActions {
    /// Reads a step trace's actions. Every seed's steps must run 0, 1, 2, ... in the file's
    /// order (the order a trace writes them in, whatever the interleaving of seeds), and every
    /// action be finite and as long as the first (the environment checks that length when it
    /// replays them).
    pub fn read(path: &Path) -> Result<Self> {
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let bad = |line: usize, why: String| {
            Error::InvalidConfig(format!(
                "{} line {line}: {why}; an action trace is what `coachnet eval --trace` writes",
                path.display()
            ))
        };
        let mut actions: BTreeMap<u64, Vec<Vec<f32>>> = BTreeMap::new();
        let mut action_dim = None;
        for (k, line) in std::io::BufReader::new(file).lines().enumerate() {
            let line = line.map_err(|e| Error::io(path, e))?;
            if line.trim().is_empty() {
                continue;
            }
            let parsed: ActionLine = serde_json::from_str(&line)
                .map_err(|e| bad(k + 1, format!("not a trace line ({e})")))?;
            let action_dim = *action_dim.get_or_insert(parsed.action.len());
            if parsed.action.len() != action_dim {
                return Err(bad(
                    k + 1,
                    format!(
                        "an action of {} entries, where the first line's has {action_dim}",
                        parsed.action.len()
                    ),
                ));
            }
            if parsed.action.iter().any(|a| !a.is_finite()) {
                return Err(bad(k + 1, "a non-finite action".into()));
            }
            let steps = actions.entry(parsed.seed).or_default();
            if parsed.step as usize != steps.len() {
                return Err(bad(
                    k + 1,
                    format!(
                        "seed {} at step {} where step {} comes next",
                        parsed.seed,
                        parsed.step,
                        steps.len()
                    ),
                ));
            }
            steps.push(parsed.action);
        }
        if actions.is_empty() {
            return Err(Error::InvalidConfig(format!(
                "{} holds no steps; an action trace is what `coachnet eval --trace` writes",
                path.display()
            )));
        }
        Ok(RecordedActions(actions))
    }

    /// The seeds, in increasing order.
    pub fn seeds(&self) -> Vec<u64> {
        self.0.keys().copied().collect()
    }

    /// The longest recording, steps.
    pub fn longest(&self) -> u32 {
        self.0.values().map(Vec::len).max().unwrap_or(0) as u32
    }
}

/// Act stage: each running instance takes its seed's recorded action for the step it is about
/// to take; an instance that is not running, a zero action.
pub fn act_from_recording(
    recorded: Res<RecordedActions>,
    mut instances: Query<(&Episode, &ResetRequest, &mut Action)>,
) {
    for (episode, reset, mut action) in &mut instances {
        let step = episode.step as usize;
        let recorded = recorded
            .0
            .get(&episode.seed)
            .and_then(|steps| steps.get(step));
        match recorded {
            Some(a) if is_running(episode, reset) => action.0.clone_from(a),
            _ => action.0.iter_mut().for_each(|a| *a = 0.0),
        }
    }
}

/// Replays `recorded` open loop on `env`, up to `n_envs` seeds side by side, writing this
/// simulator's steps to the trace file `trace`. Each episode ends where the environment ends
/// it, or at its recording's length: seeds of one length run together, with that length as
/// their step cap. Returns the episodes sorted by seed.
pub fn replay_actions(
    env: &EnvFactory,
    recorded: &RecordedActions,
    n_envs: usize,
    physics: PhysicsSettings,
    trace: &Path,
) -> Result<Vec<FinishedEpisode>> {
    let mut by_length: BTreeMap<u32, RecordedActions> = BTreeMap::new();
    for (&seed, steps) in &recorded.0 {
        by_length
            .entry(steps.len() as u32)
            .or_default()
            .0
            .insert(seed, steps.clone());
    }
    std::fs::File::create(trace).map_err(|e| Error::io(trace, e))?;
    let mut finished = Vec::with_capacity(recorded.0.len());
    for (length, group) in by_length {
        let seeds = group.seeds();
        let n_envs = n_envs.clamp(1, seeds.len());
        let pipeline = seed_list_pipeline(&seeds, n_envs, 1, physics);
        let mut max_steps = 0u64;
        let mut app = build_app(env, pipeline, |app, spec| {
            let dim = group.0.values().next().map_or(0, |steps| steps[0].len());
            if dim != spec.action_dim {
                return Err(Error::Dimension {
                    what: "recorded action".into(),
                    expected: spec.action_dim,
                    got: dim,
                });
            }
            max_steps = u64::from(length.min(spec.max_episode_steps));
            app.insert_resource(EpisodeStepCap(length))
                .insert_resource(StepTrace::append(trace, n_envs)?)
                .insert_resource(group)
                .add_plugins(StepTracePlugin)
                .add_systems(Update, act_from_recording.in_set(Stage::Act));
            Ok(())
        })?;
        finished.extend(run_seed_list(&mut app, seeds.len(), n_envs, max_steps)?);
        if let Some(trace) = app.world_mut().remove_resource::<StepTrace>() {
            trace.finish()?;
        }
    }
    finished.sort_by_key(|e| e.seed);
    Ok(finished)
}
