//! Hopper, Walker2D, HalfCheetah and the free-rooted Ant: falling, joint limits, finiteness,
//! determinism, layout.

use bevy::ecs::system::RunSystemOnce;
use bevy::prelude::*;
use bevy_rapier3d::plugin::context::RapierContextJoints;
use bevy_rapier3d::prelude::RapierMultibodyJointHandle;
use coachnet::agent::state::{Agent, AgentMode, AgentState};
use coachnet::app::{add_agent, build_app};
use coachnet::config::{Config, WorldLayout};
use coachnet::env::{Action, InstanceWorld, Observation, PhysicsSettings, StepOutcome};
use coachnet::envs::locomotion::env::{Locomotion, Robot, force_pose, state_of};
use coachnet::envs::locomotion::measure::observation;
use coachnet::envs::locomotion::model::RobotModel;
use coachnet::envs::systems::{EnvironmentResource, InstanceState};
use coachnet::episode::{EpisodeEnd, EpisodeLog, ScenarioSource};
use coachnet::registry::builtin;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

use crate::support::{instances, pipeline_with};

/// The robot model of the App's locomotion environment.
fn model(app: &App) -> RobotModel {
    app.world()
        .resource::<EnvironmentResource<Locomotion>>()
        .0
        .model
        .clone()
}

const ROBOTS: [&str; 3] = ["hopper", "walker2d", "halfcheetah"];

/// The planar robots and the Ant, whose torso floats free.
const ALL_ROBOTS: [&str; 4] = ["hopper", "walker2d", "halfcheetah", "ant"];

fn app(robot: &str, n_envs: usize, seed: u64, layout: WorldLayout) -> App {
    app_on_threads(robot, n_envs, seed, layout, 2)
}

fn app_on_threads(
    robot: &str,
    n_envs: usize,
    seed: u64,
    layout: WorldLayout,
    threads: usize,
) -> App {
    let physics = PhysicsSettings {
        layout,
        threads,
        counters: false,
    };
    app_of(&builtin(robot).unwrap(), n_envs, seed, physics)
}

pub(crate) fn app_of(
    env: &coachnet::envs::factory::EnvFactory,
    n_envs: usize,
    seed: u64,
    physics: PhysicsSettings,
) -> App {
    let mut app = build_app(
        env,
        pipeline_with(n_envs, ScenarioSource::Training { run_seed: seed }, physics),
        |_, _| Ok(()),
    )
    .unwrap();
    app.update();
    app
}

fn set_actions(app: &mut App, entities: &[Entity], rng: &mut Xoshiro256PlusPlus) {
    for &e in entities {
        for a in app.world_mut().get_mut::<Action>(e).unwrap().0.iter_mut() {
            *a = rng.random_range(-1.0..=1.0);
        }
    }
}

/// With zero torque from the nominal pose, every robot collapses and its episode fails. The
/// bound: a body released from rest falls 0.45 m (Hopper's and Walker2D's torso from 1.25 m to
/// the 0.8 m threshold) in sqrt(2 * 0.45 / 9.8) = 0.30 s, 18 control steps, if nothing held it;
/// the passive joints (damping only) fold within a few times that, so 150 steps (2.5 s) is a
/// generous bound. HalfCheetah stands on folding legs until a shin or thigh reaches the ground
/// or it pitches over, within the same bound.
///
/// The finished episode's reward terms add up to its return, and two are known by hand: alive
/// is +1 on each step but the failing one, which is -1 (`length - 2` in all), and electricity
/// (|a * speed| and a², both of a zero action) is exactly 0.
#[test]
fn with_zero_action_every_robot_falls_and_fails() {
    for robot in ROBOTS {
        let mut app = app(robot, 1, 1, WorldLayout::Separate);
        let e = instances(&mut app)[0];
        let n = model(&app).actuated.len();
        assert!(force_pose(app.world_mut(), e, vec![0.0; n]));
        let mut failed_at = None;
        for step in 1..=150 {
            app.update();
            let log = &app.world().resource::<EpisodeLog>().finished;
            if let Some(ep) = log.first() {
                assert_eq!(ep.end, EpisodeEnd::Terminated, "{robot}");
                let term = |name: &str| {
                    ep.reward_terms
                        .iter()
                        .find(|(n, _)| n == name)
                        .unwrap_or_else(|| panic!("{robot} reports no `{name}` term"))
                        .1
                };
                assert_eq!(term("alive"), f64::from(ep.length) - 2.0, "{robot}");
                assert_eq!(term("electricity"), 0.0, "{robot}");
                assert!(term("joints_at_limit") <= 0.0, "{robot}");
                let total: f64 = ep.reward_terms.iter().map(|(_, v)| v).sum();
                assert!(
                    (total - ep.episode_return).abs() < 1e-3,
                    "{robot}: terms add up to {total}, the return is {}",
                    ep.episode_return
                );
                failed_at = Some(step);
                break;
            }
        }
        let step = failed_at.unwrap_or_else(|| panic!("{robot} did not fail within 150 steps"));
        eprintln!("{robot}: zero action from the nominal pose fails at step {step}");
        assert!(
            step > 5,
            "{robot} failed at once ({step}): the nominal pose must be valid"
        );
    }
}

