//! The smoke experiment end to end: its run directories, stage 2's arms, and the report with
//! its intervals and headline. The experiment runs once per test binary ([`experiment`]) and
//! the other modules' tests read it too.
//!
//! Its tests share one smoke experiment run once per binary, so they stay in one file of
//! about 700 lines rather than running it again per file.

use coachnet::checkpoint;
use coachnet::config::Config;
use coachnet::registry::builtin;
use coachnet::stats::{Contrast, Interval, seeds_to_resolve};
use coachnet::train::TrainOptions;
use coachnet::train::episode_log::read_episodes;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::support::read_json;

fn smoke() -> Config {
    Config::resolve("smoke", &[]).unwrap()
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
    // Every arm's CoachNet time is reported beside the wall times: each scored every prefix,
    // and each has CoachNet's in-run quality over the stretches of stage 2 and the whole.
    for arm in ["vmc", "adv", "random"] {
        let coach_seconds = &summary["per_arm"][arm]["coach_seconds"];
        assert!(
            coach_seconds["score"].as_f64().unwrap() > 0.0,
            "{arm}: {coach_seconds}"
        );
        let in_run = summary["coach_in_run"][arm].as_array().unwrap();
        assert_eq!(in_run.len(), 4, "{arm}: three stretches and the whole");
        assert!(in_run[3]["episodes"].as_u64().unwrap() > 0, "{arm}");
    }
    let svg = std::fs::read_to_string(out.join("report/test_failures.svg")).unwrap();
    for label in ["VMC", "ADV", "random rejection", "PLR", "learnability"] {
        assert!(svg.contains(label), "{label}");
    }
}

/// What each arm trained on: the accepted episodes that finished and those that failed, summed
/// over the seeds' `metrics.jsonl`, in `summary.json` and in the report.
#[test]
fn the_report_says_how_many_of_each_arms_training_episodes_failed() {
    let out = experiment();
    let summary = read_json(&out.join("report/summary.json"));
    let report = std::fs::read_to_string(out.join("report/report.md")).unwrap();
    assert!(report.contains("## What each arm trained on"), "{report}");
    for arm in ["vmc", "adv", "random", "plr", "learnability"] {
        let (mut finished, mut failed) = (0.0, 0.0);
        for seed in [1, 2] {
            for line in read_lines(&out.join(format!("seed-{seed}/{arm}/metrics.jsonl"))) {
                finished += line["charts/episodes"].as_f64().unwrap();
                failed += line["charts/failures"].as_f64().unwrap();
            }
        }
        let counted = &summary["per_arm"][arm]["training_episodes"];
        assert_eq!(counted["finished"].as_f64(), Some(finished), "{arm}");
        assert_eq!(counted["failed"].as_f64(), Some(failed), "{arm}");
        assert!(finished > 0.0, "{arm} trained on episodes");
        assert_eq!(
            counted["failure_share"].as_f64(),
            Some(failed / finished),
            "{arm}"
        );
        let row = format!(
            "| {arm} | {finished} | {failed} | {:.3} |",
            failed / finished
        );
        assert!(report.contains(&row), "{row} in {report}");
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
/// reading the score its CoachNet gives each prefix, learnability acts on it, PLR replays
/// scenarios and rejects none.
#[test]
fn the_control_arms_reject_and_replay_as_they_should() {
    let out = experiment();
    let lines = |arm: &str| read_lines(&out.join(format!("seed-1/{arm}/metrics.jsonl")));
    let sum = |lines: &[Value], key: &str| -> u64 {
        lines.iter().map(|l| l[key].as_u64().unwrap_or(0)).sum()
    };
    let random = lines("random");
    assert!(sum(&random, "sampler/rejected") > 0, "random rejects");
    // Every arm scores its prefixes, but random rejection's keep probability is the followed
    // rate whatever the score: one probability is shared by prefixes scored differently.
    let judged: Vec<(f32, f32)> = read_episodes(&out.join("seed-1/random"))
        .unwrap()
        .iter()
        .filter_map(|e| Some((e.failure_probability?, e.acceptance_probability?)))
        .filter(|(_, p)| *p < 1.0)
        .collect();
    let rates: std::collections::BTreeSet<u32> = judged.iter().map(|(_, p)| p.to_bits()).collect();
    let scores: std::collections::BTreeSet<u32> = judged.iter().map(|(f, _)| f.to_bits()).collect();
    assert!(
        scores.len() > 2 * rates.len(),
        "{} scores, {} keep probabilities",
        scores.len(),
        rates.len()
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

/// A sweep over stage-2 settings takes each seed's stage 1 from an experiment with the same
/// stage-1 settings: the new experiment runs only its arms, and its VMC (which a keep-rule
/// setting does not touch) trains exactly as the first experiment's did. Stage 1 run with
/// other stage-1 settings is refused with the key that differs.
#[test]
fn a_sweep_takes_stage_1_from_an_experiment_with_the_same_stage_1_settings() {
    let from = experiment();
    let out = crate::support::temp_dir("stage1-from");
    let args = |out: &Path, extra: &'static str| {
        vec![
            "experiment".to_string(),
            "--config".into(),
            "smoke".into(),
            "--seeds".into(),
            "1".into(),
            "--quiet".into(),
            "--out".into(),
            out.display().to_string(),
            "--stage1-from".into(),
            from.display().to_string(),
            "--set".into(),
            "experiment.arms=[\"vmc\",\"adv\"]".into(),
            "--set".into(),
            extra.into(),
        ]
    };
    let run = |args: Vec<String>| {
        std::process::Command::new(env!("CARGO_BIN_EXE_coachnet"))
            .args(args)
            .output()
            .unwrap()
    };
    let swept = run(args(&out, "sampler.mu_ramp_share=0.5"));
    let stderr = String::from_utf8_lossy(&swept.stderr);
    assert!(swept.status.success(), "{stderr}");
    assert!(
        stderr.contains("took the finished stage 1 of seeds [1]"),
        "{stderr}"
    );
    assert!(
        !out.join("jobs/stage1-seed-1.log").exists(),
        "stage 1 did not run again"
    );
    let metrics = |dir: &Path| crate::support::run_metrics(&dir.join("seed-1/vmc"));
    assert_eq!(
        metrics(&out),
        metrics(from),
        "the same VMC, update for update"
    );

    let other = crate::support::temp_dir("stage1-from-other");
    let refused = run(args(&other, "coach.horizon=40"));
    crate::support::fails_saying(&refused, &["ran with another `coach.horizon`"]);
}
