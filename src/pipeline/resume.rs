//! The pipeline's part of a resume point: the step counters, the acceptance rule, the Judge's
//! generator and the scenario source (PLR's buffer with it), and every instance's actions since
//! its episode's reset, which re-simulation applies again.

use bevy::prelude::*;

use crate::env::EnvSpec;
use crate::episode::{ActionTape, Episode, Sampler, ScenarioSource, StepCounters};
use crate::error::{Error, Result};
use crate::pipeline::judge::JudgeRng;
use crate::resume_part::{Entries, PointMap, ResumePart, entry};

/// The key of an instance's actions since its reset, `[episode.step, action_dim]` in a row:
/// what the driver re-simulates the episode in flight from.
pub const ACTIONS: &str = "actions";

/// The pipeline's [`ResumePart`].
pub fn part() -> ResumePart {
    ResumePart {
        save,
        restore,
        save_instance,
        restore_instance,
    }
}

fn save_instance(world: &World, instance: Entity) -> Result<Entries> {
    let (Some(episode), Some(tape)) = (
        world.get::<Episode>(instance),
        world.get::<ActionTape>(instance),
    ) else {
        return Ok(Vec::new());
    };
    let taken = episode.step as usize * world.resource::<EnvSpec>().action_dim;
    let actions = tape.0.get(..taken).ok_or_else(|| {
        Error::InvalidConfig(format!(
            "an instance has taken {} steps but recorded fewer actions",
            episode.step
        ))
    })?;
    Ok(vec![entry(ACTIONS, actions)?])
}

fn restore_instance(world: &mut World, instance: Entity, point: &PointMap) -> Result<()> {
    let actions: Vec<f32> = point.require(ACTIONS)?;
    if let Some(mut tape) = world.get_mut::<ActionTape>(instance) {
        tape.0 = actions;
    }
    Ok(())
}

fn save(world: &mut World) -> Result<Entries> {
    Ok(vec![
        entry("counters", world.resource::<StepCounters>())?,
        entry("sampler", world.resource::<Sampler>())?,
        entry("judge_rng", &world.resource::<JudgeRng>().0)?,
        entry("scenarios", world.resource::<ScenarioSource>())?,
    ])
}

fn restore(world: &mut World, point: &PointMap) -> Result<()> {
    world.insert_resource(point.require::<StepCounters>("counters")?);
    world.insert_resource(point.require::<Sampler>("sampler")?);
    world.insert_resource(JudgeRng(point.require("judge_rng")?));
    world.insert_resource(point.require::<ScenarioSource>("scenarios")?);
    Ok(())
}
