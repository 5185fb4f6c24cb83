//! The throughput benchmark: the whole ECS pipeline with random actions.
//!
//! `coachnet bench --env <name> --n-envs <N> --steps <S>` steps N instances with uniformly
//! random actions (resets included) through every stage, and reports environment steps per
//! second, simulated seconds per wall second, the wall time of each stage, and rapier's own
//! timers summed over all substeps.
//!
//! `coachnet bench --config <preset> --steps <S>` trains the preset from scratch for S steps, as
//! `coachnet train` does, and reports end-to-end environment steps per second and where the
//! time went: simulation, inference, learner updates and bookkeeping.

use bevy::prelude::*;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};
use std::time::Instant;

use crate::app::build_app;
use crate::config::Config;
use crate::env::{Action, EnvInstance, EnvSpec, PhysicsSettings, ResetRequest};
use crate::envs::factory::EnvFactory;
use crate::episode::{Episode, PipelineSettings, ScenarioSource, StepCounters, is_running};
use crate::error::{Error, Result};
use crate::physics::worlds::RapierTimers;
use crate::pipeline::clock::{StageClock, StageSeconds, TimeBreakdown};
use crate::pipeline::plugin::CoachNetPlugin;
use crate::sampler::AcceptanceRule;
use crate::schedule::Stage;
use crate::train::TrainOptions;

/// What the benchmark measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BenchReport {
    /// Environment.
    pub env: String,
    /// Instances.
    pub n_envs: usize,
    /// World layout (`separate`, `shared`).
    pub worlds: String,
    /// Physics threads.
    pub threads: usize,
    /// Environment steps timed.
    pub env_steps: u64,
    /// Episodes that ended during the timed part.
    pub episodes: u64,
    /// Wall seconds of the timed part.
    pub wall_seconds: f64,
    /// Aggregate environment steps per wall second.
    pub env_steps_per_second: f64,
    /// Simulated seconds per wall second (env steps/s times the control period).
    pub sim_seconds_per_second: f64,
    /// Share of the wall time in each stage, in pipeline order, plus the rest of the frame.
    pub stage_share: Vec<(String, f64)>,
    /// Rapier's timers, seconds per control step of one instance.
    pub rapier_seconds_per_env_step: RapierBreakdown,
}

/// Rapier's timers per environment step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct RapierBreakdown {
    /// Whole rapier step.
    pub step: f64,
    /// Collision detection.
    pub collision_detection: f64,
    /// Solver (constraints, multibody dynamics, integration).
    pub solver: f64,
    /// Island construction.
    pub islands: f64,
    /// Body updates.
    pub update: f64,
}

#[derive(Resource)]
struct RandomActions(Xoshiro256PlusPlus);

fn random_actions(
    mut rng: ResMut<RandomActions>,
    mut instances: Query<(&EnvInstance, &Episode, &ResetRequest, &mut Action)>,
) {
    let mut rows: Vec<_> = instances.iter_mut().collect();
    rows.sort_by_key(|r| r.0.index);
    for (_, episode, reset, mut action) in rows {
        let running = is_running(episode, reset);
        for a in action.0.iter_mut() {
            *a = if running {
                rng.0.random_range(-1.0..=1.0)
            } else {
                0.0
            };
        }
    }
}

