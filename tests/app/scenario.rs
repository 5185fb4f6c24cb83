//! Scenario families of the locomotion tasks in a running App: the same seed gives the same
//! terrain, pushes and episode; terrain lives in its instance's world only; the height scan reads
//! the colliders that are there; and with every family off a run is what it was without them.

use bevy::prelude::*;
use bevy_rapier3d::plugin::context::{RapierContextColliders, RapierContextEntityLink};
use coachnet::app::build_app;
use coachnet::config::{Config, PRESETS, ScenarioSection, WorldLayout};
use coachnet::env::{Action, InstanceWorld, Observation, PhysicsSettings, ScenarioMarks};
use coachnet::envs::factory::EnvFactory;
use coachnet::envs::locomotion::env::{Locomotion, Robot};
use coachnet::envs::locomotion::robot::builtin_robot;
use coachnet::envs::locomotion::scenario_config::ScenarioConfig;
use coachnet::envs::systems::{InstanceState, with_instance};
use coachnet::episode::{Episode, EpisodeLog, FinishedEpisode, ScenarioSource};
use coachnet::registry::EnvRegistry;
use coachnet::train::{TrainOptions, train};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use std::collections::VecDeque;

use crate::support::{instances, pipeline_with, temp_dir};

const SEPARATE: PhysicsSettings = PhysicsSettings {
    layout: WorldLayout::Separate,
    threads: 1,
    counters: false,
};

fn hopper(scenario: ScenarioConfig) -> EnvFactory {
    let config = Config {
        scenario: ScenarioSection::of(&scenario),
        ..Config::default()
    };
    EnvRegistry::builtin()
        .get("hopper")
        .unwrap()
        .configured(&config)
        .unwrap()
}

fn every_family() -> ScenarioConfig {
    let mut scenario = ScenarioConfig::default();
    scenario.terrain.enabled = true;
    scenario.terrain.hard_share = 0.5;
    scenario.push.enabled = true;
    scenario.push.step = [5, 40];
    scenario.init.enabled = true;
    scenario.dynamics.enabled = true;
    scenario.dynamics.observe = true;
    scenario
}

/// One finished episode with the terrain it ran on, the pushes it took and its first observation.
type Seen = (
    FinishedEpisode,
    Vec<(Vec3, Vec3)>,
    Vec<(u32, Vec3)>,
    Vec<f32>,
);

/// Runs `seeds` one after another on one instance, actions a function of (scenario, step).
fn run_seeds(scenario: ScenarioConfig, seeds: &[u64]) -> Vec<Seen> {
    let mut app = build_app(
        &hopper(scenario),
        pipeline_with(
            1,
            ScenarioSource::Seeds(VecDeque::from(seeds.to_vec())),
            SEPARATE,
        ),
        |_, _| Ok(()),
    )
    .unwrap();
    app.update();
    let e = instances(&mut app)[0];
    let (mut boxes, mut pushes, mut first) = (Vec::new(), Vec::new(), Vec::new());
    let mut seen = Vec::new();
    for _ in 0..5000 {
        let episode = app.world().get::<Episode>(e).unwrap().clone();
        if !episode.active {
            break;
        }
        if episode.step == 0 {
            boxes = app.world().get::<ScenarioMarks>(e).unwrap().boxes.clone();
            first = app.world().get::<Observation>(e).unwrap().0.clone();
            pushes.clear();
        }
        let mut rng =
            Xoshiro256PlusPlus::seed_from_u64(episode.seed * 10_000 + episode.step as u64);
        for a in app.world_mut().get_mut::<Action>(e).unwrap().0.iter_mut() {
            *a = rng.random_range(-0.5..=0.5);
        }
        app.update();
        let marks = app.world().get::<ScenarioMarks>(e).unwrap();
        pushes.extend(marks.pushes.iter().map(|&(_, j)| (episode.step, j)));
        let log = &app.world().resource::<EpisodeLog>().finished;
        if log.len() > seen.len() {
            seen.push((
                log[seen.len()].clone(),
                boxes.clone(),
                pushes.clone(),
                first.clone(),
            ));
        }
    }
    seen
}