/// 10,000 random-action steps per robot: every joint angle within its range (rapier's limit
/// constraints are soft, so a little penetration is allowed: 0.05 rad), and nothing non-finite.
#[test]
fn random_actions_respect_joint_limits_and_stay_finite() {
    for robot in ALL_ROBOTS {
        let mut app = app(robot, 8, 2, WorldLayout::Separate);
        let entities = instances(&mut app);
        let model = model(&app);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let mut worst = 0.0f32;
        let mut episodes = 0;
        for _ in 0..10_000 / 8 {
            set_actions(&mut app, &entities, &mut rng);
            app.update();
            for &e in &entities {
                let outcome = *app.world().get::<StepOutcome>(e).unwrap();
                assert!(!outcome.non_finite, "{robot}: non-finite physics");
                let obs = &app.world().get::<Observation>(e).unwrap().0;
                assert!(obs.iter().all(|v| v.is_finite()), "{robot}: {obs:?}");
                let state = state_of(app.world_mut(), e).unwrap();
                for (q, joint) in state.joint_positions.iter().zip(&model.actuated) {
                    let beyond = (joint.lower - q).max(q - joint.upper).max(0.0);
                    worst = worst.max(beyond);
                }
            }
            episodes += app
                .world_mut()
                .resource_mut::<EpisodeLog>()
                .finished
                .drain(..)
                .count();
        }
        eprintln!(
            "{robot}: worst limit violation {worst:.4} rad over 10,000 steps, {episodes} episodes"
        );
        assert!(
            worst < 0.05,
            "{robot}: a joint went {worst} rad past its limit"
        );
        assert!(episodes > 0, "{robot}: random actions end episodes");
    }
}

/// A NaN in the physics state ends the episode, marked, the instance starts afresh, and the
/// learner (a PPO agent acting on both instances) never sees a non-finite value.
#[test]
fn a_non_finite_state_ends_the_episode_and_is_marked() {
    let config = Config::resolve("hopper", &["n_envs=2".into()]).unwrap();
    let physics = PhysicsSettings {
        layout: WorldLayout::Separate,
        threads: 2,
        counters: false,
    };
    let mut app = build_app(
        &builtin("hopper").unwrap(),
        pipeline_with(2, ScenarioSource::Training { run_seed: 4 }, physics),
        |app, spec| {
            add_agent(app, AgentState::new(&config, spec, AgentMode::Train)?);
            Ok(())
        },
    )
    .unwrap();
    app.update();
    let entities = instances(&mut app);
    app.update();
    let poisoned = entities[1];
    let ok = app.world_mut().run_system_once_with(
        |In(instance): In<Entity>,
         robots: Query<(&InstanceState<Robot>, &InstanceWorld)>,
         handles: Query<&RapierMultibodyJointHandle>,
         mut worlds: Query<&mut RapierContextJoints>| {
            let (robot, world) = robots.get(instance).unwrap();
            let handle = handles.get(robot.0.bodies[1]).unwrap().0;
            let mut joints = worlds.get_mut(world.0).unwrap();
            let (mb, _) = joints.multibody_joints.get_mut(handle).unwrap();
            mb.generalized_velocity_mut()[3] = f32::NAN;
        },
        poisoned,
    );
    assert!(ok.is_ok());
    app.update();
    let log = app
        .world_mut()
        .resource_mut::<EpisodeLog>()
        .finished
        .drain(..)
        .collect::<Vec<_>>();
    assert_eq!(log.len(), 1, "{log:?}");
    assert_eq!(log[0].instance, 1);
    assert_eq!(log[0].end, EpisodeEnd::NonFinite);
    // The instance was reset to a finite state and runs on.
    for _ in 0..20 {
        app.update();
        let obs = &app.world().get::<Observation>(poisoned).unwrap().0;
        assert!(obs.iter().all(|v| v.is_finite()));
        assert!(!app.world().get::<StepOutcome>(poisoned).unwrap().non_finite);
    }
    // Nothing non-finite was passed on to the learner: not in the rollout, not pending.
    let mut agent = app.world_mut().resource_mut::<Agent>();
    let state = agent.state();
    let transitions: Vec<_> = state
        .rollout
        .segments
        .iter()
        .flatten()
        .chain(state.pending.iter().flatten().map(|p| &p.transition))
        .collect();
    assert!(transitions.len() > 20, "{} transitions", transitions.len());
    for t in &transitions {
        assert!(
            t.obs.iter().chain(&t.action).all(|v| v.is_finite())
                && t.reward.is_finite()
                && t.value.is_finite()
                && t.log_prob.is_finite(),
            "{t:?}"
        );
    }
    // The poisoned instance's episode was cut at its last finite step, marked truncated (so GAE
    // bootstraps there instead of running into the next episode), and the 20 steps after it
    // belong to the new episode.
    let poisoned_transitions: Vec<_> = state.rollout.segments[1]
        .iter()
        .chain(state.pending[1].iter().map(|p| &p.transition))
        .collect();
    let ends: Vec<usize> = (0..poisoned_transitions.len())
        .filter(|&i| poisoned_transitions[i].terminated || poisoned_transitions[i].truncated)
        .collect();
    assert_eq!(ends.len(), 1, "{poisoned_transitions:?}");
    assert!(poisoned_transitions[ends[0]].truncated);
    assert_eq!(poisoned_transitions.len() - ends[0] - 1, 20);
}

