//! Building headless Apps: the environment, the pipeline and (optionally) an agent.

use bevy::app::TaskPoolPlugin;
use bevy::prelude::*;
use bevy::time::TimePlugin;

use crate::env::{EnvFactory, EnvSpec};
use crate::error::Result;
use crate::plugin::CoachNetPlugin;

/// A headless App: task pools, time, the environment, the pipeline, and whatever `setup` adds
/// knowing the environment's spec (an [`AgentPlugin`](crate::agent::AgentPlugin), CoachNet;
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
        .unwrap_or_else(|| panic!("environment `{}` did not insert an EnvSpec", env.name()));
    app.add_plugins(pipeline);
    setup(&mut app, &spec)?;
    app.finish();
    app.cleanup();
    Ok(app)
}
