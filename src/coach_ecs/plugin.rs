//! [`CoachPlugin`]: CoachNet's systems in the stage sets, and nothing else but wiring.

use bevy::prelude::*;

use crate::coach_ecs::resume;
use crate::coach_ecs::state::{CoachLog, CoachSettings, FinetuneClock, ScoreSource};
use crate::coach_ecs::systems::{
    attach_traces, finetune, score_prefixes, store_episodes, trace_states,
};
use crate::pipeline::episodes::advance_episodes;
use crate::resume_part::RegisterResumePart;
use crate::schedule::{RecordSet, Stage};

/// CoachNet in the pipeline: traces states in Score, scores prefixes (when `scores` is set),
/// records finished episodes in Record, moves `mu` in Judge, fine-tunes in Learn. Needs an
/// [`AgentPlugin`](crate::agent::plugin::AgentPlugin) (phi is the agent's age; the state is the
/// observation the policy acted on) and a
/// [`CoachResource`](crate::coach_ecs::state::CoachResource), which whoever builds the App
/// inserts, since it comes from a config or a checkpoint.
#[derive(Debug, Clone)]
pub struct CoachPlugin {
    /// Run settings.
    pub settings: CoachSettings,
    /// Where prefix scores come from; `None` when no episode is scored (VMC, stage 1).
    pub scores: Option<ScoreSource>,
}

impl Plugin for CoachPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(self.settings.clone())
            .init_resource::<CoachLog>()
            .init_resource::<FinetuneClock>()
            .add_systems(Startup, attach_traces)
            .add_systems(
                Update,
                trace_states.in_set(Stage::Score).after(advance_episodes),
            )
            .add_systems(Update, store_episodes.in_set(RecordSet::Transitions))
            .add_systems(Update, finetune.in_set(Stage::Learn))
            .register_resume_part(resume::part());
        if let Some(source) = self.scores {
            app.insert_resource(source).add_systems(
                Update,
                score_prefixes.in_set(Stage::Score).after(trace_states),
            );
        }
    }
}