fn trajectory(robot: &str, layout: WorldLayout, n_envs: usize) -> Vec<Vec<u32>> {
    trajectory_on_threads(robot, layout, n_envs, 2)
}

fn trajectory_on_threads(
    robot: &str,
    layout: WorldLayout,
    n_envs: usize,
    threads: usize,
) -> Vec<Vec<u32>> {
    let mut app = app_on_threads(robot, n_envs, 7, layout, threads);
    let entities = instances(&mut app);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
    let mut out = Vec::new();
    for _ in 0..300 {
        set_actions(&mut app, &entities, &mut rng);
        app.update();
        for &e in &entities {
            out.push(
                app.world()
                    .get::<Observation>(e)
                    .unwrap()
                    .0
                    .iter()
                    .map(|v| v.to_bits())
                    .collect(),
            );
        }
    }
    out
}

#[test]
fn the_same_seed_gives_the_same_trajectory_bit_for_bit() {
    for robot in ALL_ROBOTS {
        assert_eq!(
            trajectory(robot, WorldLayout::Separate, 3),
            trajectory(robot, WorldLayout::Separate, 3),
            "{robot}"
        );
    }
    assert_eq!(
        trajectory("hopper", WorldLayout::Shared, 3),
        trajectory("hopper", WorldLayout::Shared, 3)
    );
}

/// Separate worlds go to whichever stepping thread is free; the motion does not depend on how
/// many threads there are or which one stepped a world.
#[test]
fn the_trajectory_does_not_depend_on_the_physics_threads() {
    let one = trajectory_on_threads("hopper", WorldLayout::Separate, 7, 1);
    assert_eq!(
        one,
        trajectory_on_threads("hopper", WorldLayout::Separate, 7, 3)
    );
    assert_eq!(
        one,
        trajectory_on_threads("hopper", WorldLayout::Separate, 7, 2)
    );
}

/// A reset forgets the episode before it: a scenario seed run with the same actions gives the
/// same episode, bit for bit, whether it is a world's first episode or follows another one. The
/// episode in between leaves rapier with contact manifolds, warm-start impulses and a broad-phase
/// tree of its own; without the restore of the pristine world they change the replay.
#[test]
fn a_reset_forgets_the_episode_before_it() {
    use coachnet::episode::{Episode, FinishedEpisode};
    use std::collections::VecDeque;
    let physics = PhysicsSettings {
        layout: WorldLayout::Separate,
        threads: 1,
        counters: false,
    };
    for robot in ROBOTS {
        let seeds = VecDeque::from([21, 22, 21]);
        let mut app = build_app(
            &builtin(robot).unwrap(),
            pipeline_with(1, ScenarioSource::Seeds(seeds), physics),
            |_, _| Ok(()),
        )
        .unwrap();
        app.update();
        let e = instances(&mut app)[0];
        for _ in 0..3000 {
            let episode = app.world().get::<Episode>(e).unwrap().clone();
            if !episode.active {
                break;
            }
            // Actions depend only on (scenario, step), and stay mild so that episodes last.
            let mut rng =
                Xoshiro256PlusPlus::seed_from_u64(episode.seed * 10_000 + episode.step as u64);
            for a in app.world_mut().get_mut::<Action>(e).unwrap().0.iter_mut() {
                *a = rng.random_range(-0.5..=0.5);
            }
            app.update();
        }
        let log: Vec<FinishedEpisode> = app.world().resource::<EpisodeLog>().finished.clone();
        assert_eq!(log.len(), 3, "{robot}: {log:?}");
        assert_eq!(log[0].seed, log[2].seed);
        assert!(log[0].length > 10, "{robot}: {log:?}");
        assert_eq!(
            (log[0].length, log[0].episode_return.to_bits()),
            (log[2].length, log[2].episode_return.to_bits()),
            "{robot}: {log:?}"
        );
        assert_ne!(log[0].episode_return, log[1].episode_return, "{robot}");
    }
}