#[test]
fn a_scenario_seed_gives_the_same_terrain_pushes_and_episode_every_time() {
    let seen = run_seeds(every_family(), &[21, 22, 21]);
    assert_eq!(seen.len(), 3, "{seen:?}");
    let (first, again, other) = (&seen[0], &seen[2], &seen[1]);
    assert_eq!(first.0.seed, again.0.seed);
    assert_eq!(first.1.len(), 6, "six terrain blocks");
    assert_eq!(first.1, again.1, "the same terrain");
    assert_eq!(first.2, again.2, "the same pushes at the same steps");
    assert_eq!(
        (first.0.length, first.0.episode_return.to_bits()),
        (again.0.length, again.0.episode_return.to_bits()),
        "the same episode, bit for bit, after another one"
    );
    assert_ne!(first.1, other.1, "another seed, another terrain");
    // Pushes were drawn at steps 5..=40; an episode that lasts past 40 steps took them all.
    if first.0.length > 41 {
        assert!(!first.2.is_empty(), "{first:?}");
    }
    // The same seed in a fresh App gives the same episode as well.
    let fresh = run_seeds(every_family(), &[21]);
    assert_eq!(fresh[0].1, first.1);
    assert_eq!(
        fresh[0].0.episode_return.to_bits(),
        first.0.episode_return.to_bits()
    );
}

/// `coachnet scenarios` writes `Locomotion::scenario_record`: what a reset on that seed set in a
/// running App, read back from the App itself: the terrain boxes placed in the world, the pushes
/// the torso took, and the joint positions of the first observation.
#[test]
fn a_scenario_record_is_what_the_reset_of_its_seed_set() {
    use coachnet::envs::locomotion::measure::scaled_position;
    let config = every_family();
    let env = Locomotion::with_scenario(builtin_robot("hopper").unwrap(), config.clone());
    let mut pushes_taken = 0;
    for (seen, seed) in run_seeds(config, &[21, 34]).iter().zip([21, 34]) {
        let (episode, boxes, pushes, first) = seen;
        let record = env.scenario_record(seed);
        assert_eq!((episode.seed, record.seed), (seed, seed));
        let origin = Vec3::new(env.model.description.root_origin[0], 0.0, 0.0);
        let blocks = &record.draw.terrain.as_ref().unwrap().blocks;
        assert_eq!(blocks.len(), boxes.len());
        for (block, (centre, half)) in blocks.iter().zip(boxes) {
            let (c, h) = block.center_and_half_size();
            assert!(
                (origin + c - *centre).length() < 1e-5,
                "{block:?} at {centre}"
            );
            assert!((h - *half).length() < 1e-5, "{block:?}: {half}");
        }
        let taken: Vec<(u32, Vec3)> = record
            .draw
            .pushes
            .iter()
            .filter(|p| p.step < episode.length)
            .map(|p| (p.step, p.impulse))
            .collect();
        assert_eq!(&taken, pushes, "seed {seed}");
        pushes_taken += taken.len();
        let joints = &env.model.actuated;
        assert_eq!(record.joint_offsets.len(), joints.len());
        for (k, (q, j)) in record.joint_offsets.iter().zip(joints).enumerate() {
            let observed = first[8 + 2 * k];
            assert!(
                (scaled_position(*q, j.lower, j.upper) - observed).abs() < 1e-4,
                "seed {seed}, joint {k}: offset {q} rad, observed {observed}"
            );
        }
        assert_ne!(record.draw.torso_velocity, [0.0; 3]);
        assert_ne!(record.draw.dynamics.mass, 1.0);
    }
    assert!(
        pushes_taken > 0,
        "no push was taken: the comparison says nothing"
    );
}

