//! Training end to end on the smoke preset: run directories, determinism, evaluation,
//! checkpoints, and the experiment with its report, predictability and replay.

use coachnet::agent::state::AgentMode;
use coachnet::checkpoint;
use coachnet::config::{CoachKind, Config};
use coachnet::error::Error;
use coachnet::eval::evaluate_checkpoint;
use coachnet::predictability::PrefixEpisode;
use coachnet::registry::builtin;
use coachnet::replay::replay;
use coachnet::stats::{Contrast, Interval, seeds_to_resolve};
use coachnet::train::{TrainOptions, WALL_CLOCK_KEYS, train};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::support::{Scratch, coachnet, copy_tree, fails_saying, read_json, temp_dir};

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

/// The smoke experiment on training seeds 1 and 2, run once per test binary into
/// `CARGO_TARGET_TMPDIR` (left from the last run and replaced here) and shared by the tests
/// below, each of which checks one thing about it.
pub(crate) fn experiment() -> &'static Path {
    static OUT: OnceLock<PathBuf> = OnceLock::new();
    OUT.get_or_init(|| {
        let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("smoke-experiment");
        if out.exists() {
            std::fs::remove_dir_all(&out).unwrap();
        }
        let plan = coachnet::experiment::run_experiment(
            &smoke(),
            &builtin("cartpole").unwrap(),
            &[1, 2],
            &out,
            &TrainOptions::default(),
            None,
        )
        .unwrap();
        assert_eq!(
            plan.jobs.len(),
            2 + 2 * 5 + 1,
            "stage 1 and five arms per seed, the report"
        );
        out
    })
}

