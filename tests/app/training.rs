//! Training end to end on the smoke preset: run directories, determinism, evaluation and
//! checkpoints.

use coachnet::agent::state::AgentMode;
use coachnet::checkpoint;
use coachnet::config::Config;
use coachnet::error::Error;
use coachnet::eval::evaluate_checkpoint;
use coachnet::registry::builtin;
use coachnet::train::{TrainOptions, WALL_CLOCK_KEYS, train};
use serde_json::Value;
use std::path::Path;

use crate::support::{Scratch, read_json, temp_dir};

fn smoke() -> Config {
    Config::resolve("smoke", &[]).unwrap()
}

fn train_smoke(tag: &str, config: &Config) -> Scratch {
    let dir = temp_dir(tag);
    train(
        config,
        &builtin("cartpole").unwrap(),
        &dir,
        &TrainOptions::default(),
    )
    .unwrap();
    dir
}

#[test]
fn a_training_run_writes_its_directory() {
    let config = smoke();
    let dir = train_smoke("smoke", &config);
    for file in ["config.toml", "metrics.jsonl", "summary.json"] {
        assert!(dir.join(file).is_file(), "{file} missing");
    }
    let summary: Value = read_json(&dir.join("summary.json"));
    for key in [
        "env",
        "sampler",
        "env_steps_total",
        "env_steps_accepted",
        "wall_seconds",
        "env_steps_per_second",
        "eval",
    ] {
        assert!(summary.get(key).is_some(), "summary lacks {key}");
    }
    for key in [
        "episodes",
        "failures",
        "mean_return",
        "std_return",
        "mean_length",
    ] {
        assert!(summary["eval"].get(key).is_some(), "eval lacks {key}");
    }
    assert!(summary["env_steps_total"].as_u64().unwrap() >= config.total_steps);
    // Where the time went: every part measured, and the parts add up to the training time.
    let wall = summary["wall_seconds"].as_f64().unwrap();
    let part = |key: &str| summary["time_breakdown"][key].as_f64().unwrap();
    for key in ["simulation", "inference", "update"] {
        assert!(part(key) > 0.0, "{key}: {}", summary["time_breakdown"]);
    }
    let parts = part("simulation") + part("inference") + part("update") + part("bookkeeping");
    assert!(
        (parts - wall).abs() < 1e-6 * wall.max(1.0),
        "{parts} vs {wall}"
    );
    // The process's CPU time over the same intervals: measured, and spent (this process runs
    // other tests beside it, so it is no bound on this run's share).
    let cpu = summary["cpu_seconds"]
        .as_f64()
        .expect("cpu_seconds measured");
    assert!(cpu.is_finite() && cpu > 0.0, "cpu_seconds {cpu}");
    assert_eq!(
        summary["stage_seconds"]["actuate"].as_f64().unwrap()
            + summary["stage_seconds"]["physics"].as_f64().unwrap()
            + summary["stage_seconds"]["observe"].as_f64().unwrap(),
        part("simulation")
    );
    let lines: Vec<Value> = std::fs::read_to_string(dir.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert!(lines.len() >= 5, "one line per update");
    // A line counts the verdicts given since the line before, when they are given, so an
    // accepted episode still running at an update is in the line already: up to every line, at
    // least as many accepted verdicts as finished episodes, more at some line, and never more
    // than the run gave.
    let (mut accepted, mut finished) = (0, 0);
    let mut ahead = false;
    for line in &lines {
        accepted +=
            line["sampler/verdicts"].as_u64().unwrap() - line["sampler/rejected"].as_u64().unwrap();
        finished += line["charts/episodes"].as_u64().unwrap();
        assert!(accepted >= finished, "{line}");
        ahead |= accepted > finished;
    }
    assert!(ahead, "no line counted a verdict before its episode ended");
    assert!(accepted <= summary["verdicts"].as_u64().unwrap());
    assert!(lines[0]["sampler/verdicts"].as_u64().unwrap() >= config.n_envs as u64);
    for key in [
        "charts/episode_return",
        "losses/policy",
        "losses/value",
        "charts/sps",
    ] {
        assert!(lines[0].get(key).is_some(), "metrics lack {key}");
    }
    // Each update takes at least one minibatch step and at most every epoch's.
    let most = (config.ppo.n_epochs * config.ppo.n_minibatches) as u64;
    for line in &lines {
        let steps = line["losses/minibatch_steps"].as_u64().unwrap();
        assert!((1..=most).contains(&steps), "{line}");
    }
    assert_eq!(
        summary["eval"]["episodes"].as_u64().unwrap() as usize,
        config.eval.episodes,
        "the final checkpoint is evaluated on the configured held-out seeds"
    );
    // The resolved config in the run directory reproduces the run's config.
    assert_eq!(Config::load(&dir.join("config.toml")).unwrap(), config);
}

fn strip_wall_clock(mut value: Value) -> Value {
    if let Value::Object(map) = &mut value {
        for key in WALL_CLOCK_KEYS {
            map.remove(*key);
        }
    }
    value
}

fn read_jsonl(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| strip_wall_clock(serde_json::from_str(l).unwrap()))
        .collect()
}