/// Every terrain block is linked to its own instance's world, every world's colliders are its
/// instance's alone, and over random episodes each robot touches only its own ground and blocks
/// (a block under the start makes it touch one from the first step).
#[test]
fn terrain_lives_in_its_instances_world_and_no_robot_touches_anothers() {
    let mut scenario = ScenarioConfig::default();
    scenario.terrain.enabled = true;
    scenario.terrain.blocks = 2;
    scenario.terrain.first_block = [-0.6, -0.6];
    scenario.terrain.length = [1.2, 1.2];
    scenario.terrain.easy_height = [0.01, 0.01];
    scenario.terrain.hard_height = [0.01, 0.01];
    let mut app = build_app(
        &hopper(scenario),
        pipeline_with(3, ScenarioSource::Training { run_seed: 4 }, SEPARATE),
        |_, _| Ok(()),
    )
    .unwrap();
    app.update();
    let entities = instances(&mut app);
    let mut own = Vec::new();
    for &e in &entities {
        let world = app.world().get::<InstanceWorld>(e).unwrap().0;
        let robot: Robot = {
            let state = app.world().get::<InstanceState<Robot>>(e).unwrap();
            state.0.clone()
        };
        assert_eq!(robot.terrain.len(), 2);
        for block in &robot.terrain {
            assert_eq!(
                app.world()
                    .get::<RapierContextEntityLink>(*block)
                    .unwrap()
                    .0,
                world
            );
        }
        let mut mine: Vec<Entity> = robot.bodies.clone();
        mine.push(robot.ground);
        mine.extend(&robot.terrain);
        let colliders = app.world().get::<RapierContextColliders>(world).unwrap();
        let mut in_world: Vec<Entity> = colliders
            .colliders
            .iter()
            .filter_map(|(handle, _)| colliders.collider_entity(handle))
            .collect();
        in_world.sort();
        mine.sort();
        assert_eq!(
            in_world, mine,
            "world of instance {e} holds its own colliders only"
        );
        own.push((robot.ground, robot.terrain.clone()));
    }
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let mut touched_terrain = vec![false; entities.len()];
    for _ in 0..400 {
        for &e in &entities {
            for a in app.world_mut().get_mut::<Action>(e).unwrap().0.iter_mut() {
                *a = rng.random_range(-1.0..=1.0);
            }
        }
        app.update();
        for (k, &e) in entities.iter().enumerate() {
            let partners = with_instance::<Locomotion, Vec<Entity>>(
                app.world_mut(),
                e,
                Box::new(|_, robot, physics| {
                    robot
                        .bodies
                        .iter()
                        .flat_map(|&b| physics.contacts(b).collect::<Vec<_>>())
                        .collect()
                }),
            )
            .unwrap();
            let (ground, terrain) = &own[k];
            for partner in partners {
                assert!(
                    partner == *ground || terrain.contains(&partner),
                    "instance {k} touches {partner}, which is not its own"
                );
                touched_terrain[k] |= terrain.contains(&partner);
            }
        }
    }
    assert!(
        touched_terrain.iter().all(|&t| t),
        "every robot stood on its own block: {touched_terrain:?}"
    );
}

/// One hand-built block, 0.2 m high from 1.0 m to 1.5 m ahead of the start: the collider spans
/// exactly that, and the scan from the start (points 0.25 m to 2.0 m ahead, every 0.25 m)
/// reads 0.2 at 1.0 and 1.25 and 0 elsewhere.
#[test]
fn the_height_scan_reads_a_hand_built_terrain() {
    let mut scenario = ScenarioConfig::default();
    scenario.terrain.enabled = true;
    scenario.terrain.blocks = 1;
    scenario.terrain.first_block = [1.0, 1.0];
    scenario.terrain.length = [0.5, 0.5];
    scenario.terrain.easy_height = [0.2, 0.2];
    scenario.terrain.hard_height = [0.2, 0.2];
    scenario.terrain.scan_rays = 8;
    scenario.terrain.scan_start = 0.25;
    scenario.terrain.scan_spacing = 0.25;
    let mut app = build_app(
        &hopper(scenario),
        pipeline_with(1, ScenarioSource::Seeds(VecDeque::from([5])), SEPARATE),
        |_, _| Ok(()),
    )
    .unwrap();
    app.update();
    let e = instances(&mut app)[0];
    let base = builtin_robot("hopper").unwrap().observation_dim();
    let obs = app.world().get::<Observation>(e).unwrap().0.clone();
    assert_eq!(obs.len(), base + 8);
    let expected = [0.0, 0.0, 0.0, 0.2, 0.2, 0.0, 0.0, 0.0];
    for (k, (got, want)) in obs[base..].iter().zip(expected).enumerate() {
        assert!((got - want).abs() < 1e-6, "ray {k}: {got} vs {want}");
    }
    let world = app.world().get::<InstanceWorld>(e).unwrap().0;
    let block = app
        .world()
        .get::<InstanceState<Robot>>(e)
        .unwrap()
        .0
        .terrain[0];
    let colliders = app.world().get::<RapierContextColliders>(world).unwrap();
    let handle = colliders.entity2collider()[&block];
    let aabb = colliders.colliders[handle].compute_aabb();
    let root_x = builtin_robot("hopper").unwrap().root_origin[0];
    for (got, want) in [
        (aabb.mins.x, root_x + 1.0),
        (aabb.maxs.x, root_x + 1.5),
        (aabb.mins.z, 0.0),
        (aabb.maxs.z, 0.2),
    ] {
        assert!((got - want).abs() < 1e-5, "{aabb:?}");
    }
}

