//! What every job of an experiment reads alike: the environment's spec, Table 1's held-out seeds,
//! and each run's place in the Rerun recording.

use crate::config::{Arm, Config};
use crate::env::EnvSpec;
use crate::envs::factory::EnvFactory;
use crate::error::{Error, Result};

/// The spec of an environment (built in a throw-away App).
pub fn env_spec(env: &EnvFactory) -> Result<EnvSpec> {
    let mut app = bevy::app::App::new();
    env.install(&mut app);
    app.world()
        .get_resource::<EnvSpec>()
        .cloned()
        .ok_or_else(|| {
            Error::InvalidConfig(format!("environment `{}` inserts no EnvSpec", env.name()))
        })
}

/// Seeds of the coach evaluation: held out from training and from the per-checkpoint
/// evaluation (which uses `eval.seed_start ..`).
pub fn coach_eval_seeds(config: &Config) -> Vec<u64> {
    let start = config.eval.seed_start + 500_000;
    (start..start + config.experiment.coach_eval_episodes as u64).collect()
}

/// The entity-path prefix of one run of an experiment in its Rerun recording.
pub fn telemetry_root(seed: u64, stage: &str) -> String {
    format!("seed-{seed}/{stage}/")
}

/// Every run's entity-path prefix in an experiment over `seeds` and `arms`, in the order they
/// run.
pub fn telemetry_roots(seeds: &[u64], arms: &[Arm]) -> Vec<String> {
    seeds
        .iter()
        .flat_map(|&seed| {
            std::iter::once(telemetry_root(seed, "stage1"))
                .chain(arms.iter().map(move |arm| telemetry_root(seed, arm.name())))
        })
        .collect()
}
