//! CoachNet's labels from the mean action (`coach.label_action = "mean"`).
//!
//! The held-out test counts an episode as failed when the policy's mean action lets it terminate;
//! a training episode fails or not under sampled actions, whose noise alone can topple an agent
//! that the test would see stand. With this label, each finished training episode's scenario is
//! run again, from its seed, for CoachNet's horizon `H` under the mean action of the policy as it
//! is when the episode ends, and the record is labelled by that rollout. The record keeps the
//! training episode's states, since those are the prefixes CoachNet scores. The rollouts run in an
//! App of their own: they draw nothing from the training run's generators and never reach its
//! learner, and their steps are counted apart ([`CoachLog::label_steps`]).

use std::collections::HashMap;

use bevy::app::App;

use crate::agent::state::Agent;
use crate::coach_ecs::state::{CoachLog, CoachResource, PendingLabels};
use crate::env::PhysicsSettings;
use crate::envs::factory::EnvFactory;
use crate::episode::EpisodeEnd;
use crate::error::{Error, Result};
use crate::eval::first_steps;

/// Labels the records queued in [`PendingLabels`] by the mean action's rollout of their
/// scenarios and stores them, in the order they finished; nothing happens without the queue or
/// with an empty one. Returns how many records it stored.
pub fn label_pending(app: &mut App, env: &EnvFactory, physics: PhysicsSettings) -> Result<usize> {
    let world = app.world_mut();
    let Some(mut pending) = world.get_resource_mut::<PendingLabels>() else {
        return Ok(0);
    };
    let mut records = std::mem::take(&mut pending.0);
    if records.is_empty() {
        return Ok(0);
    }
    let seeds: Vec<u64> = records.iter().map(|r| r.seed).collect();
    let agent = world
        .resource_mut::<Agent>()
        .state()
        .evaluation_copy(records.len());
    let horizon = world.resource_mut::<CoachResource>().coach().dims.horizon;
    let steps = u32::try_from(horizon).unwrap_or(u32::MAX);
    let rollouts = first_steps(env, agent, &seeds, records.len(), physics, steps)?;
    let mut failed = HashMap::with_capacity(rollouts.len());
    let mut simulated = 0u64;
    for rollout in &rollouts {
        simulated += u64::from(rollout.length);
        if rollout.end == EpisodeEnd::NonFinite {
            return Err(Error::NonFinite(format!(
                "the mean-action rollout that labels scenario {} for CoachNet became non-finite \
                 at step {}",
                rollout.seed, rollout.length
            )));
        }
        // A scenario is one initial state and one terrain and the policy is deterministic, so a
        // seed listed twice (a replayed level) has one outcome.
        failed.insert(rollout.seed, rollout.end == EpisodeEnd::Terminated);
    }
    let mut coach = world.resource_mut::<CoachResource>();
    let coach = coach.coach();
    for record in &mut records {
        record.failed = failed[&record.seed];
    }
    let stored = records.len();
    for record in records {
        coach.add_record(record);
    }
    let mut log = world.resource_mut::<CoachLog>();
    log.stored += stored as u64;
    log.label_steps += simulated;
    Ok(stored)
}
