//! [`AgentPlugin`]: the PPO agent's systems in the stage sets, and nothing else but wiring.

use bevy::prelude::*;

use crate::agent::state::{AgentMode, LearnerFault, UpdateLog};
use crate::agent::{act, learn, record, resume};
use crate::resume_part::RegisterResumePart;
use crate::schedule::{RecordSet, Stage};

/// Adds the agent's systems: acting in Act, transition recording in Record and PPO in Learn
/// (the last two only in [`AgentMode::Train`]). The [`Agent`](crate::agent::state::Agent)
/// resource they work on is inserted by whoever builds the App, since it is built from a config
/// or a checkpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AgentPlugin {
    /// What the agent does in this App.
    pub mode: AgentMode,
}

impl Plugin for AgentPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<UpdateLog>()
            .init_resource::<LearnerFault>()
            .add_systems(Startup, act::attach_policy_steps)
            .add_systems(Update, act::act.in_set(Stage::Act));
        if self.mode == AgentMode::Train {
            app.add_systems(
                Update,
                record::record_transitions.in_set(RecordSet::Transitions),
            )
            .add_systems(Update, learn::learn.in_set(Stage::Learn))
            .register_resume_part(resume::part());
        }
    }
}
