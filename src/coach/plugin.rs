//! [`CoachPlugin`]: CoachNet's systems in the stage sets, and nothing else but wiring.

use bevy::prelude::*;

use crate::coach::Coach;
use crate::plugin::{RecordSet, Stage};
use crate::systems::coach::{
    CoachLog, CoachResource, CoachSettings, ScoreSource, advance_mu, attach_traces, finetune,
    score_prefixes, store_episodes, trace_states,
};
use crate::systems::episodes::advance_episodes;
use crate::systems::judge::judge_episodes;

/// CoachNet in the pipeline: traces states in Score, scores prefixes (when `scores` is set),
/// records finished episodes in Record, moves `mu` in Judge, fine-tunes in Learn. Needs an
/// [`AgentPlugin`](crate::agent::AgentPlugin) (phi is the agent's age; the state is the
/// observation the policy acted on).
pub struct CoachPlugin {
    /// The predictors and data, moved into the App on build.
    pub coach: std::sync::Mutex<Option<Coach>>,
    /// Run settings.
    pub settings: CoachSettings,
    /// Where prefix scores come from; `None` when no episode is scored (VMC, stage 1).
    pub scores: Option<ScoreSource>,
}

impl Plugin for CoachPlugin {
    fn build(&self, app: &mut App) {
        let coach = self
            .coach
            .lock()
            .expect("coach plugin lock")
            .take()
            .expect("CoachPlugin is built once");
        app.insert_resource(CoachResource(bevy::platform::cell::SyncCell::new(coach)))
            .insert_resource(self.settings.clone())
            .init_resource::<CoachLog>()
            .add_systems(Startup, attach_traces)
            .add_systems(
                Update,
                trace_states.in_set(Stage::Score).after(advance_episodes),
            )
            .add_systems(
                Update,
                advance_mu.in_set(Stage::Judge).before(judge_episodes),
            )
            .add_systems(Update, store_episodes.in_set(RecordSet::Transitions))
            .add_systems(Update, finetune.in_set(Stage::Learn));
        if let Some(source) = self.scores {
            app.insert_resource(source).add_systems(
                Update,
                score_prefixes.in_set(Stage::Score).after(trace_states),
            );
        }
    }
}
