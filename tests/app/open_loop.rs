//! Open-loop replay: a trace's actions, applied with no policy in the loop, reproduce the trace
//! under the config it was recorded with, and a changed config changes what they do.

use coachnet::agent::state::{AgentMode, AgentState};
use coachnet::config::Config;
use coachnet::env::PhysicsSettings;
use coachnet::eval::evaluate;
use coachnet::open_loop::{RecordedActions, replay_actions};
use coachnet::registry::EnvRegistry;
use serde_json::Value;
use std::path::Path;

use crate::support::{fails_saying, temp_dir};

fn lines(path: &Path) -> Vec<Value> {
    let mut lines: Vec<Value> = std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    lines.sort_by_key(|l| (l["seed"].as_u64().unwrap(), l["step"].as_u64().unwrap()));
    lines
}

/// A Hopper's held-out episodes under an untrained policy (its mean actions are not zero), traced;
/// then the trace's actions replayed open loop under the same config: the same steps, line for
/// line, observations and rewards to the bit.
#[test]
fn a_traces_actions_replayed_open_loop_reproduce_the_trace() {
    let dir = temp_dir("open-loop");
    std::fs::create_dir_all(&dir).unwrap();
    let config = Config::resolve("hopper", &[]).unwrap();
    let (config, env) = EnvRegistry::builtin().resolve(config).unwrap();
    let physics = PhysicsSettings::from_config(&config.physics);
    let recorded_path = dir.join("closed-loop.jsonl");
    let seeds: Vec<u64> = (1_000_000..1_000_005).collect();
    let closed = evaluate(
        &env,
        |spec, _| AgentState::new(&config, spec, AgentMode::Evaluate),
        &seeds,
        3,
        physics,
        None,
        Some(&recorded_path),
    )
    .unwrap();
    let recorded = RecordedActions::read(&recorded_path).unwrap();
    assert_eq!(recorded.seeds(), seeds);
    let lengths: Vec<usize> = recorded.0.values().map(Vec::len).collect();
    assert!(lengths.iter().any(|&l| l != lengths[0]), "{lengths:?}");
    let replayed_path = dir.join("open-loop.jsonl");
    let open = replay_actions(&env, &recorded, 2, physics, &replayed_path).unwrap();
    assert_eq!(open.len(), closed.len());
    for (a, b) in closed.iter().zip(&open) {
        assert_eq!((a.seed, a.length, a.end), (b.seed, b.length, b.end));
        assert_eq!(a.episode_return, b.episode_return);
    }
    assert_eq!(lines(&recorded_path), lines(&replayed_path));
    assert!(
        lines(&recorded_path)
            .iter()
            .any(|l| l["action"][0].as_f64().unwrap() != 0.0)
    );

    // Under another robot (no joint damping), the same actions move the joints otherwise.
    let robot = std::fs::read_to_string("assets/robots/hopper.toml")
        .unwrap()
        .replace("damping = 1.0", "damping = 0.0");
    assert!(robot.contains("damping = 0.0"));
    let robot_path = dir.join("hopper-undamped.toml");
    std::fs::write(&robot_path, robot).unwrap();
    let undamped = Config::resolve(
        "hopper",
        &[format!("env.robot=\"{}\"", robot_path.display())],
    )
    .unwrap();
    let (_, undamped_env) = EnvRegistry::builtin().resolve(undamped).unwrap();
    let other_path = dir.join("undamped.jsonl");
    replay_actions(&undamped_env, &recorded, 2, physics, &other_path).unwrap();
    let (here, there) = (lines(&recorded_path), lines(&other_path));
    assert_eq!(here[0]["observation"], there[0]["observation"]);
    assert_ne!(here[1]["observation"], there[1]["observation"]);
}

