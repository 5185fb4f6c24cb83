//! The stage pipeline: order, ambiguities, instances, seeds and verdicts.

use bevy::ecs::schedule::{ScheduleLabel, SystemSet};
use bevy::prelude::*;
use coachnet::agent::state::{AgentMode, AgentState};
use coachnet::app::{add_agent, build_app};
use coachnet::config::Config;
use coachnet::env::{Action, Observation, ResetRequest};
use coachnet::episode::{Episode, EpisodeLog, EpisodeVerdict, ScenarioSource, StepCounters};
use coachnet::schedule::{Stage, Telemetry};
use coachnet::seed::training_scenario_seed;
use std::collections::HashSet;

use crate::support::{cartpole, instances, pipeline};

#[derive(Resource, Default)]
struct Trace(Vec<String>);

fn probe(name: &'static str) -> impl FnMut(ResMut<Trace>) {
    move |mut trace: ResMut<Trace>| trace.0.push(name.to_string())
}

fn training_app(config: &Config) -> App {
    build_app(
        &cartpole(4),
        pipeline(
            config.n_envs,
            ScenarioSource::Training {
                run_seed: config.seed,
            },
        ),
        |app, spec| {
            add_agent(app, AgentState::new(config, spec, AgentMode::Train)?);
            Ok(())
        },
    )
    .unwrap()
}

#[test]
fn stages_run_in_order_once_per_update() {
    let config = Config::resolve("smoke", &[]).unwrap();
    let mut app = training_app(&config);
    app.init_resource::<Trace>();
    let names = [
        "Act", "Actuate", "Physics", "Observe", "Score", "Judge", "Record", "Reset", "Learn",
    ];
    for (stage, name) in Stage::ORDER.iter().zip(names) {
        app.add_systems(Update, probe(name).in_set(*stage));
    }
    app.add_systems(Last, probe("Telemetry").in_set(Telemetry));
    app.update();
    app.update();
    let mut expected: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    expected.push("Telemetry".into());
    let trace = &app.world().resource::<Trace>().0;
    assert_eq!(trace.len(), 2 * expected.len());
    assert_eq!(trace[..expected.len()], expected[..]);
    assert_eq!(trace[expected.len()..], expected[..]);
}

#[test]
fn stage_sets_have_no_ambiguities() {
    let config = Config::resolve("smoke", &[]).unwrap();
    let mut app = training_app(&config);
    app.update();
    let world = app.world();
    let schedule = world
        .resource::<Schedules>()
        .get(Update.intern())
        .expect("Update schedule");
    let graph = schedule.graph();
    let mut ours = HashSet::new();
    for stage in Stage::ORDER {
        let systems = graph
            .systems_in_set(stage.intern())
            .unwrap_or_else(|e| panic!("{stage:?}: {e:?}"));
        // With an environment and a training agent, every stage holds systems.
        assert!(!systems.is_empty(), "{stage:?} is empty");
        ours.extend(systems.iter().copied());
    }
    let conflicts: Vec<_> = graph
        .conflicting_systems()
        .iter()
        .filter(|(a, b, _)| ours.contains(a) || ours.contains(b))
        .map(|(a, b, c)| {
            (
                graph.get_node_name(&bevy::ecs::schedule::NodeId::System(*a)),
                graph.get_node_name(&bevy::ecs::schedule::NodeId::System(*b)),
                c.len(),
            )
        })
        .collect();
    assert!(conflicts.is_empty(), "ambiguous pairs: {conflicts:#?}");
}

#[test]
fn instances_reset_on_their_own_with_their_own_seeds() {
    let mut app = build_app(
        &cartpole(4),
        pipeline(3, ScenarioSource::Training { run_seed: 5 }),
        |_, _| Ok(()),
    )
    .unwrap();
    // First update: every instance is set up from its first seed.
    app.update();
    let entities = instances(&mut app);
    for (index, &e) in entities.iter().enumerate() {
        let episode = app.world().get::<Episode>(e).unwrap();
        assert_eq!(episode.seed, training_scenario_seed(5, index, 0));
        assert!(!app.world().get::<ResetRequest>(e).unwrap().is_pending());
    }
    let initial: Vec<Vec<f32>> = entities
        .iter()
        .map(|&e| app.world().get::<Observation>(e).unwrap().0.clone())
        .collect();
    assert_ne!(
        initial[0], initial[1],
        "different seeds, different initial states"
    );
    // Push instance 0 hard so that it fails first; the others get no force.
    let mut steps = 0;
    loop {
        app.world_mut().get_mut::<Action>(entities[0]).unwrap().0[0] = 1.0;
        app.update();
        steps += 1;
        let counter0 = app.world().get::<Episode>(entities[0]).unwrap().counter;
        if counter0 == 1 {
            break;
        }
        assert!(
            steps < 200,
            "a full push fails CartPole well within 200 steps"
        );
    }
    let e0 = app.world().get::<Episode>(entities[0]).unwrap();
    assert_eq!(e0.seed, training_scenario_seed(5, 0, 1));
    assert_eq!(e0.step, 0);
    let others_counters: Vec<u64> = entities[1..]
        .iter()
        .map(|&e| app.world().get::<Episode>(e).unwrap().counter)
        .collect();
    let others_steps: Vec<u32> = entities[1..]
        .iter()
        .map(|&e| app.world().get::<Episode>(e).unwrap().step)
        .collect();
    // The unpushed poles take longer to fall than the pushed one.
    assert!(
        others_counters.iter().all(|&c| c == 0),
        "{others_counters:?}"
    );
    assert!(
        others_steps.iter().all(|&s| s as usize == steps),
        "{others_steps:?} vs {steps}"
    );
    let counters = *app.world().resource::<StepCounters>();
    assert_eq!(counters.env_steps_total, 3 * steps as u64);
    let log = &app.world().resource::<EpisodeLog>().finished;
    assert_eq!(log.len(), 1);
    assert_eq!(log[0].instance, 0);
    assert!(log[0].failed());
    assert_eq!(log[0].length as usize, steps);
}