fn read_lines(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn an_experiment_leaves_an_ordinary_run_directory_per_seed_and_stage() {
    let out = experiment();
    for seed in [1, 2] {
        for run in ["stage1", "vmc", "adv", "random", "plr", "learnability"] {
            let dir = out.join(format!("seed-{seed}")).join(run);
            assert!(dir.join("summary.json").is_file(), "{}", dir.display());
            assert!(checkpoint::load(&dir).is_ok(), "evaluation works on it");
        }
    }
}

#[test]
fn every_stage_2_arm_is_evaluated_at_the_start_and_at_every_checkpoint() {
    let out = experiment();
    for seed in [1, 2] {
        for run in ["vmc", "adv", "random", "plr", "learnability"] {
            let path = out.join(format!("seed-{seed}/{run}/evaluations.jsonl"));
            let steps: Vec<u64> = coachnet::train::read_evaluations(&path)
                .unwrap()
                .iter()
                .map(|e| e.env_steps)
                .collect();
            assert_eq!(steps, vec![0, 1500, 3000], "checkpoint grid of {run}");
        }
    }
}

/// Stage 2 continues the stage-1 agent at its own learning rate, annealed over its own budget
/// (the smoke preset's stage 1 runs at 1e-3, its stage 2 at the default 3e-4).
#[test]
fn stage_2_runs_at_its_own_annealed_learning_rate() {
    let out = experiment();
    let config = smoke();
    for run in ["vmc", "adv", "random", "plr", "learnability"] {
        let first_update = &read_lines(&out.join(format!("seed-1/{run}/metrics.jsonl")))[0];
        let step = first_update["global_step"].as_f64().unwrap();
        let expected = config.experiment.stage2_learning_rate
            * (1.0 - step / config.experiment.stage2_steps as f64);
        let logged = first_update["charts/learning_rate"].as_f64().unwrap();
        assert!(
            (logged - expected).abs() < 1e-12,
            "{run}: learning rate {logged} at step {step}, expected {expected}"
        );
    }
}

/// Stage 1 stops once 30 episodes are stored, and its checkpoint holds CoachNet and them.
#[test]
fn stage_1_stores_its_episodes_with_coachnet() {
    let out = experiment();
    for seed in [1, 2] {
        let stage1 = checkpoint::load(&out.join(format!("seed-{seed}/stage1"))).unwrap();
        assert!(stage1.to_coach(seed).unwrap().dataset.len() >= 30);
    }
}

#[test]
fn the_report_has_its_plots_and_a_figure_per_checkpoint() {
    let out = experiment();
    for file in [
        "report.md",
        "summary.json",
        "test_failures.svg",
        "test_return.svg",
        "training_return.svg",
        "sampler.svg",
    ] {
        assert!(
            out.join("report").join(file).is_file(),
            "report lacks {file}"
        );
    }
    let summary: Value = read_json(&out.join("report/summary.json"));
    assert_eq!(
        summary["arms"],
        serde_json::json!(["vmc", "adv", "random", "plr", "learnability"])
    );
    assert_eq!(summary["missing_jobs"].as_array().unwrap().len(), 0);
    for arm in ["vmc", "adv", "random", "plr", "learnability"] {
        let scope = &summary["per_arm"][arm];
        assert_eq!(scope["failure_rate"].as_array().unwrap().len(), 3, "{arm}");
        assert_eq!(scope["return_iqm"].as_array().unwrap().len(), 3, "{arm}");
        assert_eq!(scope["failures_per_seed"]["2"].as_array().unwrap().len(), 3);
    }
    // ADV's own CoachNet time is reported beside the wall times: it scored every prefix.
    let coach_seconds = &summary["per_arm"]["adv"]["coach_seconds"];
    assert!(
        coach_seconds["score"].as_f64().unwrap() > 0.0,
        "{coach_seconds}"
    );
    assert_eq!(
        summary["per_arm"]["vmc"]["coach_seconds"]["score"].as_f64(),
        Some(0.0)
    );
    let svg = std::fs::read_to_string(out.join("report/test_failures.svg")).unwrap();
    for label in ["VMC", "ADV", "random rejection", "PLR", "learnability"] {
        assert!(svg.contains(label), "{label}");
    }
}

/// `coachnet report` prints the headline a person reads (each arm's failure rate, its ratio to
/// VMC and the verdict, where the report is) in a few lines; `--json` prints `summary.json`.
#[test]
fn the_report_prints_its_headline_and_the_summary_only_when_asked() {
    let out = experiment();
    let dir = out.to_str().unwrap();
    let res = crate::support::coachnet(&["report", dir]);
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let text = String::from_utf8(res.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines.len() <= 20, "{} lines: {text}", lines.len());
    assert!(
        serde_json::from_str::<Value>(&text).is_err(),
        "the headline is not JSON"
    );
    let summary = read_json(&out.join("report/summary.json"));
    let vmc_rate = summary["per_arm"]["vmc"]["failure_rate"][2]["estimate"]
        .as_f64()
        .unwrap();
    let vmc_row = lines
        .iter()
        .find(|l| l.trim_start().starts_with("VMC "))
        .unwrap();
    assert!(vmc_row.contains(&format!("{vmc_rate:.3}")), "{vmc_row}");
    for (arm, title) in [
        ("adv", "ADV"),
        ("random", "random rejection"),
        ("plr", "PLR"),
    ] {
        let ratio = summary["comparisons"]
            .as_array()
            .unwrap()
            .iter()
            .map(|per_checkpoint| per_checkpoint.as_array().unwrap().last().unwrap())
            .find(|c| c["arm"] == arm)
            .unwrap()["failure_ratio"]["estimate"]
            .as_f64();
        let row = lines
            .iter()
            .find(|l| l.trim_start().starts_with(&format!("{title} ")))
            .unwrap_or_else(|| panic!("no row for {title}: {text}"));
        if let Some(ratio) = ratio {
            assert!(row.contains(&format!("{ratio:.2} [")), "{row}");
        }
        assert!(row.contains("resolved"), "a verdict: {row}");
    }
    assert!(
        lines
            .iter()
            .any(|l| l.starts_with("ADV against random rejection: ")),
        "{text}"
    );
    assert_eq!(
        lines.last().unwrap(),
        &format!(
            "report: {} (tables and plots; summary.json beside it, or --json to print it)",
            out.join("report/report.md").display()
        )
    );
    let res = crate::support::coachnet(&["report", dir, "--json"]);
    assert!(res.status.success());
    assert_eq!(
        serde_json::from_slice::<Value>(&res.stdout).unwrap(),
        summary
    );
}

/// At every checkpoint the report says how sure the comparison is, from each held-out episode
/// that the evaluations keep.
#[test]
fn the_report_gives_intervals_at_every_checkpoint() {
    let out = experiment();
    let config = smoke();
    for run in ["vmc", "adv", "random", "plr", "learnability"] {
        let evals =
            coachnet::train::read_evaluations(&out.join(format!("seed-2/{run}/evaluations.jsonl")))
                .unwrap();
        for e in &evals {
            assert_eq!(e.episodes.len(), config.experiment.eval_episodes);
            let failed = e.episodes.iter().filter(|ep| ep.failed).count();
            assert_eq!(failed, e.eval.failures, "the outcomes are the aggregate's");
        }
    }
    let summary: Value = read_json(&out.join("report/summary.json"));
    let comparisons = summary["comparisons"].as_array().unwrap();
    assert_eq!(comparisons.len(), 4, "every arm but VMC against VMC");
    for (arm, per_checkpoint) in ["adv", "random", "plr", "learnability"]
        .iter()
        .zip(comparisons)
    {
        let per_checkpoint = per_checkpoint.as_array().unwrap();
        assert_eq!(per_checkpoint.len(), 3, "one per checkpoint");
        for c in per_checkpoint {
            assert_eq!(c["arm"], *arm);
            assert_eq!(c["baseline"], "vmc");
            assert_eq!(c["seeds"], 2);
            for key in [
                "baseline_failure_rate",
                "arm_failure_rate",
                "baseline_return_iqm",
                "arm_return_iqm",
                "mean_return_difference",
            ] {
                let (low, high) = (
                    c[key]["low"].as_f64().unwrap(),
                    c[key]["high"].as_f64().unwrap(),
                );
                assert!(low <= high, "{key}: {c}");
            }
            let p = c["probability_fails_less"].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&p));
            // Every arm ran the same held-out scenarios, so the scenario-paired intervals exist,
            // around the same estimates.
            for (key, paired) in [
                ("failure_ratio", "failure_ratio_scenarios_paired"),
                (
                    "mean_return_difference",
                    "mean_return_difference_scenarios_paired",
                ),
            ] {
                assert!(c[paired].is_object(), "{paired}: {c}");
                assert_eq!(c[paired]["estimate"], c[key]["estimate"], "{c}");
                if let (Some(low), Some(high)) =
                    (c[paired]["low"].as_f64(), c[paired]["high"].as_f64())
                {
                    assert!(low <= high, "{paired}: {c}");
                }
            }
        }
    }
    // ADV against each control arm, at every checkpoint, with ADV's own figures the same as in
    // its comparison with VMC (the same episodes, the same statistic).
    let controls = summary["adv_against_controls"].as_array().unwrap();
    assert_eq!(
        controls.len(),
        3,
        "ADV against random, PLR and learnability"
    );
    for (baseline, per_checkpoint) in ["random", "plr", "learnability"].iter().zip(controls) {
        let per_checkpoint = per_checkpoint.as_array().unwrap();
        assert_eq!(per_checkpoint.len(), 3, "one per checkpoint");
        for (k, c) in per_checkpoint.iter().enumerate() {
            assert_eq!(c["arm"], "adv");
            assert_eq!(c["baseline"], *baseline);
            assert_eq!(
                c["arm_failure_rate"]["estimate"],
                comparisons[0][k]["arm_failure_rate"]["estimate"]
            );
            let own = &summary["per_arm"][baseline]["failure_rate"][k]["estimate"];
            assert_eq!(c["baseline_failure_rate"]["estimate"], *own);
            let ratio = c["failure_ratio"]["estimate"].as_f64();
            let (a, b) = (
                c["arm_failure_rate"]["estimate"].as_f64().unwrap(),
                own.as_f64().unwrap(),
            );
            if b > 0.0 {
                assert!((ratio.unwrap() - a / b).abs() < 1e-12, "{c}");
            }
        }
    }
    // The bands of the plots are the intervals of each arm's own failure rate.
    for arm in ["vmc", "plr"] {
        for i in summary["per_arm"][arm]["failure_rate"].as_array().unwrap() {
            assert!(i["low"].as_f64().unwrap() <= i["estimate"].as_f64().unwrap());
            assert!(i["estimate"].as_f64().unwrap() <= i["high"].as_f64().unwrap());
        }
    }
    // Each arm's last checkpoint against the stage-1 agent it started from: its own failure
    // rates at the first and last checkpoints, and their ratio.
    let progress = summary["stage2_progress"].as_array().unwrap();
    assert_eq!(progress.len(), 5, "one per arm");
    for (arm, p) in ["vmc", "adv", "random", "plr", "learnability"]
        .iter()
        .zip(progress)
    {
        let own = summary["per_arm"][arm]["failure_rate"].as_array().unwrap();
        assert_eq!(p["arm"], *arm);
        assert_eq!(p["env_steps"], 3000);
        assert_eq!(p["seeds"], 2);
        assert_eq!(p["start_failure_rate"]["estimate"], own[0]["estimate"]);
        assert_eq!(p["end_failure_rate"]["estimate"], own[2]["estimate"]);
        let (start, end) = (
            own[0]["estimate"].as_f64().unwrap(),
            own[2]["estimate"].as_f64().unwrap(),
        );
        if start > 0.0 {
            let ratio = p["failure_ratio"]["estimate"].as_f64().unwrap();
            assert!((ratio - end / start).abs() < 1e-12, "{p}");
        }
    }
    // Over the last checkpoints (the smoke run has two after stage 2's start, fewer than the
    // window): each scenario's outcomes averaged, so each arm's rate is the mean of its rates
    // at those checkpoints, and the ratio is theirs.
    let grid = summary["checkpoints"].as_array().unwrap();
    let window = &summary["final_window"];
    assert_eq!(window["checkpoints"].as_array().unwrap()[..], grid[1..]);
    let windowed = window["comparisons"].as_array().unwrap();
    assert_eq!(windowed.len(), 4, "every arm but VMC against VMC");
    assert_eq!(window["adv_against_controls"].as_array().unwrap().len(), 3);
    let mean_rate = |arm: &str| -> f64 {
        let own = summary["per_arm"][arm]["failure_rate"].as_array().unwrap();
        (own[1]["estimate"].as_f64().unwrap() + own[2]["estimate"].as_f64().unwrap()) / 2.0
    };
    for (arm, c) in ["adv", "random", "plr", "learnability"]
        .iter()
        .zip(windowed)
    {
        assert_eq!((&c["arm"], &c["baseline"]), (&json!(arm), &json!("vmc")));
        assert_eq!(c["env_steps"], 3000);
        let (a, b) = (mean_rate(arm), mean_rate("vmc"));
        assert!((c["arm_failure_rate"]["estimate"].as_f64().unwrap() - a).abs() < 1e-12);
        assert!((c["baseline_failure_rate"]["estimate"].as_f64().unwrap() - b).abs() < 1e-12);
        if b > 0.0 {
            let ratio = c["failure_ratio"]["estimate"].as_f64().unwrap();
            assert!((ratio - a / b).abs() < 1e-12, "{c}");
        }
        assert!(c["failure_ratio_scenarios_paired"].is_object(), "{c}");
    }
    let md = std::fs::read_to_string(out.join("report/report.md")).unwrap();
    assert!(md.contains("## Over the last 2 checkpoints"), "{md}");
    // Each arm's failure profile at the last checkpoint: at every threshold, the share of its
    // seeds whose own held-out failure rate there is at most the threshold.
    let profiles = summary["failure_profile"].as_array().unwrap();
    assert_eq!(profiles.len(), 5, "one per arm");
    let episodes = config.experiment.eval_episodes as f64;
    for (arm, p) in ["vmc", "adv", "random", "plr", "learnability"]
        .iter()
        .zip(profiles)
    {
        assert_eq!(
            (&p["arm"], &p["env_steps"], &p["seeds"]),
            (&json!(arm), &json!(3000), &json!(2))
        );
        let rates: Vec<f64> = summary["per_arm"][arm]["failures_per_seed"]
            .as_object()
            .unwrap()
            .values()
            .map(|f| f[2].as_f64().unwrap() / episodes)
            .collect();
        let thresholds = p["thresholds"].as_array().unwrap();
        let share = p["share"].as_array().unwrap();
        assert_eq!((thresholds.len(), share.len()), (101, 101));
        let mut before = 0.0;
        for (t, s) in thresholds.iter().zip(share) {
            let t = t.as_f64().unwrap();
            let at_most = rates.iter().filter(|&&r| r <= t).count() as f64 / 2.0;
            let estimate = s["estimate"].as_f64().unwrap();
            assert_eq!(estimate, at_most, "{arm} at {t}: {p}");
            assert!(estimate >= before, "{arm}: the profile never falls");
            assert!(
                s["low"].as_f64().unwrap() <= estimate && estimate <= s["high"].as_f64().unwrap()
            );
            before = estimate;
        }
        assert_eq!(
            before, 1.0,
            "every seed fails on at most all of its episodes"
        );
    }
    assert!(md.contains("## Failure profile at 3000 steps"), "{md}");
    // Each arm's prefixes judged and rejected, from its runs' own summaries; VMC rejects none.
    for arm in ["vmc", "adv", "random", "plr", "learnability"] {
        let (mut judged, mut rejected) = (0, 0);
        for seed in [1, 2] {
            let run: Value = read_json(&out.join(format!("seed-{seed}/{arm}/summary.json")));
            judged += run["verdicts"].as_u64().unwrap();
            rejected += run["episodes_rejected"].as_u64().unwrap();
        }
        let prefixes = &summary["per_arm"][arm]["prefixes"];
        assert_eq!(
            prefixes,
            &json!({"judged": judged, "rejected": rejected}),
            "{arm}"
        );
        assert!(judged > 0, "{arm} judged its episodes' prefixes");
    }
    assert_eq!(summary["per_arm"]["vmc"]["prefixes"]["rejected"], 0);
    assert!(out.join("report/failure_profile.svg").is_file());
    // Table 1 within agent versions: every version of every seed, summarised, and in the text
    // one row each; the pooled calibration holds every held-out episode.
    let mut versions = 0;
    let mut most_versions = 0;
    let mut rows = Vec::new();
    let mut held_out = 0;
    for seed in [1, 2] {
        let table: coachnet::coach::metrics::StageOneTable = serde_json::from_str(
            &std::fs::read_to_string(out.join(format!("seed-{seed}/coach_eval.json"))).unwrap(),
        )
        .unwrap();
        versions += table.versions.len();
        most_versions = most_versions.max(table.versions.len());
        held_out += table.pooled.episodes;
        for v in &table.versions {
            rows.push(format!(
                "| {seed} | {} | {}/{} |",
                v.age, v.report.failed, v.report.episodes
            ));
        }
    }
    let within = &summary["coach_eval"]["within_version"];
    assert_eq!(within["versions"].as_u64().unwrap() as usize, versions);
    assert!(within["with_both_outcomes"].as_u64().unwrap() as usize <= versions);
    // By place: one entry per place up to the seed with most versions, each holding every
    // seed's version at that place, so together every version once.
    let by_position = summary["coach_eval"]["within_version_by_position"]
        .as_array()
        .unwrap();
    assert_eq!(by_position.len(), most_versions);
    let placed: u64 = by_position
        .iter()
        .map(|w| w["versions"].as_u64().unwrap())
        .sum();
    assert_eq!(placed as usize, versions);
    for predictor in ["wsp", "mlp"] {
        let bins = summary["coach_eval"]["calibration"][predictor]
            .as_array()
            .unwrap();
        assert_eq!(bins.len(), 10);
        let counted: u64 = bins.iter().map(|b| b["count"].as_u64().unwrap()).sum();
        assert_eq!(counted as usize, held_out, "{predictor}");
    }
    let md = std::fs::read_to_string(out.join("report/report.md")).unwrap();
    for row in &rows {
        assert!(md.contains(row.as_str()), "{row}: {md}");
    }
    assert!(md.contains("Within one agent version"), "{md}");
    assert_eq!(
        md.contains("By the version's place among its seed's versions"),
        most_versions > 1,
        "{md}"
    );
    assert!(
        md.contains("Calibration, every seed's held-out episodes together"),
        "{md}"
    );
    assert!(md.contains("## How sure: 95 % intervals"), "{md}");
    assert!(
        md.contains("## Did stage 2 move the agents?") && md.contains("| VMC | 2 | "),
        "{md}"
    );
    assert!(md.contains("## ADV against the control arms"), "{md}");
    assert!(md.contains("against **random rejection**"), "{md}");
    for (label, per_checkpoint) in ["ADV (CoachNet)", "random rejection", "PLR", "learnability"]
        .iter()
        .zip(comparisons)
    {
        let start =
            format!("- **{label}** against **VMC** at 3000 steps, over 2 seeds: failure ratio");
        let line = md
            .lines()
            .find(|l| l.starts_with(&start))
            .unwrap_or_else(|| panic!("{label}: {md}"));
        // An unresolved comparison says how many seeds would resolve it at its estimate, and a
        // resolved one says nothing of the kind.
        let last = per_checkpoint.as_array().unwrap().last().unwrap();
        let notes: Vec<String> = [
            ("failure_ratio", Contrast::Ratio),
            ("mean_return_difference", Contrast::Difference),
        ]
        .iter()
        .filter_map(|(key, contrast)| {
            // JSON writes an infinite end (a baseline that never failed) as null.
            let end = |name: &str| last[*key][name].as_f64().unwrap_or(f64::NAN);
            let interval = Interval {
                estimate: end("estimate"),
                low: end("low"),
                high: end("high"),
            };
            seeds_to_resolve(&interval, *contrast, 2)
        })
        .map(|n| match n {
            n if n > 1000 => "more than 1000 seeds would resolve it at this estimate".into(),
            n => format!("about {n} seeds would resolve it at this estimate"),
        })
        .collect();
        assert_eq!(
            line.matches("seeds would resolve it at this estimate")
                .count(),
            notes.len(),
            "{line}"
        );
        for note in &notes {
            assert!(line.contains(note.as_str()), "{note}: {line}");
        }
    }
}

