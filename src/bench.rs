//! The throughput benchmark: the whole ECS pipeline with random actions.
//!
//! `coachnet bench --env <name> --n-envs <N> --steps <S>` steps N instances with uniformly
//! random actions (resets included) through every stage, and reports environment steps per
//! second, simulated seconds per wall second, the wall time of each stage, and rapier's own
//! timers summed over all substeps.

use bevy::prelude::*;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};
use std::time::Instant;

use crate::app::build_app;
use crate::env::{Action, EnvInstance, EnvSpec, PhysicsSettings, ResetRequest};
use crate::envs::factory::EnvFactory;
use crate::episode::{Episode, PipelineSettings, ScenarioSource, StepCounters, is_running};
use crate::error::Result;
use crate::physics::worlds::RapierTimers;
use crate::pipeline::plugin::CoachNetPlugin;
use crate::sampler::AcceptanceRule;
use crate::schedule::Stage;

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

/// Wall-clock marks between stages.
#[derive(Resource, Default)]
struct StageClock {
    marks: Vec<Instant>,
    totals: Vec<f64>,
}

fn mark<const K: usize>(mut clock: ResMut<StageClock>) {
    let now = Instant::now();
    if K == 0 {
        clock.marks.clear();
    }
    clock.marks.push(now);
    if K == Stage::ORDER.len() {
        let n = clock.marks.len();
        if clock.totals.len() < n - 1 {
            clock.totals.resize(n - 1, 0.0);
        }
        for i in 1..n {
            let dt = (clock.marks[i] - clock.marks[i - 1]).as_secs_f64();
            clock.totals[i - 1] += dt;
        }
    }
}

fn add_stage_clock(app: &mut App) {
    app.init_resource::<StageClock>();
    let s = Stage::ORDER;
    app.add_systems(Update, mark::<0>.before(s[0]));
    app.add_systems(Update, mark::<1>.after(s[0]).before(s[1]));
    app.add_systems(Update, mark::<2>.after(s[1]).before(s[2]));
    app.add_systems(Update, mark::<3>.after(s[2]).before(s[3]));
    app.add_systems(Update, mark::<4>.after(s[3]).before(s[4]));
    app.add_systems(Update, mark::<5>.after(s[4]).before(s[5]));
    app.add_systems(Update, mark::<6>.after(s[5]).before(s[6]));
    app.add_systems(Update, mark::<7>.after(s[6]).before(s[7]));
    app.add_systems(Update, mark::<8>.after(s[7]).before(s[8]));
    app.add_systems(Update, mark::<9>.after(s[8]));
}

/// Runs the benchmark: `steps` environment steps (rounded up to whole control steps of all
/// instances) after a warm-up of 200 control steps. With `physics.counters`, rapier's timers are
/// recorded too (they cost time of their own, so leave them off for headline figures).
pub fn run(
    env: &EnvFactory,
    n_envs: usize,
    steps: u64,
    physics: PhysicsSettings,
    seed: u64,
) -> Result<BenchReport> {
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
    add_stage_clock(&mut app);
    for _ in 0..200 {
        app.update();
    }
    *app.world_mut().resource_mut::<RapierTimers>() = RapierTimers::default();
    app.world_mut().resource_mut::<StageClock>().totals.clear();
    let start = *app.world().resource::<StepCounters>();
    let updates = steps.div_ceil(n_envs as u64);
    let started = Instant::now();
    for _ in 0..updates {
        app.update();
    }
    let wall = started.elapsed().as_secs_f64();
    let end = *app.world().resource::<StepCounters>();
    let env_steps = end.env_steps_total - start.env_steps_total;
    let clock = app.world().resource::<StageClock>();
    let names = [
        "Act", "Actuate", "Physics", "Observe", "Score", "Judge", "Record", "Reset", "Learn",
    ];
    let mut stage_share: Vec<(String, f64)> = names
        .iter()
        .zip(&clock.totals)
        .map(|(n, t)| (n.to_string(), t / wall))
        .collect();
    let staged: f64 = clock.totals.iter().sum();
    stage_share.push(("rest of the frame".into(), (wall - staged).max(0.0) / wall));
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
