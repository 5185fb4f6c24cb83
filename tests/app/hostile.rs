//! Hostile input, as a new user types it: each is a clear error that names what to fix, before
//! any work is done or anything is written.

use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::OnceLock;

use crate::support::{coachnet, fails_saying, temp_dir};

/// The smoke experiment on `seeds` into `out`, with `--set` overrides.
fn smoke_experiment(seeds: &str, out: &Path, overrides: &[&str]) -> Output {
    let mut args = vec![
        "experiment",
        "--config",
        "smoke",
        "--seeds",
        seeds,
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ];
    for o in overrides {
        args.extend(["--set", o]);
    }
    coachnet(&args)
}

/// A smoke-trained run directory, trained once per test binary into `CARGO_TARGET_TMPDIR`.
fn trained() -> &'static Path {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("hostile-smoke-run");
        if dir.exists() {
            std::fs::remove_dir_all(&dir).unwrap();
        }
        let res = coachnet(&[
            "train",
            "--config",
            "smoke",
            "--quiet",
            "--out",
            dir.to_str().unwrap(),
            "--set",
            "total_steps=1024",
        ]);
        assert!(
            res.status.success(),
            "{}",
            String::from_utf8_lossy(&res.stderr)
        );
        dir
    })
}

/// A copy of the trained run's final checkpoint, to spoil.
fn checkpoint_copy(tag: &str) -> crate::support::Scratch {
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(trained().join("summary.json")).unwrap()).unwrap();
    let source = trained().join(summary["checkpoint"].as_str().unwrap());
    let copy = temp_dir(tag);
    std::fs::create_dir_all(&*copy).unwrap();
    for entry in std::fs::read_dir(&source).unwrap() {
        let entry = entry.unwrap();
        std::fs::copy(entry.path(), copy.join(entry.file_name())).unwrap();
    }
    copy
}

#[test]
fn eval_of_zero_episodes_is_refused() {
    let res = coachnet(&["eval", "--checkpoint", "nowhere", "--episodes", "0"]);
    fails_saying(&res, &["--episodes", "at least 1"]);
}

#[test]
fn eval_seeds_may_not_run_past_the_evaluation_range() {
    let res = coachnet(&[
        "eval",
        "--checkpoint",
        trained().to_str().unwrap(),
        "--episodes",
        "3",
        "--seed-start",
        "18446744073709551614",
    ]);
    fails_saying(&res, &["--seed-start", "largest evaluation seed"]);
}

#[test]
fn zero_instances_steps_and_threads_are_refused() {
    let res = coachnet(&["eval", "--checkpoint", "nowhere", "--n-envs", "0"]);
    fails_saying(&res, &["--n-envs", "at least 1"]);
    let res = coachnet(&["bench", "--env", "cartpole", "--steps", "0"]);
    fails_saying(&res, &["--steps", "at least 1"]);
    let res = coachnet(&["bench", "--env", "cartpole", "--threads", "0"]);
    fails_saying(&res, &["--threads", "at least 1"]);
}

#[test]
fn a_bench_is_of_an_environment_or_of_a_config_and_says_which_flags_go_with_which() {
    let res = coachnet(&["bench"]);
    fails_saying(&res, &["--env", "--config"]);
    let res = coachnet(&["bench", "--config", "smoke", "--n-envs", "4"]);
    fails_saying(&res, &["--config", "cannot be used with", "--n-envs"]);
    let res = coachnet(&["bench", "--env", "cartpole", "--set", "seed=2"]);
    fails_saying(&res, &["--set", "bench --config"]);
    let res = coachnet(&["bench", "--config", "smoke", "--set", "ppo.n_steps=0"]);
    fails_saying(&res, &["ppo.n_steps"]);
}

/// rapier's timers are compiled in only with the `physics-profiler` feature; without it, a
/// profile would print zeros, so it is refused with the build that gives one.
#[cfg(not(feature = "physics-profiler"))]
#[test]
fn a_physics_profile_needs_the_profiler_build() {
    let res = coachnet(&["bench", "--env", "cartpole", "--steps", "100", "--profile"]);
    fails_saying(&res, &["--profile", "--features physics-profiler"]);
}

/// `bench --config` trains the preset for `--steps` and says where the time went, and how fast
/// the simulation alone ran.
#[test]
fn a_training_bench_reports_its_breakdown() {
    let res = coachnet(&["bench", "--config", "smoke", "--steps", "3000", "--json"]);
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&res.stdout).unwrap();
    assert!(report["env_steps"].as_u64().unwrap() >= 3000, "{report}");
    assert!(report["updates"].as_u64().unwrap() >= 1, "{report}");
    let wall = report["wall_seconds"].as_f64().unwrap();
    let parts: f64 = ["simulation", "inference", "update", "bookkeeping"]
        .iter()
        .map(|k| report["breakdown"][k].as_f64().unwrap())
        .sum();
    assert!((parts - wall).abs() < 1e-6 * wall.max(1.0), "{report}");
    assert!(
        report["breakdown"]["update"].as_f64().unwrap() > 0.0,
        "{report}"
    );
    // The simulation alone is the end-to-end rate with the rest of the time taken away.
    let steps = report["env_steps"].as_f64().unwrap();
    let simulation = report["breakdown"]["simulation"].as_f64().unwrap();
    let ceiling = report["simulation_only_steps_per_second"].as_f64().unwrap();
    assert!(
        (ceiling - steps / simulation).abs() < 1e-6 * ceiling,
        "{report}"
    );
    assert!(
        ceiling > report["env_steps_per_second"].as_f64().unwrap(),
        "{report}"
    );
}