/// The controls do what they say: random rejection follows ADV's acceptance rate without
/// scoring a prefix, learnability scores every prefix, PLR replays scenarios and rejects none.
#[test]
fn the_control_arms_reject_and_replay_as_they_should() {
    let out = experiment();
    let lines = |arm: &str| read_lines(&out.join(format!("seed-1/{arm}/metrics.jsonl")));
    let sum = |lines: &[Value], key: &str| -> u64 {
        lines.iter().map(|l| l[key].as_u64().unwrap_or(0)).sum()
    };
    let random = lines("random");
    assert!(sum(&random, "sampler/rejected") > 0, "random rejects");
    assert!(
        random.iter().all(|l| l["sampler/mean_f"].is_null()),
        "and scores nothing"
    );
    let learnability = lines("learnability");
    assert!(learnability.iter().any(|l| l["sampler/mean_f"].is_number()));
    let plr = lines("plr");
    assert_eq!(sum(&plr, "sampler/rejected"), 0, "PLR rejects nothing");
    let last = plr.last().unwrap();
    assert!(
        last["plr/replays"].as_u64().unwrap() > 0,
        "PLR replays: {last}"
    );
    assert!(last["plr/buffer_fill"].as_f64().unwrap() > 0.0);
    let plr_seeds: std::collections::HashSet<u64> =
        coachnet::train::read_evaluations(&out.join("seed-1/plr/evaluations.jsonl")).unwrap()[0]
            .episodes
            .iter()
            .map(|e| e.seed)
            .collect();
    assert_eq!(plr_seeds.len(), 5, "evaluation stays on the held-out seeds");
}

