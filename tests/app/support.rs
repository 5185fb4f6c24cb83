//! Helpers shared by the integration tests.

use bevy::prelude::*;
use coachnet::env::EnvFactory;
use coachnet::env::cartpole::CartPolePlugin;
use coachnet::physics::PhysicsSettings;
use coachnet::pipeline::{PipelineSettings, ScenarioSource};
use coachnet::plugin::CoachNetPlugin;
use coachnet::sampler::AcceptanceRule;
use std::path::PathBuf;

/// A CoachNetPlugin with always-accept sampling.
pub fn pipeline(n_envs: usize, scenarios: ScenarioSource) -> CoachNetPlugin {
    pipeline_with(n_envs, scenarios, PhysicsSettings::default())
}

/// The same with given physics settings.
pub fn pipeline_with(
    n_envs: usize,
    scenarios: ScenarioSource,
    physics: PhysicsSettings,
) -> CoachNetPlugin {
    CoachNetPlugin {
        settings: PipelineSettings {
            n_envs,
            prefix_len: 5,
            judge_seed: 9,
            physics,
        },
        scenarios,
        rule: AcceptanceRule::AlwaysAccept,
    }
}

/// The CartPole factory with a given substep count.
pub fn cartpole(substeps: usize) -> EnvFactory {
    EnvFactory::new("cartpole", CartPolePlugin { substeps })
}

/// A fresh empty directory under the system temp dir.
pub fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "coachnet-test-{tag}-{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Instance entities sorted by index.
pub fn instances(app: &mut App) -> Vec<Entity> {
    let mut q = app
        .world_mut()
        .query::<(Entity, &coachnet::env::EnvInstance)>();
    let mut rows: Vec<_> = q.iter(app.world()).map(|(e, i)| (i.index, e)).collect();
    rows.sort();
    rows.into_iter().map(|(_, e)| e).collect()
}
