//! Robots from files through the whole environment: the shipped MJCF Hopper against the
//! built-in one, the reference files of `assets/robots/reference/` as MuJoCo and as PyBullet
//! read them, and Bullet's link damping.

use bevy::prelude::*;
use coachnet::config::{Config, WorldLayout};
use coachnet::env::{Action, Observation, PhysicsSettings};
use coachnet::episode::{EpisodeEnd, EpisodeLog};
use coachnet::registry::builtin;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

use crate::locomotion::app_of;
use crate::support::instances;

/// Separate worlds on one thread.
const ONE_THREAD: PhysicsSettings = PhysicsSettings {
    layout: WorldLayout::Separate,
    threads: 1,
    counters: false,
};

/// Each instance's current observation, in instance order.
fn observations(app: &mut App) -> Vec<Vec<f32>> {
    instances(app)
        .iter()
        .map(|&e| app.world().get::<Observation>(e).unwrap().0.clone())
        .collect()
}

/// The reference files (`assets/robots/reference/`, soft constraints ignored) run through the
/// whole environment: each gives the built-in robot's observation and action sizes and its first
/// observations (PyBullet's HalfCheetah aside, whose front leg has other ranges, and which
/// differs there alone), and 100 steps of random actions keep every observation finite.
#[test]
fn the_reference_files_run_as_robots() {
    let physics = ONE_THREAD;
    for (name, file) in [
        ("hopper", "pybullet/hopper.xml"),
        ("walker2d", "pybullet/walker2d.xml"),
        ("halfcheetah", "pybullet/half_cheetah.xml"),
        ("hopper", "gymnasium/hopper.xml"),
        ("walker2d", "gymnasium/walker2d.xml"),
        ("halfcheetah", "gymnasium/half_cheetah.xml"),
    ] {
        let path = format!(
            "{}/assets/robots/reference/{file}",
            env!("CARGO_MANIFEST_DIR")
        );
        let overrides = [
            format!("env.robot=\"{path}\""),
            "env.mjcf_soft_constraints=\"ignore\"".to_string(),
        ];
        let config = Config::resolve(name, &overrides).unwrap();
        let from_file = builtin(name).unwrap().configured(&config).unwrap();
        let mut apps = [
            app_of(&from_file, 2, 11, physics),
            app_of(&builtin(name).unwrap(), 2, 11, physics),
        ];
        let [spec, builtin_spec] = apps
            .each_mut()
            .map(|app| app.world().resource::<coachnet::env::EnvSpec>().clone());
        assert_eq!(
            (
                spec.observation_dim,
                spec.action_dim,
                spec.max_episode_steps
            ),
            (
                builtin_spec.observation_dim,
                builtin_spec.action_dim,
                builtin_spec.max_episode_steps
            ),
            "{file}"
        );
        let [ours, theirs] = apps.each_mut().map(observations);
        // Entries 8.. are (position, velocity) per joint in the file's order, then the feet.
        let front_leg = 8 + 2 * 3..8 + 2 * 6;
        for (a, b) in ours.iter().zip(&theirs) {
            for (k, (x, y)) in a.iter().zip(b).enumerate() {
                let may_differ = file == "pybullet/half_cheetah.xml" && front_leg.contains(&k);
                assert!(
                    may_differ || (x - y).abs() < 1e-4,
                    "{file}: entry {k}: {x} against {y}\n{a:?}\n{b:?}"
                );
            }
        }
        let app = &mut apps[0];
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        for _ in 0..100 {
            for e in instances(app) {
                let action: Vec<f32> = (0..spec.action_dim)
                    .map(|_| rng.random_range(-1.0..1.0))
                    .collect();
                app.world_mut().get_mut::<Action>(e).unwrap().0 = action;
            }
            app.update();
            for e in instances(app) {
                let o = &app.world().get::<Observation>(e).unwrap().0;
                assert!(o.iter().all(|x| x.is_finite()), "{file}: {o:?}");
            }
        }
    }
}