#[test]
fn adv_scores_prefixes_while_mu_rises() {
    let adv = read_lines(&experiment().join("seed-1/adv/metrics.jsonl"));
    assert!(adv.iter().any(|l| l["sampler/mean_f"].is_number()));
    assert!(
        adv.windows(2)
            .all(|w| w[1]["sampler/mu"].as_f64() >= w[0]["sampler/mu"].as_f64())
    );
}

/// How much the scenario decides the stage-1 agent's failures: every seed run `repeats` times,
/// the same figures on a second call; with mean actions each scenario always or never fails.
#[test]
fn predictability_counts_every_repeat_and_is_reproducible() {
    let stage1 = checkpoint::load(&experiment().join("seed-1/stage1")).unwrap();
    let measure = |mode| {
        coachnet::predictability::measure_predictability(
            &builtin("cartpole").unwrap(),
            &stage1,
            &[7, 8, 9, 10],
            3,
            4,
            coachnet::env::PhysicsSettings::from_config(&stage1.config.physics),
            mode,
            None,
        )
        .unwrap()
        .0
    };
    let predictability = measure(AgentMode::Explore);
    assert_eq!(predictability.coach, None);
    assert_eq!(predictability.scenarios.len(), 4);
    assert!(predictability.scenarios.iter().all(|s| s.episodes == 3));
    let failures: usize = predictability.scenarios.iter().map(|s| s.failures).sum();
    assert_eq!(predictability.failure_rate, failures as f64 / 12.0);
    assert!((0.0..=1.0).contains(&predictability.scenario_share));
    assert_eq!(measure(AgentMode::Explore), predictability);
    // With CoachNet: the same episodes, each scored once, with the same labels.
    let (scored, episodes) = coachnet::predictability::measure_predictability(
        &builtin("cartpole").unwrap(),
        &stage1,
        &[7, 8, 9, 10],
        3,
        4,
        coachnet::env::PhysicsSettings::from_config(&stage1.config.physics),
        AgentMode::Explore,
        Some(&stage1),
    )
    .unwrap();
    let table = scored.coach.as_ref().expect("CoachNet's table");
    assert_eq!((table.episodes, table.failed), (12, failures));
    assert_eq!(scored.scenarios, predictability.scenarios);
    // Four scenarios cannot fill five scenario-grouped folds: no baseline rather than a leaky one.
    assert_eq!(scored.prefix_baseline_auc, None);
    // Every episode comes back with its prefix and the scores the table was built from.
    let (l, s) = (
        stage1.config.sampler.prefix_len,
        stage1.manifest.shape.observation_dim,
    );
    assert_eq!(episodes.len(), 12);
    assert_eq!(episodes.iter().filter(|e| e.failed).count(), failures);
    for seed in [7, 8, 9, 10] {
        assert_eq!(episodes.iter().filter(|e| e.seed == seed).count(), 3);
    }
    assert!(episodes.iter().all(|e| e.phi.len() == l
        && e.prefix.len() == l
        && e.prefix.iter().all(|row| row.len() == s)
        && e.length >= l));
    assert!(
        episodes
            .iter()
            .all(|e| e.wsp.is_some_and(|p| (0.0..=1.0).contains(&p))
                && e.mlp.is_some_and(|p| (0.0..=1.0).contains(&p)))
    );
    let mean_on_failed = episodes
        .iter()
        .filter(|e| e.failed)
        .map(|e| f64::from(e.wsp.unwrap()))
        .sum::<f64>()
        / failures.max(1) as f64;
    match (table.wsp.mean_p_fail_on_failed, failures) {
        (Some(mean), 1..) => assert!(
            (mean - mean_on_failed).abs() < 1e-6,
            "{mean} {mean_on_failed}"
        ),
        (None, 0) => {}
        other => panic!("the table's mean on failed episodes and the failures disagree: {other:?}"),
    }
    // Stored episodes, read back from their file, score as they scored when they ran, and an
    // episode that does not fit the CoachNet is refused with what is wrong.
    let file = temp_dir("prefix-episodes");
    std::fs::create_dir_all(&*file).unwrap();
    let file = file.join("episodes.jsonl");
    let lines: Vec<String> = episodes
        .iter()
        .map(|e| serde_json::to_string(e).unwrap())
        .collect();
    std::fs::write(&file, lines.join("\n") + "\n").unwrap();
    let read = coachnet::predictability::read_prefix_episodes(&file).unwrap();
    assert_eq!(read, episodes);
    let coach = stage1.to_coach(stage1.config.seed).unwrap();
    let rescored = coachnet::predictability::score_prefix_episodes(&coach, &read).unwrap();
    let stored = |p: fn(&PrefixEpisode) -> Option<f32>| -> Vec<f32> {
        episodes.iter().map(|e| p(e).unwrap()).collect()
    };
    assert_eq!(rescored.wsp, stored(|e| e.wsp));
    assert_eq!(rescored.mlp, stored(|e| e.mlp));
    assert_eq!(
        rescored.labels,
        episodes.iter().map(|e| e.failed).collect::<Vec<_>>()
    );
    let mut short = read.clone();
    short[1].prefix[0].pop();
    let err = coachnet::predictability::score_prefix_episodes(&coach, &short)
        .expect_err("a short state is refused")
        .to_string();
    assert!(
        err.contains("episode 2") && err.contains("prefix state"),
        "{err}"
    );
    std::fs::write(&file, format!("{}\n{{\"seed\": 7}}\n", lines[0])).unwrap();
    let err = coachnet::predictability::read_prefix_episodes(&file)
        .expect_err("a truncated line is refused")
        .to_string();
    assert!(err.contains("line 2"), "{err}");

    let deterministic = measure(AgentMode::Evaluate);
    assert!(
        deterministic
            .scenarios
            .iter()
            .all(|s| s.failures == 0 || s.failures == s.episodes),
        "{deterministic:?}"
    );
}

