//! CoachNet's part of a resume point, outside its checkpoint: whether it is collecting, when it
//! is next fine-tuned, its time and label steps so far, and every running episode's trace.
//! Records waiting for a label from the mean action are never part of it: the driver labels
//! them after every control step, before a point can be written.

use bevy::prelude::*;
use serde::{Deserialize, Serialize};

use crate::coach::dataset::EpisodeRecorder;
use crate::coach_ecs::state::{CoachLog, CoachSettings, CoachTrace, FinetuneClock};
use crate::error::Result;
use crate::resume_part::{Entries, PointMap, ResumePart, entry};

/// CoachNet's state outside its checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct CoachPoint {
    collect: bool,
    finetune_due: Option<u64>,
    score_seconds: f64,
    finetune_seconds: f64,
    /// Absent in points written before labels from the mean action existed: none were run.
    #[serde(default)]
    label_steps: u64,
}

/// CoachNet's [`ResumePart`].
pub fn part() -> ResumePart {
    ResumePart {
        save,
        restore,
        save_instance,
        restore_instance,
    }
}

fn save(world: &mut World) -> Result<Entries> {
    let settings = world.resource::<CoachSettings>();
    let log = world.resource::<CoachLog>();
    let point = CoachPoint {
        collect: settings.collect,
        finetune_due: world.resource::<FinetuneClock>().0,
        score_seconds: log.score_seconds,
        finetune_seconds: log.finetune_seconds,
        label_steps: log.label_steps,
    };
    Ok(vec![entry("coach", &point)?])
}

fn restore(world: &mut World, point: &PointMap) -> Result<()> {
    // A point of a run without CoachNet holds none (or, written before parts existed, null).
    let Some(coach) = point.get::<Option<CoachPoint>>("coach")?.flatten() else {
        return Ok(());
    };
    world.resource_mut::<CoachSettings>().collect = coach.collect;
    world.insert_resource(FinetuneClock(coach.finetune_due));
    let mut log = world.resource_mut::<CoachLog>();
    log.score_seconds = coach.score_seconds;
    log.finetune_seconds = coach.finetune_seconds;
    log.label_steps = coach.label_steps;
    Ok(())
}

fn save_instance(world: &World, instance: Entity) -> Result<Entries> {
    world
        .get::<CoachTrace>(instance)
        .map(|trace| entry("trace", &trace.0))
        .into_iter()
        .collect()
}

fn restore_instance(world: &mut World, instance: Entity, point: &PointMap) -> Result<()> {
    if let Some(stored) = point.get::<Option<EpisodeRecorder>>("trace")?.flatten()
        && let Some(mut trace) = world.get_mut::<CoachTrace>(instance)
    {
        trace.0 = stored;
    }
    Ok(())
}