/// A pose set in the simulation reads back, index by index, as the observation says it should.
#[test]
fn observation_layout_of_a_hand_built_pose() {
    let mut app = app("walker2d", 1, 1, WorldLayout::Separate);
    let e = instances(&mut app)[0];
    let model = model(&app);
    // thigh -75 deg (mid-range), leg -150 deg (lower limit), foot 22.5 deg (3/4 of its range),
    // and the left leg: thigh -30, leg 0 (upper limit), foot -45 (lower limit).
    let pose = [-75.0f32, -150.0, 22.5, -30.0, 0.0, -45.0]
        .map(f32::to_radians)
        .to_vec();
    assert!(force_pose(app.world_mut(), e, pose));
    let state = state_of(app.world_mut(), e).unwrap();
    let obs = observation(&model, &state);
    let expected = [
        0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, // z - z0, sin, cos, vx, vy, vz, roll, pitch
        0.0, 0.0, // thigh
        -1.0, 0.0, // leg
        0.5, 0.0, // foot: 22.5 in [-45, 45]
        0.6, 0.0, // left thigh: -30 in [-150, 0]
        1.0, 0.0, // left leg
        -1.0, 0.0, // left foot
        0.0, 0.0, // no foot touches the ground in the air
    ];
    assert_eq!(obs.len(), 22);
    for (i, (o, x)) in obs.iter().zip(expected).enumerate() {
        assert!((o - x).abs() < 1e-4, "index {i}: {o} vs {x}");
    }
}

/// Instances in one shared world do not touch each other: a robot's trajectory is the same,
/// bit for bit, with and without seven others in its world doing other things.
#[test]
fn robots_in_a_shared_world_do_not_interact() {
    fn first_instance(n_envs: usize) -> Vec<Vec<u32>> {
        let mut app = app("hopper", n_envs, 7, WorldLayout::Shared);
        let entities = instances(&mut app);
        let mut out = Vec::new();
        for k in 0..300u64 {
            for (i, &e) in entities.iter().enumerate() {
                // Actions depend only on (instance, step), so instance 0 gets the same ones.
                let mut rng = Xoshiro256PlusPlus::seed_from_u64(k * 1000 + i as u64);
                for a in app.world_mut().get_mut::<Action>(e).unwrap().0.iter_mut() {
                    *a = rng.random_range(-1.0..=1.0);
                }
            }
            app.update();
            out.push(
                app.world()
                    .get::<Observation>(entities[0])
                    .unwrap()
                    .0
                    .iter()
                    .map(|v| v.to_bits())
                    .collect(),
            );
        }
        out
    }
    assert_eq!(first_instance(1), first_instance(8));
}

/// The Ant (Gymnasium's `ant.xml`, a free torso) under zero torque: every reset puts the torso
/// back at its nominal pose at rest (the first observation's height offset, velocities, roll
/// and pitch all 0), and it settles on its four feet above its failure height, 0.26 m, and
/// stays there without failing.
#[test]
fn the_ant_resets_at_rest_and_stands_on_its_four_feet() {
    let mut app = app("ant", 2, 4, WorldLayout::Separate);
    let entities = instances(&mut app);
    for &e in &entities {
        let obs = &app.world().get::<Observation>(e).unwrap().0;
        assert_eq!(obs.len(), 28);
        assert_eq!(obs[0], 0.0, "height offset at the reset");
        assert!(obs[3..8].iter().all(|v| v.abs() < 1e-6), "{:?}", &obs[3..8]);
    }
    for _ in 0..60 {
        for &e in &entities {
            app.world_mut().get_mut::<Action>(e).unwrap().0 = vec![0.0; 8];
        }
        app.update();
        for &e in &entities {
            assert!(!app.world().get::<StepOutcome>(e).unwrap().terminated);
        }
    }
    for &e in &entities {
        let obs = &app.world().get::<Observation>(e).unwrap().0;
        assert_eq!(obs[24..], [1.0; 4], "four feet on the ground");
        let torso_z = 0.75 + obs[0];
        assert!((0.26..0.6).contains(&torso_z), "torso at {torso_z} m");
        assert!(
            obs[6].abs() < 0.05 && obs[7].abs() < 0.05,
            "level: {:?}",
            &obs[6..8]
        );
    }
}