#[test]
fn same_config_and_seed_give_the_same_run() {
    let config = smoke();
    let a = train_smoke("det-a", &config);
    let b = train_smoke("det-b", &config);
    let ma = read_jsonl(&a.join("metrics.jsonl"));
    let mb = read_jsonl(&b.join("metrics.jsonl"));
    assert!(!ma.is_empty());
    assert_eq!(ma, mb, "metrics.jsonl differs between two runs of one seed");
    let sa = strip_wall_clock(read_json(&a.join("summary.json")));
    let sb = strip_wall_clock(read_json(&b.join("summary.json")));
    assert_eq!(sa, sb);
    // And another seed gives another run.
    let c = train_smoke(
        "det-c",
        &Config::resolve("smoke", &["seed=2".into()]).unwrap(),
    );
    assert_ne!(ma, read_jsonl(&c.join("metrics.jsonl")));
}

#[test]
fn a_gsde_run_is_reproducible_explores_otherwise_and_its_checkpoint_evaluates() {
    let gsde = |seed: &str| {
        Config::resolve(
            "smoke",
            &[
                "policy.gsde=true".into(),
                "policy.gsde_resample_every=4".into(),
                format!("seed={seed}"),
            ],
        )
        .unwrap()
    };
    let a = train_smoke("gsde-a", &gsde("1"));
    let b = train_smoke("gsde-b", &gsde("1"));
    let ma = read_jsonl(&a.join("metrics.jsonl"));
    assert!(!ma.is_empty());
    assert_eq!(ma, read_jsonl(&b.join("metrics.jsonl")));
    // Its entropy is gSDE's (state-dependent), not the state-independent Gaussian's.
    let gaussian = train_smoke("gsde-off", &smoke());
    let entropy = |rows: &[Value]| rows[0]["losses/entropy"].as_f64().unwrap();
    assert_ne!(
        entropy(&ma),
        entropy(&read_jsonl(&gaussian.join("metrics.jsonl")))
    );
    // The checkpoint holds the exploration deviations' shape and loads as a gSDE policy.
    let ckpt = checkpoint::load(&a).unwrap();
    assert!(ckpt.manifest.shape.gsde);
    let agent = ckpt
        .to_agent(
            &coachnet::env::Environment::spec(&coachnet::envs::cartpole::CartPole::default()),
            1,
            AgentMode::Evaluate,
        )
        .unwrap();
    assert!(agent.acting.is_gsde());
    assert_eq!(
        agent.acting.log_std.val().dims(),
        [ckpt.manifest.shape.log_std_len()]
    );
    let env = builtin("cartpole").unwrap();
    let physics = coachnet::env::PhysicsSettings::from_config(&ckpt.config.physics);
    let report = evaluate_checkpoint(&env, &ckpt, 4, 500, 2, physics).unwrap();
    assert_eq!(report.episodes, 4);
}