/// The command line replays a trace and refuses one that skips a step, naming its line, and one
/// whose actions do not fit the environment.
#[test]
fn open_loop_refuses_a_broken_trace_and_one_of_another_environment() {
    let dir = temp_dir("open-loop-cli");
    std::fs::create_dir_all(&dir).unwrap();
    let actions = dir.join("actions.jsonl");
    let line = |seed: u64, step: u32, action: &str| {
        format!(
            "{{\"seed\":{seed},\"step\":{step},\"observation\":[],\"action\":{action},\"reward\":0,\"end\":null}}\n"
        )
    };
    let three = "[0.1,-0.2,0.3]";
    std::fs::write(
        &actions,
        [line(7, 0, three), line(8, 0, three), line(7, 1, three)].concat(),
    )
    .unwrap();
    let trace = dir.join("out.jsonl");
    let run = |config: &str| {
        let args = [
            "open-loop".to_string(),
            "--config".into(),
            config.into(),
            "--actions".into(),
            actions.display().to_string(),
            "--trace".into(),
            trace.display().to_string(),
        ];
        crate::support::coachnet(&args.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let res = run("hopper");
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let report: Value = serde_json::from_slice(&res.stdout).unwrap();
    assert_eq!(report["episodes"], 2);
    let replayed = lines(&trace);
    assert_eq!(replayed.len(), 3);
    assert_eq!(replayed[0]["action"], serde_json::json!([0.1, -0.2, 0.3]));
    assert_eq!(replayed[2]["end"], "Truncated");

    let res = run("cartpole");
    fails_saying(&res, &["recorded action", "1", "3"]);
    std::fs::write(&actions, [line(7, 0, three), line(7, 2, three)].concat()).unwrap();
    let res = run("hopper");
    fails_saying(
        &res,
        &["line 2", "seed 7 at step 2 where step 1 comes next"],
    );
}

/// `env.contact_flags = "previous_step"` changes the observation's feet flags alone: under the
/// same actions the physics is the same, every other entry is equal, and the flag at step `t` is
/// the one the current-step observation had at `t - 1` (none at the first two observations). An
/// environment without contact flags refuses the key, as it refuses a robot file.
#[test]
fn contacts_observed_a_step_late_lag_the_flags_and_nothing_else() {
    let dir = temp_dir("contact-flags");
    std::fs::create_dir_all(&dir).unwrap();
    let config = Config::resolve("hopper", &[]).unwrap();
    let (config, env) = EnvRegistry::builtin().resolve(config).unwrap();
    let physics = PhysicsSettings::from_config(&config.physics);
    let current_path = dir.join("current.jsonl");
    evaluate(
        &env,
        |spec, _| AgentState::new(&config, spec, AgentMode::Evaluate),
        &[1_000_000, 1_000_001, 1_000_002],
        3,
        physics,
        None,
        Some(&current_path),
    )
    .unwrap();
    let recorded = RecordedActions::read(&current_path).unwrap();
    let late = Config::resolve("hopper", &["env.contact_flags=previous_step".into()]).unwrap();
    let (_, late_env) = EnvRegistry::builtin().resolve(late).unwrap();
    let late_path = dir.join("late.jsonl");
    replay_actions(&late_env, &recorded, 3, physics, &late_path).unwrap();
    let (current, late) = (lines(&current_path), lines(&late_path));
    assert_eq!(current.len(), late.len());
    let mut contacts_seen = 0;
    for (k, (now, lagged)) in current.iter().zip(&late).enumerate() {
        let (a, b) = (
            now["observation"].as_array().unwrap(),
            lagged["observation"].as_array().unwrap(),
        );
        let foot = a.len() - 1;
        assert_eq!(a[..foot], b[..foot], "line {k}");
        assert_eq!(now["reward"], lagged["reward"]);
        let step = now["step"].as_u64().unwrap();
        let expected = if step < 2 {
            0.0
        } else {
            current[k - 1]["observation"][foot].as_f64().unwrap()
        };
        assert_eq!(b[foot].as_f64().unwrap(), expected, "line {k}");
        contacts_seen += usize::from(a[foot].as_f64().unwrap() == 1.0);
    }
    assert!(contacts_seen > 0);

    for key in ["env.contact_flags=previous_step", "env.robot=\"mine.xml\""] {
        let config = Config::resolve("smoke", &[key.into()]).unwrap();
        let err = EnvRegistry::builtin()
            .resolve(config)
            .err()
            .unwrap()
            .to_string();
        let name = key.split('=').next().unwrap();
        assert!(err.contains(name) && err.contains("cartpole"), "{err}");
    }
}

/// A joint's armature reaches the simulation: with a rotor inertia of 5 kg·m² on every joint,
/// the same first action turns every joint slower after one step than without.
#[test]
fn an_armature_slows_every_joint_under_the_same_torques() {
    let dir = temp_dir("armature");
    std::fs::create_dir_all(&dir).unwrap();
    let robot = std::fs::read_to_string("assets/robots/hopper.toml")
        .unwrap()
        .replace("damping = 1.0", "damping = 1.0\narmature = 5.0");
    assert_eq!(robot.matches("armature = 5.0").count(), 3);
    let robot_path = dir.join("hopper-armature.toml");
    std::fs::write(&robot_path, robot).unwrap();
    let first_step = |overrides: Vec<String>, tag: &str| {
        let config = Config::resolve("hopper", &overrides).unwrap();
        let (config, env) = EnvRegistry::builtin().resolve(config).unwrap();
        let actions = dir.join("actions.jsonl");
        std::fs::write(
            &actions,
            "{\"seed\":1000000,\"step\":0,\"action\":[1.0,-1.0,1.0]}\n{\"seed\":1000000,\"step\":1,\"action\":[0.0,0.0,0.0]}\n",
        )
        .unwrap();
        let recorded = RecordedActions::read(&actions).unwrap();
        let trace = dir.join(format!("{tag}.jsonl"));
        let physics = PhysicsSettings::from_config(&config.physics);
        replay_actions(&env, &recorded, 1, physics, &trace).unwrap();
        lines(&trace)[1]["observation"].as_array().unwrap().clone()
    };
    let plain = first_step(vec![], "plain");
    let heavy = first_step(
        vec![format!("env.robot=\"{}\"", robot_path.display())],
        "armature",
    );
    for joint in 0..3 {
        let velocity = |obs: &[Value]| obs[8 + 2 * joint + 1].as_f64().unwrap().abs();
        assert!(
            velocity(&heavy) < 0.5 * velocity(&plain),
            "joint {joint}: {} with armature, {} without",
            velocity(&heavy),
            velocity(&plain)
        );
    }
}

/// A joint's stiffness reaches the simulation: springs of 100 N·m/rad towards -20 degrees on
/// every joint hold each joint nearer that angle after 15 steps without torque than the robot
/// without springs, and all three together at most 0.7 times as far.
#[test]
fn a_stiff_joint_is_pulled_towards_its_spring_reference() {
    let dir = temp_dir("stiffness");
    std::fs::create_dir_all(&dir).unwrap();
    let robot = std::fs::read_to_string("assets/robots/hopper.toml")
        .unwrap()
        .replace(
            "damping = 1.0",
            "damping = 1.0\nstiffness = 100.0\nspring_reference = -20.0",
        );
    assert_eq!(robot.matches("stiffness = 100.0").count(), 3);
    let robot_path = dir.join("hopper-springs.toml");
    std::fs::write(&robot_path, robot).unwrap();
    let actions = dir.join("actions.jsonl");
    let zero: String = (0..15)
        .map(|t| format!("{{\"seed\":1000000,\"step\":{t},\"action\":[0.0,0.0,0.0]}}\n"))
        .collect();
    std::fs::write(&actions, zero).unwrap();
    let recorded = RecordedActions::read(&actions).unwrap();
    let last_step = |overrides: Vec<String>, tag: &str| {
        let config = Config::resolve("hopper", &overrides).unwrap();
        let (config, env) = EnvRegistry::builtin().resolve(config).unwrap();
        let trace = dir.join(format!("{tag}.jsonl"));
        let physics = PhysicsSettings::from_config(&config.physics);
        replay_actions(&env, &recorded, 1, physics, &trace).unwrap();
        let steps = lines(&trace);
        assert_eq!(
            steps.len(),
            15,
            "{tag}: the episode runs every recorded step"
        );
        steps[14]["observation"].as_array().unwrap().clone()
    };
    let plain = last_step(vec![], "plain");
    let stiff = last_step(
        vec![format!("env.robot=\"{}\"", robot_path.display())],
        "springs",
    );
    // The observation's joint positions are scaled to [-1, 1] over each range (degrees).
    let (mut with_springs, mut without) = (0.0, 0.0);
    for (joint, [lower, upper]) in [[-150.0, 0.0], [-150.0, 0.0], [-45.0, 45.0]]
        .into_iter()
        .enumerate()
    {
        let target = 2.0 * (-20.0 - 0.5 * (lower + upper)) / (upper - lower);
        let off = |obs: &[Value]| (obs[8 + 2 * joint].as_f64().unwrap() - target).abs();
        assert!(
            off(&stiff) < off(&plain),
            "joint {joint}: {} from the reference with springs, {} without",
            off(&stiff),
            off(&plain)
        );
        with_springs += off(&stiff);
        without += off(&plain);
    }
    assert!(
        with_springs < 0.7 * without,
        "{with_springs} from the references with springs, {without} without"
    );
}

/// A slide joint's actuator pushes along its axis: the Hopper with its knee made a vertical
/// slide of ±0.1 m, driven at +1 and at -1 from the same scenario, ends the slide towards
/// opposite ends of its range (observed positions, scaled to [-1, 1], of opposite signs and
/// more than half the range apart), and a hinge beside it stays within its own range.
#[test]
fn a_slide_joint_is_pushed_along_its_axis() {
    let dir = temp_dir("slide");
    std::fs::create_dir_all(&dir).unwrap();
    let hinge = "axis = [0.0, -1.0, 0.0]\nrange = [-150.0, 0.0]\ndamping = 1.0\n\n[[joints]]\nname = \"foot_joint\"";
    let robot = std::fs::read_to_string("assets/robots/hopper.toml").unwrap();
    let leg = robot.find("name = \"leg_joint\"").unwrap();
    let (before, after) = robot.split_at(leg);
    assert!(after.contains(hinge));
    let after = after.replacen(
        hinge,
        "kind = \"slide\"\naxis = [0.0, 0.0, 1.0]\nrange = [-0.1, 0.1]\ndamping = 1.0\n\n[[joints]]\nname = \"foot_joint\"",
        1,
    );
    let robot_path = dir.join("hopper-slide.toml");
    std::fs::write(&robot_path, format!("{before}{after}")).unwrap();
    let run = |push: f32| {
        let actions = dir.join(format!("actions{push}.jsonl"));
        let recording: String = (0..8)
            .map(|t| format!("{{\"seed\":1000000,\"step\":{t},\"action\":[0.0,{push},0.0]}}\n"))
            .collect();
        std::fs::write(&actions, recording).unwrap();
        let recorded = RecordedActions::read(&actions).unwrap();
        let config = Config::resolve(
            "hopper",
            &[format!("env.robot=\"{}\"", robot_path.display())],
        )
        .unwrap();
        let (config, env) = EnvRegistry::builtin().resolve(config).unwrap();
        let trace = dir.join(format!("push{push}.jsonl"));
        let physics = PhysicsSettings::from_config(&config.physics);
        replay_actions(&env, &recorded, 1, physics, &trace).unwrap();
        let steps = lines(&trace);
        steps.last().unwrap()["observation"]
            .as_array()
            .unwrap()
            .clone()
    };
    let (up, down) = (run(1.0), run(-1.0));
    let slide = |obs: &[Value]| obs[8 + 2].as_f64().unwrap();
    assert!(slide(&up) > 0.3, "pushed up: {}", slide(&up));
    assert!(slide(&down) < -0.3, "pushed down: {}", slide(&down));
    assert!(
        slide(&up) - slide(&down) > 1.0,
        "{} apart",
        slide(&up) - slide(&down)
    );
    for obs in [&up, &down] {
        assert!(
            obs[8].as_f64().unwrap().abs() <= 1.05,
            "the thigh within its range"
        );
    }
}

/// With `scenario.push.observe`, the observation's last three entries show the coming push: the
/// steps until it over 100 and its impulse over 10 N·s, counting down to the step it acts in,
/// then zeros; without it the observation is three entries shorter.
#[test]
fn a_push_observed_ahead_counts_down_to_the_step_it_acts_in() {
    let dir = temp_dir("push-observed");
    std::fs::create_dir_all(&dir).unwrap();
    let actions = dir.join("actions.jsonl");
    let lines_in: String = (0..10)
        .map(|t| format!("{{\"seed\":1000000,\"step\":{t},\"action\":[0.0,0.0,0.0]}}\n"))
        .collect();
    std::fs::write(&actions, lines_in).unwrap();
    let recorded = RecordedActions::read(&actions).unwrap();
    let run = |observe: bool| {
        let config = Config::resolve(
            "hopper",
            &[
                "scenario.push.enabled=true".into(),
                format!("scenario.push.observe={observe}"),
                "scenario.push.count=[1,1]".into(),
                "scenario.push.step=[6,6]".into(),
                "scenario.push.impulse=[5.0,5.0]".into(),
                "scenario.push.max_elevation=0.0".into(),
            ],
        )
        .unwrap();
        let (config, env) = EnvRegistry::builtin().resolve(config).unwrap();
        let trace = dir.join(format!("observe-{observe}.jsonl"));
        let physics = PhysicsSettings::from_config(&config.physics);
        replay_actions(&env, &recorded, 1, physics, &trace).unwrap();
        lines(&trace)
    };
    let observed = run(true);
    let blind = run(false);
    assert!(observed.len() >= 8, "{} steps", observed.len());
    for (line, plain) in observed.iter().zip(&blind) {
        let obs: Vec<f64> = line["observation"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(obs.len(), 15 + 3);
        assert_eq!(plain["observation"].as_array().unwrap().len(), 15);
        assert_eq!(
            line["observation"].as_array().unwrap()[..15],
            plain["observation"].as_array().unwrap()[..]
        );
        let t = line["step"].as_u64().unwrap();
        let push = &obs[15..];
        if t <= 6 {
            assert!(
                (push[0] - (6 - t) as f64 / 100.0).abs() < 1e-6,
                "step {t}: {push:?}"
            );
            assert!(
                (push[1].abs() - 0.5).abs() < 1e-6 && push[2].abs() < 1e-6,
                "{push:?}"
            );
        } else {
            assert_eq!(push, [0.0, 0.0, 0.0], "step {t}");
        }
    }
}