#[test]
fn instances_do_not_affect_each_other() {
    // The same scenario with one instance and with four: identical trajectories.
    fn run(n_envs: usize) -> Vec<Vec<f32>> {
        let seeds = vec![77u64; n_envs];
        let mut app = build_app(
            &cartpole(4),
            pipeline(n_envs, ScenarioSource::Seeds(seeds.into())),
            |_, _| Ok(()),
        )
        .unwrap();
        app.update();
        let entities = instances(&mut app);
        let mut trace = Vec::new();
        for k in 0..40 {
            for (i, &e) in entities.iter().enumerate() {
                let force = if i == 0 { (k as f32 * 0.3).sin() } else { -1.0 };
                app.world_mut().get_mut::<Action>(e).unwrap().0[0] = force;
            }
            app.update();
            trace.push(
                app.world()
                    .get::<Observation>(entities[0])
                    .unwrap()
                    .0
                    .clone(),
            );
        }
        trace
    }
    assert_eq!(run(1), run(4));
}

#[test]
fn vmc_sends_one_accepting_verdict_per_episode_after_the_prefix() {
    let mut app = build_app(
        &cartpole(4),
        pipeline(2, ScenarioSource::Training { run_seed: 3 }),
        |_, _| Ok(()),
    )
    .unwrap();
    app.update();
    let entities = instances(&mut app);
    let mut verdicts = Vec::new();
    let mut cursor = app
        .world_mut()
        .resource_mut::<Messages<EpisodeVerdict>>()
        .get_cursor();
    for _ in 0..300 {
        app.world_mut().get_mut::<Action>(entities[0]).unwrap().0[0] = 1.0;
        app.update();
        let messages = app.world().resource::<Messages<EpisodeVerdict>>();
        verdicts.extend(cursor.read(messages).cloned());
    }
    let log = app.world().resource::<EpisodeLog>();
    let finished = log.finished.len();
    assert!(finished >= 2);
    assert!(
        verdicts
            .iter()
            .all(|v| v.accepted && v.acceptance_probability == 1.0)
    );
    assert!(verdicts.iter().all(|v| v.episode_step == 5));
    // One verdict per episode that reached its prefix: every finished one, plus those running.
    let running = entities.len();
    assert!(verdicts.len() >= finished && verdicts.len() <= finished + running);
    let mut seen = HashSet::new();
    assert!(
        verdicts.iter().all(|v| seen.insert(v.scenario_seed)),
        "one verdict per episode"
    );
    let counters = *app.world().resource::<StepCounters>();
    assert_eq!(counters.episodes_rejected, 0);
    assert!(counters.env_steps_accepted <= counters.env_steps_total);
    assert!(counters.env_steps_total - counters.env_steps_accepted <= 5 * 2);
}

/// An environment plugin whose spec names another environment than the one it is registered
/// as is refused when the App is built, naming both.
#[test]
fn an_environment_must_call_itself_what_it_is_registered_as() {
    use coachnet::env::Environment;
    use coachnet::envs::cartpole::CartPole;
    use coachnet::envs::plugin::EnvironmentPlugin;
    use coachnet::prelude::EnvFactory;
    let misnamed = EnvFactory::new(
        "my-cartpole",
        EnvironmentPlugin {
            env: CartPole::default(),
        },
    );
    assert_eq!(CartPole::default().spec().name, "cartpole");
    let built = build_app(
        &misnamed,
        pipeline(1, ScenarioSource::Training { run_seed: 1 }),
        |_, _| Ok(()),
    );
    let Err(err) = built else {
        panic!("a misnamed environment is an error");
    };
    let text = err.to_string();
    assert!(
        text.contains("my-cartpole") && text.contains("`cartpole`"),
        "{text}"
    );
}