#[test]
fn evaluation_does_not_depend_on_the_number_of_parallel_instances() {
    let dir = train_smoke("eval-par", &smoke());
    let ckpt = checkpoint::load(&dir).unwrap();
    let env = builtin("cartpole").unwrap();
    let physics = coachnet::env::PhysicsSettings::from_config(&ckpt.config.physics);
    let one = evaluate_checkpoint(&env, &ckpt, 6, 500, 1, physics).unwrap();
    let three = evaluate_checkpoint(&env, &ckpt, 6, 500, 3, physics).unwrap();
    assert_eq!(one, three);
    assert_eq!(one.episodes, 6);
}

#[test]
fn broken_checkpoints_are_reported_clearly() {
    let dir = train_smoke("ckpt", &smoke());
    let ckpt_dir = checkpoint::resolve(&dir).unwrap();
    let env = builtin("cartpole").unwrap();
    let spec = coachnet::env::Environment::spec(&coachnet::envs::cartpole::CartPole::default());

    // A good checkpoint loads, as a run directory or as the checkpoint itself.
    assert!(
        checkpoint::load(&dir)
            .unwrap()
            .to_agent(&spec, 2, AgentMode::Evaluate)
            .is_ok()
    );

    let copy = |tag: &str| {
        let target = temp_dir(tag);
        std::fs::create_dir_all(&target).unwrap();
        for entry in std::fs::read_dir(&ckpt_dir).unwrap() {
            let entry = entry.unwrap();
            std::fs::copy(entry.path(), target.join(entry.file_name())).unwrap();
        }
        target
    };

    let missing = copy("ckpt-missing");
    std::fs::remove_file(missing.join("policy.bpk")).unwrap();
    let err = checkpoint::load(&missing)
        .err()
        .expect("missing file")
        .to_string();
    assert!(err.contains("missing policy.bpk"), "{err}");

    let corrupt = copy("ckpt-corrupt");
    std::fs::write(corrupt.join("policy.bpk"), b"not a burnpack").unwrap();
    let err = checkpoint::load(&corrupt)
        .unwrap()
        .to_agent(&spec, 2, AgentMode::Evaluate)
        .err()
        .expect("corrupt")
        .to_string();
    assert!(
        err.contains("policy.bpk") && err.contains("corrupt"),
        "{err}"
    );

    let bad_json = copy("ckpt-json");
    std::fs::write(bad_json.join("agent.json"), b"{ \"format_version\": ").unwrap();
    let err = checkpoint::load(&bad_json)
        .err()
        .expect("corrupt json")
        .to_string();
    assert!(
        err.contains("agent.json") && err.contains("corrupt"),
        "{err}"
    );

    let mismatch = copy("ckpt-dims");
    let text = std::fs::read_to_string(mismatch.join("agent.json")).unwrap();
    let mut manifest: Value = serde_json::from_str(&text).unwrap();
    manifest["shape"]["observation_dim"] = Value::from(7);
    std::fs::write(mismatch.join("agent.json"), manifest.to_string()).unwrap();
    let err = checkpoint::load(&mismatch)
        .unwrap()
        .to_agent(&spec, 2, AgentMode::Evaluate)
        .err()
        .expect("dims");
    assert!(
        matches!(
            err,
            Error::Dimension {
                expected: 4,
                got: 7,
                ..
            }
        ),
        "{err}"
    );

    let nowhere = checkpoint::load(Path::new("/definitely/not/here"))
        .err()
        .expect("absent")
        .to_string();
    assert!(nowhere.contains("does not exist"), "{nowhere}");
    let _ = env;
}

#[test]
fn a_run_never_overwrites_an_existing_run_directory() {
    let config = smoke();
    let dir = train_smoke("no-overwrite", &config);
    let before = std::fs::read(dir.join("summary.json")).unwrap();
    let err = train(
        &config,
        &builtin("cartpole").unwrap(),
        &dir,
        &TrainOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(err, Error::RunDirExists(_)), "{err}");
    assert_eq!(std::fs::read(dir.join("summary.json")).unwrap(), before);
}
