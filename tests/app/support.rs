//! Helpers shared by the integration tests.

use bevy::prelude::*;
use coachnet::env::PhysicsSettings;
use coachnet::envs::cartpole::CartPole;
use coachnet::envs::factory::EnvFactory;
use coachnet::episode::{PipelineSettings, ScenarioSource};
use coachnet::pipeline::plugin::CoachNetPlugin;
use coachnet::sampler::AcceptanceRule;
use std::path::{Path, PathBuf};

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
    EnvFactory::environment(CartPole { substeps })
}

/// A path that does not exist yet, inside a private temporary directory that is deleted (with
/// whatever the test wrote there) when this value is dropped, pass or fail.
///
/// The path itself is left for the code under test to create, because runs refuse to write
/// into an existing directory.
pub struct Scratch {
    _root: tempfile::TempDir,
    path: PathBuf,
}

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.path
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.path
    }
}

/// A fresh, not yet existing path named `tag` (see [`Scratch`]).
pub fn temp_dir(tag: &str) -> Scratch {
    let root = tempfile::Builder::new()
        .prefix(&format!("coachnet-test-{tag}-"))
        .tempdir()
        .expect("a temporary directory");
    let path = root.path().join(tag);
    Scratch { _root: root, path }
}

/// A JSON file of a run (`summary.json`, a report's `summary.json`), parsed.
pub fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{} is not JSON: {e}", path.display()))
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

/// Runs the `coachnet` binary with `args`.
pub fn coachnet(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_coachnet"))
        .args(args)
        .output()
        .expect("run coachnet")
}

/// Asserts that the command failed and that its stderr holds every one of `needles`; returns
/// the stderr.
pub fn fails_saying(res: &std::process::Output, needles: &[&str]) -> String {
    let stderr = String::from_utf8_lossy(&res.stderr).into_owned();
    assert!(!res.status.success(), "succeeded: {stderr}");
    for needle in needles {
        assert!(stderr.contains(needle), "stderr lacks `{needle}`: {stderr}");
    }
    stderr
}

/// Copies everything under `from` into `to`, as `cp -a` does.
pub fn copy_tree(from: &Path, to: &Path) {
    let copied = std::process::Command::new("cp")
        .args(["-a", &format!("{}/.", from.display()), to.to_str().unwrap()])
        .status()
        .unwrap();
    assert!(copied.success());
}

/// Starts the `coachnet` binary with `args`, its standard error piped.
pub fn spawn(args: &[&str]) -> std::process::Child {
    std::process::Command::new(env!("CARGO_BIN_EXE_coachnet"))
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// The arguments of the smoke experiment on training seeds 1 and 2 into `out`, then `extra`.
pub fn smoke_experiment_args<'a>(out: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "experiment",
        "--config",
        "smoke",
        "--seeds",
        "1,2",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    args
}

/// An experiment's report figures, timing aside.
pub fn report_figures(out: &Path) -> serde_json::Value {
    coachnet::report::report_figures(&read_json(&out.join("report/summary.json")))
}

/// A run's `metrics.jsonl`, its wall-clock figures aside.
pub fn run_metrics(run: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(run.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|line| {
            let mut value: serde_json::Value = serde_json::from_str(line).unwrap();
            for key in coachnet::train::WALL_CLOCK_KEYS {
                value.as_object_mut().unwrap().remove(*key);
            }
            value
        })
        .collect()
}

/// Runs the `coachnet` binary with `args`, which must succeed (the logs of any job its error
/// names are in the message); returns its stderr.
pub fn succeeds(args: &[&str]) -> String {
    let res = coachnet(args);
    let stderr = String::from_utf8_lossy(&res.stderr).into_owned();
    assert!(
        res.status.success(),
        "{args:?}: {stderr}{}",
        logs_named_in(&stderr)
    );
    stderr
}

/// The job logs that `stderr` points to, so that a failed job's own error is in the message.
pub fn logs_named_in(stderr: &str) -> String {
    stderr
        .split_whitespace()
        .map(|word| word.trim_end_matches([';', ',']))
        .filter(|word| word.ends_with(".log"))
        .filter_map(|path| {
            let log = std::fs::read_to_string(path).ok()?;
            Some(format!("\n--- {path}:\n{log}"))
        })
        .collect()
}

/// CoachNet's settings for a run from a fresh agent that does not fine-tune; `collect`: whether
/// finished episodes are stored from the first step.
pub fn coach_settings(collect: bool) -> coachnet::coach_ecs::state::CoachSettings {
    coachnet::coach_ecs::state::CoachSettings {
        age_offset: 0,
        age_frozen: false,
        phi_scale: 1e6,
        collect,
        finetune: None,
    }
}

/// CoachNet in a training run with `settings` and `scores`, and none of stage 1's controls (no
/// collection threshold, no record target, no training at the end).
pub fn coach_setup(
    coach: coachnet::coach::predictor::Coach,
    settings: coachnet::coach_ecs::state::CoachSettings,
    scores: Option<coachnet::coach_ecs::state::ScoreSource>,
) -> coachnet::train::CoachSetup {
    coachnet::train::CoachSetup {
        coach,
        settings,
        scores,
        collect_after_return: None,
        stop_after_records: None,
        train_at_end: None,
    }
}
