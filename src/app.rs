//! Building headless Apps: the environment, the pipeline and (optionally) an agent.

use bevy::app::TaskPoolPlugin;
use bevy::prelude::*;
use bevy::time::TimePlugin;

use crate::agent::plugin::AgentPlugin;
use crate::agent::state::{Agent, AgentState};
use crate::coach::predictor::Coach;
use crate::coach_ecs::plugin::CoachPlugin;
use crate::coach_ecs::state::{CoachResource, CoachSettings, ScoreSource};
use crate::env::EnvSpec;
use crate::envs::factory::EnvFactory;
use crate::error::{Error, Result};
use crate::pipeline::plugin::CoachNetPlugin;

/// A headless App: task pools, time, the environment, the pipeline, and whatever `setup` adds
/// knowing the environment's spec (an [`AgentPlugin`], CoachNet;
/// nothing for physics-only Apps). Finished and cleaned up, so each `app.update()` is one
/// control step.
pub fn build_app(
    env: &EnvFactory,
    pipeline: CoachNetPlugin,
    setup: impl FnOnce(&mut App, &EnvSpec) -> Result<()>,
) -> Result<App> {
    let mut app = App::new();
    app.add_plugins((TaskPoolPlugin::default(), TimePlugin));
    // bevy_rapier runs Bevy's transform propagation inside its sync set, so TransformPlugin (a
    // second propagation every frame) is left out; the propagation reads this resource.
    app.init_resource::<bevy::transform::StaticTransformOptimizations>();
    env.install(&mut app);
    let spec = app
        .world()
        .get_resource::<EnvSpec>()
        .cloned()
        .ok_or_else(|| {
            Error::InvalidConfig(format!(
                "environment `{}` did not insert an EnvSpec: its plugin must insert one in `build`",
                env.name()
            ))
        })?;
    if spec.name != env.name() {
        return Err(Error::InvalidConfig(format!(
            "environment registered as `{}` calls itself `{}` in its EnvSpec; give both the \
             same name (configs and checkpoints find environments by it)",
            env.name(),
            spec.name
        )));
    }
    app.add_plugins(pipeline);
    setup(&mut app, &spec)?;
    app.finish();
    app.cleanup();
    Ok(app)
}

/// Adds a PPO agent to an App being built: its state as the [`Agent`] resource and its systems.
pub fn add_agent(app: &mut App, state: AgentState) {
    let plugin = AgentPlugin { mode: state.mode };
    app.insert_resource(Agent::new(state)).add_plugins(plugin);
}

/// Adds CoachNet to an App being built: its predictors and data as the [`CoachResource`], and
/// its systems (`settings` says what they do, `scores` where prefix scores come from).
pub fn add_coach(
    app: &mut App,
    coach: Coach,
    settings: CoachSettings,
    scores: Option<ScoreSource>,
) {
    app.insert_resource(CoachResource::new(coach))
        .add_plugins(CoachPlugin { settings, scores });
}