/// `env.robot` set to the shipped MJCF Hopper gives the built-in Hopper's spec and first
/// observations, and it falls as the built-in one does under zero torque. The runs are not the
/// same bit for bit: the MJCF file places its capsules by body frames and rotations, so their
/// end points differ from the TOML file's in the last bits, and a joint resting on its limit at
/// the nominal pose makes the motion sensitive to those.
#[test]
fn the_mjcf_hopper_runs_as_the_built_in_one() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/robots/hopper.xml");
    let config = Config::resolve("hopper", &[format!("env.robot=\"{path}\"")]).unwrap();
    let physics = ONE_THREAD;
    let from_xml = builtin("hopper").unwrap().configured(&config).unwrap();
    let mut apps = [
        app_of(&from_xml, 3, 7, physics),
        app_of(&builtin("hopper").unwrap(), 3, 7, physics),
    ];
    assert_eq!(
        apps[0].world().resource::<coachnet::env::EnvSpec>(),
        apps[1].world().resource::<coachnet::env::EnvSpec>()
    );
    let [xml, toml] = apps.each_mut().map(observations);
    for (a, b) in xml.iter().zip(&toml) {
        assert!(
            a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-5),
            "{a:?} against {b:?}"
        );
    }
    // Zero torque (the actions start at 0): both fall, within a few steps of each other.
    let lengths = apps.each_mut().map(first_episodes);
    assert_eq!(lengths[0].len(), 3, "{lengths:?}");
    for (x, t) in lengths[0].iter().zip(&lengths[1]) {
        assert_eq!((x.2, t.2), (EpisodeEnd::Terminated, EpisodeEnd::Terminated));
        assert!(x.1.abs_diff(t.1) <= 3, "{lengths:?}");
    }
    let missing =
        Config::resolve("hopper", &["env.robot=\"/no/such/robot.xml\"".to_string()]).unwrap();
    let refused = builtin("hopper")
        .unwrap()
        .configured(&missing)
        .err()
        .expect("a missing robot file is refused")
        .to_string();
    assert!(refused.contains("/no/such/robot.xml"), "{refused}");
}

/// How each of `app`'s instances ends its first episode within 300 steps of its current
/// actions (zero torque, unless set): instance, length and end, in instance order.
fn first_episodes(app: &mut App) -> Vec<(usize, u32, EpisodeEnd)> {
    let mut first = Vec::new();
    for _ in 0..300 {
        app.update();
        first.extend(
            app.world_mut()
                .resource_mut::<EpisodeLog>()
                .finished
                .drain(..)
                .map(|e| (e.instance, e.length, e.end)),
        );
    }
    first.sort_by_key(|e| e.0);
    first.dedup_by_key(|e| e.0);
    first
}

/// `env.link_damping` drags every body of the robot: under zero torque a Hopper with a strong
/// drag (10 per second) falls later than without, on every instance. PyBullet's reading of its
/// own Hopper file runs through the environment with the built-in spec. Either key is refused
/// where it cannot act: link damping by CartPole, which has no links, and PyBullet's reading
/// without an MJCF robot file to read.
#[test]
fn link_damping_slows_the_robot_and_pybullets_reading_runs() {
    let physics = ONE_THREAD;
    let configured = |overrides: &[&str]| {
        let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        let config = Config::resolve("hopper", &overrides).unwrap();
        builtin("hopper").unwrap().configured(&config)
    };
    let damped = configured(&["env.link_damping=10.0"]).unwrap();
    let mut apps = [
        app_of(&damped, 3, 7, physics),
        app_of(&builtin("hopper").unwrap(), 3, 7, physics),
    ];
    let [slow, plain] = apps.each_mut().map(first_episodes);
    assert_eq!((slow.len(), plain.len()), (3, 3), "{slow:?} {plain:?}");
    for (s, p) in slow.iter().zip(&plain) {
        assert!(s.1 > p.1, "damped {slow:?} against {plain:?}");
    }
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/robots/reference/pybullet/hopper.xml"
    );
    let robot = format!("env.robot=\"{path}\"");
    let pybullet = configured(&[robot.as_str(), "env.mjcf_reading=pybullet"]).unwrap();
    let mut app = app_of(&pybullet, 2, 7, physics);
    let spec = app.world().resource::<coachnet::env::EnvSpec>().clone();
    let builtin_app = app_of(&builtin("hopper").unwrap(), 1, 7, physics);
    assert_eq!(
        &spec,
        builtin_app.world().resource::<coachnet::env::EnvSpec>()
    );
    assert_eq!(first_episodes(&mut app).len(), 2);
    let refused = configured(&["env.mjcf_reading=pybullet"]).err().unwrap();
    assert!(refused.to_string().contains("set env.robot"), "{refused}");
    let cartpole = Config::resolve("cartpole", &["env.link_damping=0.04".to_string()]).unwrap();
    let refused = builtin("cartpole")
        .unwrap()
        .configured(&cartpole)
        .err()
        .unwrap();
    assert!(
        refused.to_string().contains("env.link_damping"),
        "{refused}"
    );
}