/// Runs the benchmark: `steps` environment steps (rounded up to whole control steps of all
/// instances) after a warm-up of 200 control steps. With `physics.counters`, rapier's timers are
/// recorded too (they cost time of their own, so leave them off for headline figures). They
/// exist only in a build with the `physics-profiler` feature, and asking for them in another is
/// an error rather than a report of zeros.
pub fn run(
    env: &EnvFactory,
    n_envs: usize,
    steps: u64,
    physics: PhysicsSettings,
    seed: u64,
) -> Result<BenchReport> {
    if physics.counters && !cfg!(feature = "physics-profiler") {
        return Err(Error::Physics(
            "rapier's per-stage timers (`coachnet bench --profile`, `PhysicsSettings::counters`) \
             are not in this build: build it with `cargo build --release --features \
             physics-profiler`"
                .into(),
        ));
    }
    let pipeline = CoachNetPlugin {
        settings: PipelineSettings {
            n_envs,
            prefix_len: 5,
            judge_seed: seed,
            physics,
        },
        scenarios: ScenarioSource::Training { run_seed: seed },
        rule: AcceptanceRule::AlwaysAccept,
    };
    let mut spec: Option<EnvSpec> = None;
    let mut app = build_app(env, pipeline, |_, s| {
        spec = Some(s.clone());
        Ok(())
    })?;
    let spec = spec.expect("spec");
    app.insert_resource(RandomActions(Xoshiro256PlusPlus::seed_from_u64(seed)))
        .add_systems(Update, random_actions.in_set(Stage::Act));
    for _ in 0..200 {
        app.update();
    }
    *app.world_mut().resource_mut::<RapierTimers>() = RapierTimers::default();
    app.world_mut().resource_mut::<StageClock>().reset();
    let start = *app.world().resource::<StepCounters>();
    let updates = steps.div_ceil(n_envs as u64);
    let started = Instant::now();
    for _ in 0..updates {
        app.update();
    }
    let wall = started.elapsed().as_secs_f64();
    let end = *app.world().resource::<StepCounters>();
    let env_steps = end.env_steps_total - start.env_steps_total;
    let stages = app.world().resource::<StageClock>().seconds();
    let mut stage_share: Vec<(String, f64)> = stages
        .named()
        .iter()
        .map(|(n, t)| (n.to_string(), t / wall))
        .collect();
    stage_share.push((
        "rest of the frame".into(),
        (wall - stages.total()).max(0.0) / wall,
    ));
    let timers = *app.world().resource::<RapierTimers>();
    let per = |x: f64| x / env_steps.max(1) as f64;
    let eps = env_steps as f64 / wall;
    Ok(BenchReport {
        env: spec.name.clone(),
        n_envs,
        worlds: format!("{:?}", physics.layout).to_lowercase(),
        threads: physics.threads,
        env_steps,
        episodes: end.episodes_finished - start.episodes_finished,
        wall_seconds: wall,
        env_steps_per_second: eps,
        sim_seconds_per_second: eps * spec.control_dt as f64,
        stage_share,
        rapier_seconds_per_env_step: RapierBreakdown {
            step: per(timers.step),
            collision_detection: per(timers.collision_detection),
            solver: per(timers.solver),
            islands: per(timers.islands),
            update: per(timers.update),
        },
    })
}

/// What a timed training run measured (`coachnet bench --config <preset>`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainBenchReport {
    /// Environment.
    pub env: String,
    /// Instances.
    pub n_envs: usize,
    /// Physics threads.
    pub physics_threads: usize,
    /// Learner threads.
    pub learner_threads: usize,
    /// Environment steps trained.
    pub env_steps: u64,
    /// PPO updates.
    pub updates: u64,
    /// Wall seconds of training (the final checkpoint and its evaluation excluded).
    pub wall_seconds: f64,
    /// Environment steps per wall second, end to end.
    pub env_steps_per_second: f64,
    /// Simulation, inference, updates and bookkeeping, in seconds.
    pub breakdown: TimeBreakdown,
    /// Environment steps per second of simulation alone (actuation, physics, observation): the
    /// end-to-end rate if inference, updates and bookkeeping took no time, so the most that
    /// work on the learner could give without touching the physics.
    pub simulation_only_steps_per_second: f64,
    /// Seconds per stage.
    pub stage_seconds: StageSeconds,
}

impl TrainBenchReport {
    /// `part` of the wall time, as a share.
    pub fn share(&self, part: f64) -> f64 {
        part / self.wall_seconds.max(1e-9)
    }
}

/// Trains `config` from scratch for `steps` environment steps in a scratch directory (removed
/// afterwards) exactly as `coachnet train` would, and reports its throughput and where the time
/// went. The held-out evaluation at the end is cut to one episode: it is not timed.
pub fn train(config: &Config, env: &EnvFactory, steps: u64) -> Result<TrainBenchReport> {
    let mut config = config.clone();
    config.total_steps = steps;
    config.checkpoint.every_steps = 0;
    config.eval.episodes = 1;
    let scratch = tempfile::tempdir().map_err(|e| Error::io(std::env::temp_dir(), e))?;
    let run_dir = scratch.path().join("run");
    let summary = crate::train::train(&config, env, &run_dir, &TrainOptions { progress: false })?;
    Ok(TrainBenchReport {
        env: summary.env,
        n_envs: config.n_envs,
        physics_threads: config.physics.threads,
        learner_threads: config.ppo.learner_threads,
        env_steps: summary.env_steps_total,
        updates: summary.updates,
        wall_seconds: summary.wall_seconds,
        env_steps_per_second: summary.env_steps_per_second,
        breakdown: summary.time_breakdown,
        simulation_only_steps_per_second: summary.env_steps_total as f64
            / summary.time_breakdown.simulation.max(1e-9),
        stage_seconds: summary.stage_seconds,
    })
}