#[test]
fn an_experiment_with_a_repeated_seed_is_refused_before_it_runs() {
    let out = temp_dir("hostile-seeds");
    let res = smoke_experiment("1,1", &out, &[]);
    fails_saying(
        &res,
        &["seed 1 appears more than once", "list each seed once"],
    );
    assert!(!out.exists(), "nothing is written");
}

#[test]
fn coach_eval_of_one_scenario_three_times_is_refused() {
    let res = coachnet(&["coach-eval", "--checkpoint", "nowhere", "--seeds", "3,3,3"]);
    fails_saying(&res, &["seed 3 appears more than once"]);
}

/// The Markdown path is opened before any checkpoint is read or episode run.
#[test]
fn coach_eval_to_an_unwritable_markdown_path_fails_at_once() {
    let res = coachnet(&[
        "coach-eval",
        "--checkpoint",
        "nowhere",
        "--markdown",
        "/nonexistent-directory/table.md",
    ]);
    fails_saying(&res, &["creating /nonexistent-directory/table.md"]);
}

#[test]
fn a_checkpoint_whose_config_names_another_environment_is_refused() {
    let copy = checkpoint_copy("hostile-env");
    let path = copy.join("config.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let spoiled = text.replace("name = \"cartpole\"", "name = \"hopper\"");
    assert_ne!(text, spoiled);
    std::fs::write(&path, spoiled).unwrap();
    let res = coachnet(&["eval", "--checkpoint", copy.to_str().unwrap()]);
    fails_saying(&res, &["config.toml", "`hopper`", "trained on `cartpole`"]);
}

#[test]
fn a_garbage_checkpoint_config_names_its_file() {
    let copy = checkpoint_copy("hostile-garbage");
    std::fs::write(copy.join("config.toml"), "this is [not toml").unwrap();
    let res = coachnet(&["eval", "--checkpoint", copy.to_str().unwrap()]);
    fails_saying(&res, &["config.toml"]);
}

/// Values that do not parse name their key, not a line of a document the user never wrote.
#[test]
fn unparsable_override_values_name_their_key() {
    let res = coachnet(&["config", "--set", "seed=18446744073709551616"]);
    let stderr = fails_saying(&res, &["`seed`"]);
    assert!(!stderr.contains("line"), "{stderr}");
    let res = coachnet(&["config", "--set", "ppo.learning_rate="]);
    let stderr = fails_saying(&res, &["`ppo.learning_rate`"]);
    assert!(!stderr.contains("line"), "{stderr}");
}

#[test]
fn a_directory_given_as_config_is_named_as_one() {
    let dir = temp_dir("hostile-dir");
    std::fs::create_dir_all(&*dir).unwrap();
    let res = coachnet(&["config", "--config", dir.to_str().unwrap()]);
    fails_saying(&res, &["is a directory", "TOML file"]);
}

#[test]
fn a_budget_below_one_rollout_is_refused() {
    let out = temp_dir("hostile-budget");
    let res = coachnet(&[
        "train",
        "--config",
        "smoke",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "total_steps=100",
    ]);
    fails_saying(&res, &["total_steps", "one rollout", "512"]);
    assert!(!out.exists());
}

/// Stage 1 of the smoke experiment in one rollout: too few episodes finish for collection to
/// start, and the error says so.
#[test]
fn a_stage_1_that_cannot_start_collecting_says_why() {
    let out = temp_dir("hostile-stage1");
    let res = smoke_experiment("1", &out, &["experiment.stage1_max_steps=532"]);
    fails_saying(
        &res,
        &[
            "episodes finished",
            "last 100",
            "experiment.stage1_max_steps",
        ],
    );
}

/// Stage 1 at its step cap with fewer episodes stored than asked: the run goes on, with a
/// warning that says how many.
#[test]
fn a_stage_1_cut_short_by_its_cap_warns() {
    let out = temp_dir("hostile-cap");
    let res = smoke_experiment(
        "1",
        &out,
        &[
            "experiment.stage1_max_steps=10000",
            "coach.stage1_episodes=5000",
        ],
    );
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(res.status.success(), "{stderr}");
    assert!(
        stderr.contains("warning: seed 1: stage 1 reached its cap")
            && stderr.contains("of the 5000"),
        "{stderr}"
    );
}

/// `coach.stage1_episodes = 0`: stage 1 runs its whole step budget (the paper's protocol) and
/// trains CoachNet on what it stored, without the cap's warning.
#[test]
fn a_stage_1_without_an_episode_count_runs_its_whole_budget() {
    let out = temp_dir("stage1-budget");
    let res = smoke_experiment(
        "1",
        &out,
        &[
            "experiment.stage1_max_steps=10000",
            "coach.stage1_episodes=0",
            "experiment.arms=[\"vmc\"]",
        ],
    );
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(res.status.success(), "{stderr}");
    assert!(!stderr.contains("warning"), "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("seed-1/stage1/summary.json")).unwrap(),
    )
    .unwrap();
    assert!(
        summary["env_steps_total"].as_u64().unwrap() >= 10_000,
        "{summary}"
    );
    assert!(stderr.contains("CoachNet trained on"), "{stderr}");
}