/// `env.max_episode_steps` replaces the environment's step limit: each held-out episode ends
/// at the shorter of its own length and the limit, and one cut there is truncated, not failed.
#[test]
fn the_configs_step_limit_truncates_episodes_at_it() {
    use coachnet::env::PhysicsSettings;
    use coachnet::eval::evaluate;
    use coachnet::registry::EnvRegistry;
    let episodes = |overrides: &[&str]| {
        let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        let config = Config::resolve("smoke", &overrides).unwrap();
        let (config, env) = EnvRegistry::builtin().resolve(config).unwrap();
        let seeds: Vec<u64> = (0..24).collect();
        evaluate(
            &env,
            |spec, _| AgentState::new(&config, spec, AgentMode::Evaluate),
            &seeds,
            4,
            PhysicsSettings::from_config(&config.physics),
            None,
            None,
        )
        .unwrap()
    };
    let free = episodes(&[]);
    let mut lengths: Vec<u32> = free.iter().map(|e| e.length).collect();
    lengths.sort_unstable();
    let limit = lengths[lengths.len() / 2];
    let limited = episodes(&[&format!("env.max_episode_steps={limit}")]);
    let (mut cut, mut kept) = (0, 0);
    for (free, limited) in free.iter().zip(&limited) {
        assert_eq!(free.seed, limited.seed);
        assert_eq!(limited.length, free.length.min(limit), "seed {}", free.seed);
        assert_eq!(
            limited.failed(),
            free.failed() && free.length <= limit,
            "seed {}",
            free.seed
        );
        if free.length > limit {
            cut += 1;
        } else {
            kept += 1;
        }
    }
    assert!(cut > 0 && kept > 0, "{cut} cut, {kept} as they were");
    assert!(free.iter().any(|e| e.failed() && e.length > limit));
}

/// A training App of `preset` with `overrides`, resolved as a run resolves them, with `n_envs`
/// instances, after its first update (its worlds and bodies spawned).
fn started_app(preset: &str, overrides: &[&str], n_envs: usize) -> (Config, App) {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let config = Config::resolve(preset, &overrides).unwrap();
    let (config, env) = coachnet::registry::EnvRegistry::builtin()
        .resolve(config)
        .unwrap();
    let mut app = build_app(
        &env,
        pipeline(n_envs, ScenarioSource::Training { run_seed: 1 }),
        |app, spec| {
            add_agent(app, AgentState::new(&config, spec, AgentMode::Train)?);
            Ok(())
        },
    )
    .unwrap();
    app.update();
    (config, app)
}

/// `physics.solver_iterations` and `physics.ground_contact_frequency` reach every world the App
/// spawns, and without them the worlds keep the environment's iterations and rapier's ground.
#[test]
fn the_configs_physics_settings_reach_every_world() {
    use bevy_rapier3d::plugin::context::RapierContextSimulation;
    let worlds = |overrides: &[&str]| {
        let (config, mut app) = started_app("hopper", overrides, 3);
        let settings = config.physics.clone();
        let mut query = app.world_mut().query::<&RapierContextSimulation>();
        let found: Vec<(usize, f32)> = query
            .iter(app.world())
            .map(|s| {
                let p = &s.integration_parameters;
                (
                    p.num_solver_iterations,
                    p.static_contact_softness.natural_frequency,
                )
            })
            .collect();
        (settings, found)
    };
    let (_, plain) = worlds(&[]);
    assert_eq!(plain.len(), 3);
    let default_ground = bevy_rapier3d::rapier::dynamics::IntegrationParameters::default()
        .static_contact_softness
        .natural_frequency;
    assert!(plain.iter().all(|&w| w == (4, default_ground)), "{plain:?}");
    let (settings, set) = worlds(&[
        "physics.solver_iterations=9",
        "physics.ground_contact_frequency=15.0",
    ]);
    assert_eq!(settings.solver_iterations, Some(9));
    assert_eq!(set.len(), 3);
    assert!(set.iter().all(|&w| w == (9, 15.0)), "{set:?}");
}

/// `env.friction_combine = "multiply"` puts Bullet's rule on every collider with a friction (each
/// body, the ground, the terrain), so that no pair falls back to the maximum; without it, every
/// one keeps the maximum.
#[test]
fn the_friction_rule_reaches_every_collider() {
    use bevy_rapier3d::prelude::{CoefficientCombineRule, Friction};
    let rules = |overrides: &[&str]| {
        let (_, mut app) = started_app("hopper-terrain", overrides, 2);
        let mut query = app.world_mut().query::<&Friction>();
        query
            .iter(app.world())
            .map(|f| f.combine_rule)
            .collect::<Vec<_>>()
    };
    let plain = rules(&[]);
    // Two instances: 4 bodies and 6 terrain blocks each, and the ground of each world.
    assert_eq!(plain.len(), 2 * (4 + 6 + 1), "{plain:?}");
    assert!(plain.iter().all(|&r| r == CoefficientCombineRule::Max));
    let multiplied = rules(&["env.friction_combine=multiply"]);
    assert_eq!(multiplied.len(), plain.len());
    assert!(
        multiplied
            .iter()
            .all(|&r| r == CoefficientCombineRule::Multiply)
    );
}