/// `coach-train` with the checkpoint's own settings gives stage 1's CoachNet again, prediction
/// for prediction, beside the same agent; changed settings give another; what the stored
/// episodes were recorded under, other sections and a store-less checkpoint are refused.
#[test]
fn coach_train_gives_stage_ones_coachnet_again_and_takes_changed_settings() {
    let stage1 = experiment().join("seed-1/stage1");
    let source = checkpoint::load(&stage1).unwrap();
    let scratch = temp_dir("coach-train");
    std::fs::create_dir_all(&*scratch).unwrap();
    let path = |name: &str| scratch.join(name);
    let run = |out: &Path, sets: &[&str]| {
        let mut args = vec![
            "coach-train",
            "--checkpoint",
            stage1.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        for set in sets {
            args.extend(["--set", set]);
        }
        coachnet(&args)
    };
    let res = run(&path("same"), &[]);
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let original = source.to_coach(1).unwrap();
    let records: Vec<_> = original.dataset.records.iter().cloned().collect();
    assert!(!records.is_empty());
    let again = checkpoint::load(&path("same")).unwrap();
    let again_coach = again.to_coach(1).unwrap();
    for kind in [CoachKind::Wsp, CoachKind::Mlp] {
        assert_eq!(
            again_coach.predict_records(kind, &records),
            original.predict_records(kind, &records),
            "{kind:?}"
        );
    }
    assert_eq!(again_coach.dataset.records, original.dataset.records);
    for file in ["policy.bpk", "agent.json"] {
        assert_eq!(
            std::fs::read(again.dir.join(file)).unwrap(),
            std::fs::read(source.dir.join(file)).unwrap(),
            "{file}"
        );
    }

    let steps = 2 * source.config.coach.train_steps;
    let res = run(
        &path("longer"),
        &[
            &format!("coach.train_steps={steps}"),
            "coach.learning_rate=0.003",
        ],
    );
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let longer = checkpoint::load(&path("longer")).unwrap();
    assert_eq!(longer.config.coach.train_steps, steps);
    assert_eq!(longer.config.ppo, source.config.ppo);
    assert_ne!(
        longer
            .to_coach(1)
            .unwrap()
            .predict_records(CoachKind::Wsp, &records),
        original.predict_records(CoachKind::Wsp, &records)
    );

    // An ensemble: its members in their own files, scored as their mean; a checkpoint that
    // lost one member's file is refused, naming the file.
    let res = run(&path("ensemble"), &["coach.ensemble=3"]);
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let ensemble = checkpoint::load(&path("ensemble")).unwrap();
    let coach = ensemble.to_coach(1).unwrap();
    let (l, s) = (coach.dims.prefix_len, coach.dims.state_dim);
    let prefixes: Vec<(&[f32], &[f32])> = records
        .iter()
        .map(|r| (&r.states[..l * s], &r.phi[..l]))
        .collect();
    for kind in [CoachKind::Wsp, CoachKind::Mlp] {
        let members = coach.member_predictions(kind, &prefixes);
        assert_eq!(members.len(), 3, "{kind:?}");
        let mean = coach.predict(kind, &prefixes);
        for (i, p) in mean.iter().enumerate() {
            let hand = members.iter().map(|m| m[i]).sum::<f32>() / 3.0;
            assert!((p - hand).abs() < 1e-6, "{kind:?} {i}: {p} against {hand}");
        }
    }
    // `coach-eval --episodes` scores stored episodes with it, none run again.
    let episodes_file = path("store.jsonl");
    let lines: Vec<String> = records
        .iter()
        .map(|r| {
            serde_json::to_string(&PrefixEpisode {
                seed: r.seed,
                length: r.length,
                failed: r.failed,
                phi: r.phi[..l].to_vec(),
                prefix: r.states[..l * s].chunks(s).map(<[f32]>::to_vec).collect(),
                wsp: None,
                mlp: None,
            })
            .unwrap()
        })
        .collect();
    std::fs::write(&episodes_file, lines.join("\n")).unwrap();
    let res = coachnet(&[
        "coach-eval",
        "--checkpoint",
        stage1.to_str().unwrap(),
        "--coach",
        path("ensemble").to_str().unwrap(),
        "--episodes",
        episodes_file.to_str().unwrap(),
    ]);
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let table: Value = serde_json::from_slice(&res.stdout).unwrap();
    let expected = coachnet::coach::metrics::ScoredEpisodes {
        wsp: coach.predict(CoachKind::Wsp, &prefixes),
        mlp: coach.predict(CoachKind::Mlp, &prefixes),
        labels: records.iter().map(|r| r.failed).collect(),
    }
    .report(coach.dims.horizon);
    assert_eq!(table["episodes"], records.len());
    assert_eq!(table["wsp"]["brier"], serde_json::json!(expected.wsp.brier));
    assert_eq!(table["mlp"]["auc"], serde_json::json!(expected.mlp.auc));
    std::fs::remove_file(ensemble.dir.join("coach_wsp_2.bpk")).unwrap();
    let err = checkpoint::load(&path("ensemble"))
        .unwrap()
        .to_coach(1)
        .err()
        .expect("a missing member is refused")
        .to_string();
    assert!(
        err.contains("coach_wsp_2.bpk") && err.contains("coach.ensemble = 3"),
        "{err}"
    );

    fails_saying(
        &run(&path("ppo"), &["ppo.learning_rate=0.1"]),
        &["--set ppo.learning_rate=0.1", "`coach.*` keys"],
    );
    fails_saying(
        &run(&path("horizon"), &["coach.horizon=7"]),
        &["coach.horizon = 7", "recorded with coach.horizon"],
    );
    fails_saying(&run(&path("same"), &[]), &["already exists"]);
    let first = std::fs::read_dir(stage1.join("checkpoints"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .min_by_key(|p| {
            p.file_name()
                .unwrap()
                .to_str()
                .unwrap()
                .parse::<u64>()
                .unwrap()
        })
        .unwrap();
    let res = coachnet(&[
        "coach-train",
        "--checkpoint",
        first.to_str().unwrap(),
        "--out",
        path("periodic").to_str().unwrap(),
    ]);
    assert!(!res.status.success());
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(
        stderr.contains("holds no CoachNet"),
        "a checkpoint without the episode store: {stderr}"
    );
    for refused in ["ppo", "horizon", "periodic"] {
        assert!(!path(refused).exists(), "{refused} wrote its output");
    }

    // A CoachNet that reads another prefix than the agent's episodes have is refused, by
    // coach-eval and by predictability alike.
    let other = path("other-prefix");
    std::fs::create_dir_all(&other).unwrap();
    copy_tree(&source.dir, &other);
    let config = std::fs::read_to_string(other.join("config.toml")).unwrap();
    let l = source.config.sampler.prefix_len;
    let changed = config.replace(
        &format!("prefix_len = {l}\n"),
        &format!("prefix_len = {}\n", l + 1),
    );
    assert_ne!(changed, config);
    std::fs::write(other.join("config.toml"), changed).unwrap();
    for command in ["coach-eval", "predictability"] {
        let res = coachnet(&[
            command,
            "--checkpoint",
            other.to_str().unwrap(),
            "--coach",
            stage1.to_str().unwrap(),
            "--seeds",
            "7,8",
        ]);
        fails_saying(
            &res,
            &["its CoachNet reads (state size, prefix length, horizon)"],
        );
    }
}

/// Replay on the ADV checkpoint: the K scenarios CoachNet ranks highest, in that order, and
/// each the same episode when replayed on its own.
#[test]
fn replay_ranks_the_hardest_scenarios_and_reproduces_each() {
    let adv_checkpoint = checkpoint::load(&experiment().join("seed-1/adv")).unwrap();
    let seeds: Vec<u64> = (3_000_000..3_000_012).collect();
    let env = builtin("cartpole").unwrap();
    let hardest = replay(&env, &adv_checkpoint, &seeds, Some(4), 5, None).unwrap();
    assert_eq!(hardest.len(), 4);
    let mut picked: Vec<u64> = hardest.iter().map(|e| e.seed).collect();
    assert!(picked.iter().all(|s| seeds.contains(s)), "{picked:?}");
    picked.sort();
    picked.dedup();
    assert_eq!(picked.len(), 4, "four different scenarios: {hardest:?}");
    assert!(
        hardest
            .windows(2)
            .all(|w| w[0].predicted_failure >= w[1].predicted_failure)
    );
    let again = replay(&env, &adv_checkpoint, &[hardest[2].seed], None, 1, None).unwrap();
    assert_eq!(
        (again[0].length, again[0].episode_return, &again[0].outcome),
        (
            hardest[2].length,
            hardest[2].episode_return,
            &hardest[2].outcome
        )
    );
    assert!(
        replay(&env, &adv_checkpoint, &seeds, Some(4), 5, None).unwrap() == hardest,
        "replay is deterministic"
    );
}