fn strip_timing(text: &str) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_str(text).unwrap();
    if let serde_json::Value::Object(map) = &mut v {
        for key in coachnet::train::WALL_CLOCK_KEYS {
            map.remove(*key);
        }
    }
    v
}

/// A short Hopper run's metrics (a line each) and summary, timing aside.
fn hopper_run(tag: &str, extra: &str) -> (Vec<serde_json::Value>, serde_json::Value) {
    let smoke = PRESETS.iter().find(|(n, _)| *n == "smoke").unwrap().1;
    let config = Config::from_layers(
        &format!("{smoke}\n{extra}"),
        &[
            "env.name=\"hopper\"".into(),
            "total_steps=1024".into(),
            "eval.episodes=4".into(),
        ],
    )
    .unwrap();
    let dir = temp_dir(tag);
    let env = EnvRegistry::builtin().for_config(&config).unwrap();
    train(&config, &env, &dir, &TrainOptions::default()).unwrap();
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap();
    let metrics = read("metrics.jsonl").lines().map(strip_timing).collect();
    (metrics, strip_timing(&read("summary.json")))
}

/// With every family off, a run is the same whether the config has no `[scenario]` section or
/// one with every family off (and other values in it); so is one whose `init` family asks for
/// the paper's reset. One family on changes the run.
#[test]
fn with_every_family_off_a_run_is_what_it_was_without_them() {
    let plain = hopper_run("plain", "");
    let off = hopper_run(
        "off",
        "[scenario.terrain]\nenabled = false\nhard_share = 0.9\nblocks = 3\n\
         [scenario.push]\nenabled = false\nimpulse = [50.0, 60.0]\n\
         [scenario.init]\nenabled = false\n\
         [scenario.dynamics]\nenabled = false\nobserve = true\nmass_scale = [2.0, 3.0]\n",
    );
    assert!(!plain.0.is_empty());
    assert_eq!(plain, off);
    let paper_init = hopper_run(
        "paper-init",
        "[scenario.init]\nenabled = true\njoint_spread = 0.1\ntorso_velocity = [0.0, 0.0, 0.0]\n",
    );
    assert_eq!(plain, paper_init);
    let pushed = hopper_run("pushed", "[scenario.push]\nenabled = true\nstep = [1, 5]\n");
    assert_ne!(plain.1, pushed.1);
}

/// Families that need a world per instance refuse a shared one, and an environment without
/// families refuses a section that turns one on, each naming what to change.
#[test]
fn scenario_configs_that_cannot_run_are_refused_clearly() {
    // The families are the environment's: it checks them when a run is set up, before anything
    // is written.
    let refused = |overrides: &[&str]| {
        let mut all = vec!["env.name=hopper".to_string()];
        all.extend(overrides.iter().map(|o| o.to_string()));
        let config = Config::resolve("smoke", &all).unwrap();
        EnvRegistry::builtin()
            .resolve(config)
            .err()
            .unwrap()
            .to_string()
    };
    let err = refused(&["scenario.terrain.enabled=true", "physics.worlds=\"shared\""]);
    assert!(
        err.contains("physics.worlds") && err.contains("separate"),
        "{err}"
    );
    let config = Config::resolve("smoke", &["scenario.push.enabled=true".into()]).unwrap();
    let err = EnvRegistry::builtin()
        .for_config(&config)
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("cartpole") && err.contains("scenario"),
        "{err}"
    );
    let err = refused(&["scenario.terrain.gap=[2.0, 1.0]"]);
    assert!(err.contains("scenario.terrain.gap"), "{err}");
    let err = refused(&["scenario.terrain.hard_shar=0.5"]);
    assert!(
        err.contains("scenario.terrain") && err.contains("hard_shar"),
        "an unknown key is named with its section: {err}"
    );
}
