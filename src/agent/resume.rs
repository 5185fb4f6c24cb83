//! The agent's part of a resume point: what its checkpoint does not hold of a run in flight,
//! the rollout, the transitions awaiting a verdict, the reward scaler, the committed count and
//! gSDE's exploration matrices.

use bevy::prelude::*;

use crate::agent::state::Agent;
use crate::error::Result;
use crate::resume_part::{Entries, PointMap, ResumePart, entry};

/// The agent's [`ResumePart`].
pub fn part() -> ResumePart {
    ResumePart::global(save, restore)
}

fn save(world: &mut World) -> Result<Entries> {
    let mut agent = world.resource_mut::<Agent>();
    let agent = agent.state();
    Ok(vec![
        entry("rollout", &agent.rollout)?,
        entry("pending", &agent.pending)?,
        entry("reward_scaler", &agent.reward_scaler)?,
        entry("committed", &agent.committed)?,
        entry("exploration", &agent.exploration)?,
    ])
}

/// Puts the run's state into the agent that the checkpoint gave back.
fn restore(world: &mut World, point: &PointMap) -> Result<()> {
    let rollout = point.require("rollout")?;
    let pending = point.require("pending")?;
    let reward_scaler = point.require("reward_scaler")?;
    let committed = point.require("committed")?;
    // Points of runs without gSDE (and of versions before it) hold none.
    let exploration = point.get("exploration")?.unwrap_or_default();
    let mut agent = world.resource_mut::<Agent>();
    let agent = agent.state();
    agent.rollout = rollout;
    agent.pending = pending;
    agent.reward_scaler = reward_scaler;
    agent.committed = committed;
    agent.exploration = exploration;
    Ok(())
}
