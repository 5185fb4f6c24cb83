//! The experiment report: SVG plots (plotters), `report.md` and `summary.json`.

use plotters::prelude::*;
use serde_json::{Map, Value, json};
use std::path::{Path, PathBuf};

use crate::coach::metrics::{
    CalibrationBin, StageOneTable, WithinVersion, calibration_markdown, pooled_calibration,
    within_version, within_version_by_position,
};
use crate::config::{Arm, Config};
use crate::error::{Error, Result};
use crate::report::intervals::{
    BOOTSTRAP_REPS, CONFIDENCE, CheckpointIntervals, Stage2Progress, arm_intervals,
    cell as interval_cell, checkpoint_intervals, stage2_progress, window_intervals,
};
use crate::report::plot::{Curve, binned, curve, line_plot, read_json};
use crate::report::profile::{FailureProfile, PROFILE_STEPS, failure_profile};
use crate::run_dir::{read_jsonl, write_atomic};
use crate::stats::{Contrast, Interval, seeds_to_resolve};
use crate::train::{CheckpointEvaluation, Summary, read_evaluations};

/// The finished runs of one training seed.
pub struct SeedRuns {
    /// The seed.
    pub seed: u64,
    /// The stage-2 run directory of each finished arm (VMC among them).
    pub arms: Vec<(Arm, PathBuf)>,
    /// CoachNet's quality after stage 1, pooled and per agent version.
    pub coach_eval: StageOneTable,
}

const MU_COLOR: RGBColor = RGBColor(0x2c, 0xa0, 0x2c);
const MEAN_F_COLOR: RGBColor = RGBColor(0x17, 0xbe, 0xcf);

/// An arm's colour in every plot.
fn arm_color(arm: Arm) -> RGBColor {
    match arm {
        Arm::Vmc => RGBColor(0x1f, 0x77, 0xb4),
        Arm::Adv => RGBColor(0xd6, 0x27, 0x28),
        Arm::Random => RGBColor(0x7f, 0x7f, 0x7f),
        Arm::Plr => RGBColor(0x94, 0x67, 0xbd),
        Arm::Learnability => RGBColor(0xff, 0x7f, 0x0e),
    }
}

/// An arm's name in plots and tables.
fn arm_label(arm: Arm) -> &'static str {
    match arm {
        Arm::Adv => "ADV (CoachNet)",
        other => other.title(),
    }
}

fn fmt(x: Option<f64>) -> String {
    x.map_or("–".into(), |v| format!("{v:.3}"))
}

/// Keys of the report's `summary.json` that hold wall-clock times.
pub const REPORT_TIMING_KEYS: &[&str] = &[
    "wall_seconds",
    "wall_over_vmc",
    "cpu_seconds",
    "cpu_over_vmc",
    "coach_seconds",
];

/// A report's figures, timing aside: `summary` without [`REPORT_TIMING_KEYS`], at any depth.
/// Two runs of the same experiment (in one process, in many, or on a cluster) agree on these.
pub fn report_figures(summary: &Value) -> Value {
    match summary {
        Value::Object(map) => Value::Object(
            map.iter()
                .filter(|(k, _)| !REPORT_TIMING_KEYS.contains(&k.as_str()))
                .map(|(k, v)| (k.clone(), report_figures(v)))
                .collect(),
        ),
        Value::Array(items) => Value::Array(items.iter().map(report_figures).collect()),
        other => other.clone(),
    }
}

/// The first place where two JSON values differ, as a path like `per_arm.adv.seeds[1]`, or
/// `None` when they are equal.
pub fn first_difference(a: &Value, b: &Value) -> Option<String> {
    fn walk(a: &Value, b: &Value, path: &str) -> Option<String> {
        let here = || {
            Some(if path.is_empty() {
                "(the whole)".into()
            } else {
                path.to_string()
            })
        };
        match (a, b) {
            (Value::Object(x), Value::Object(y)) => {
                let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
                keys.sort();
                keys.dedup();
                keys.into_iter().find_map(|k| {
                    let sub = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    match (x.get(k), y.get(k)) {
                        (Some(u), Some(v)) => walk(u, v, &sub),
                        _ => Some(sub),
                    }
                })
            }
            (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
                .iter()
                .zip(y)
                .enumerate()
                .find_map(|(i, (u, v))| walk(u, v, &format!("{path}[{i}]"))),
            _ if a == b => None,
            _ => here(),
        }
    }
    walk(a, b, "")
}

/// A curve of per-checkpoint intervals: the estimate as the line, the interval as the band.
fn interval_curve(
    name: &str,
    color: RGBColor,
    xs: &[f64],
    intervals: &[Option<Interval>],
) -> Curve {
    let finite = |i: &&Interval| i.estimate.is_finite();
    Curve {
        dashed: false,
        name: name.to_string(),
        color,
        points: xs
            .iter()
            .zip(intervals)
            .filter_map(|(&x, i)| i.as_ref().filter(finite).map(|i| (x, i.estimate)))
            .collect(),
        spread: xs
            .iter()
            .zip(intervals)
            .filter_map(|(&x, i)| {
                i.as_ref()
                    .filter(|i| i.low.is_finite() && i.high.is_finite())
                    .map(|i| (x, i.low, i.high))
            })
            .collect(),
    }
}

/// One arm's finished runs, seed by seed.
struct ArmRuns {
    arm: Arm,
    seeds: Vec<u64>,
    evals: Vec<Vec<CheckpointEvaluation>>,
    metrics: Vec<Vec<Value>>,
    summaries: Vec<Summary>,
}

impl ArmRuns {
    fn load(arm: Arm, runs: &[SeedRuns]) -> Result<ArmRuns> {
        let mut loaded = ArmRuns {
            arm,
            seeds: Vec::new(),
            evals: Vec::new(),
            metrics: Vec::new(),
            summaries: Vec::new(),
        };
        for r in runs {
            let Some((_, dir)) = r.arms.iter().find(|(a, _)| *a == arm) else {
                continue;
            };
            loaded.seeds.push(r.seed);
            loaded
                .evals
                .push(read_evaluations(&dir.join("evaluations.jsonl"))?);
            loaded.metrics.push(read_jsonl(&dir.join("metrics.jsonl"))?);
            loaded.summaries.push(read_json(&dir.join("summary.json"))?);
        }
        Ok(loaded)
    }

    /// Each of `seeds`' evaluations at `env_steps`; `None` if one is missing.
    fn at(&self, seeds: &[u64], env_steps: u64) -> Option<Vec<&CheckpointEvaluation>> {
        seeds
            .iter()
            .map(|s| {
                let k = self.seeds.iter().position(|x| x == s)?;
                self.evals[k].iter().find(|e| e.env_steps == env_steps)
            })
            .collect()
    }

    /// For each of `seeds`, its evaluations at each of `checkpoints`; `None` if one is missing.
    fn window(
        &self,
        seeds: &[u64],
        checkpoints: &[u64],
    ) -> Option<Vec<Vec<&CheckpointEvaluation>>> {
        seeds
            .iter()
            .map(|&seed| {
                checkpoints
                    .iter()
                    .map(|&s| Some(self.at(&[seed], s)?[0]))
                    .collect()
            })
            .collect()
    }

    fn wall_seconds(&self) -> f64 {
        self.summaries.iter().map(|s| s.wall_seconds).sum()
    }

    /// Prefixes judged and prefixes rejected over all seeds: how much the arm rejected, in
    /// episodes rather than in the steps their prefixes cost.
    fn prefixes(&self) -> (u64, u64) {
        self.summaries.iter().fold((0, 0), |(judged, rejected), s| {
            (judged + s.verdicts, rejected + s.episodes_rejected)
        })
    }

    /// The runs' CPU seconds summed; `None` if one of them did not measure it.
    fn cpu_seconds(&self) -> Option<f64> {
        self.summaries.iter().map(|s| s.cpu_seconds).sum()
    }
}

/// Writes `<out>/report/`: the plots, `report.md` and `summary.json`, over the finished runs
/// (`missing` names the jobs that have not finished; the report says so).
pub fn write_report(
    config: &Config,
    out: &Path,
    runs: &[SeedRuns],
    missing: &[String],
) -> Result<()> {
    let dir = out.join("report");
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    let mut arms = Vec::new();
    for &arm in &config.experiment.arms {
        let loaded = ArmRuns::load(arm, runs)?;
        if !loaded.seeds.is_empty() {
            arms.push(loaded);
        }
    }
    let vmc = arms
        .iter()
        .find(|a| a.arm == Arm::Vmc)
        .ok_or_else(|| Error::InvalidConfig("the report needs VMC's runs".into()))?;
    // The checkpoint grid: the steps every run evaluated.
    let mut grid: Vec<u64> = vmc.evals[0].iter().map(|e| e.env_steps).collect();
    for evals in arms.iter().flat_map(|a| &a.evals) {
        grid.retain(|s| evals.iter().any(|e| e.env_steps == *s));
    }
    let xs: Vec<f64> = grid.iter().map(|&s| s as f64).collect();
    let eval_episodes = config.experiment.eval_episodes;
    let env_name = vmc.summaries[0].env.clone();

    // Each arm's own failure rate and return IQM with intervals, at every checkpoint.
    let own: Vec<Vec<Option<(Interval, Interval)>>> = arms
        .iter()
        .map(|a| {
            grid.iter()
                .map(|&s| arm_intervals(s, &a.at(&a.seeds, s)?))
                .collect()
        })
        .collect();
    let common_seeds = |a: &ArmRuns, base: &ArmRuns| -> Vec<u64> {
        a.seeds
            .iter()
            .copied()
            .filter(|s| base.seeds.contains(s))
            .collect()
    };
    // One arm against a baseline at every checkpoint, over the seeds where both have finished.
    let compare = |a: &ArmRuns, base: &ArmRuns| -> Vec<CheckpointIntervals> {
        let seeds = common_seeds(a, base);
        grid.iter()
            .filter_map(|&s| {
                checkpoint_intervals(a.arm, base.arm, s, &base.at(&seeds, s)?, &a.at(&seeds, s)?)
            })
            .collect()
    };
    // Every other arm against VMC, and ADV against each control arm: whether its ranking of
    // prefixes does more than rejecting the same share at random (random), or than the other
    // ways of choosing scenarios.
    let against_vmc: Vec<(&ArmRuns, &ArmRuns)> = arms
        .iter()
        .filter(|a| a.arm != Arm::Vmc)
        .map(|a| (a, vmc))
        .collect();
    let against_controls: Vec<(&ArmRuns, &ArmRuns)> = arms
        .iter()
        .find(|a| a.arm == Arm::Adv)
        .map(|adv| {
            arms.iter()
                .filter(|a| !matches!(a.arm, Arm::Vmc | Arm::Adv))
                .map(|base| (adv, base))
                .collect()
        })
        .unwrap_or_default();
    let comparisons: Vec<Vec<CheckpointIntervals>> = against_vmc
        .iter()
        .map(|(a, base)| compare(a, base))
        .collect();
    let adv_against_controls: Vec<Vec<CheckpointIntervals>> = against_controls
        .iter()
        .map(|(a, base)| compare(a, base))
        .collect();

    // The same comparisons over the last checkpoints of stage 2 (step 0, the stage-1 agent,
    // left out), each scenario's outcomes averaged over them.
    let window: Vec<u64> = {
        let after_start = grid.get(1..).unwrap_or_default();
        after_start[after_start
            .len()
            .saturating_sub(config.experiment.final_window)..]
            .to_vec()
    };
    let compare_window = |pairs: &[(&ArmRuns, &ArmRuns)]| -> Vec<CheckpointIntervals> {
        pairs
            .iter()
            .filter_map(|(a, base)| {
                let seeds = common_seeds(a, base);
                window_intervals(
                    a.arm,
                    base.arm,
                    &window,
                    &base.window(&seeds, &window)?,
                    &a.window(&seeds, &window)?,
                )
            })
            .collect()
    };
    let window_comparisons = compare_window(&against_vmc);
    let window_against_controls = compare_window(&against_controls);

    // Each arm's last checkpoint against the stage-1 agent it started from.
    let progress: Vec<Stage2Progress> = match (grid.first(), grid.last()) {
        (Some(&start), Some(&end)) if end > start => arms
            .iter()
            .filter_map(|a| {
                stage2_progress(a.arm, end, &a.at(&a.seeds, start)?, &a.at(&a.seeds, end)?)
            })
            .collect(),
        _ => Vec::new(),
    };

    // Each arm's failure profile over its seeds at the last checkpoint.
    let profiles: Vec<FailureProfile> = grid
        .last()
        .map(|&last| {
            arms.iter()
                .filter_map(|a| failure_profile(a.arm, last, &a.at(&a.seeds, last)?))
                .collect()
        })
        .unwrap_or_default();

    // One curve per arm of one of its own intervals (failure rate or return IQM) at every
    // checkpoint: the estimate as the line, the interval as the band.
    let bands = |pick: fn(&(Interval, Interval)) -> Interval| -> Vec<Curve> {
        arms.iter()
            .zip(&own)
            .map(|(a, own)| {
                let picked: Vec<Option<Interval>> =
                    own.iter().map(|o| o.as_ref().map(pick)).collect();
                interval_curve(arm_label(a.arm), arm_color(a.arm), &xs, &picked)
            })
            .collect()
    };
    line_plot(
        &dir.join("test_failures.svg"),
        &format!("Test-time failure rate ({eval_episodes} held-out episodes per seed)"),
        "environment steps of stage 2 (rejected prefixes included)",
        "failure rate (band: 95 % bootstrap interval)",
        &bands(|o| o.0),
    )?;
    line_plot(
        &dir.join("test_return.svg"),
        "Test-time return, interquartile mean (held-out episodes)",
        "environment steps of stage 2 (rejected prefixes included)",
        "IQM return (band: 95 % bootstrap interval)",
        &bands(|o| o.1),
    )?;
    if let Some(first) = profiles.first() {
        let curves: Vec<Curve> = profiles
            .iter()
            .map(|p| {
                let share: Vec<Option<Interval>> = p.share.iter().copied().map(Some).collect();
                interval_curve(arm_label(p.arm), arm_color(p.arm), &p.thresholds, &share)
            })
            .collect();
        line_plot(
            &dir.join("failure_profile.svg"),
            &format!(
                "Failure profile at {} steps: seeds failing on at most τ",
                first.env_steps
            ),
            "held-out failure rate τ",
            "share of training seeds (band: 95 % interval)",
            &curves,
        )?;
    }
    let train_grid: Vec<f64> = xs.iter().copied().filter(|&x| x > 0.0).collect();
    let per_seed_binned = |a: &ArmRuns, key: &str, weight: Option<&str>| -> Vec<Vec<f64>> {
        a.metrics
            .iter()
            .map(|m| binned(m, &train_grid, key, weight))
            .collect()
    };
    let training: Vec<Curve> = arms
        .iter()
        .map(|a| {
            curve(
                arm_label(a.arm),
                arm_color(a.arm),
                &train_grid,
                &per_seed_binned(a, "charts/episode_return", Some("charts/episodes")),
            )
        })
        .collect();
    line_plot(
        &dir.join("training_return.svg"),
        "Training episode return (accepted episodes)",
        "environment steps of stage 2 (rejected prefixes included)",
        "mean return (band: range over seeds)",
        &training,
    )?;
    let mut sampler_curves: Vec<Curve> = arms
        .iter()
        .filter(|a| matches!(a.arm, Arm::Adv | Arm::Random | Arm::Learnability))
        .map(|a| {
            curve(
                &format!("acceptance, {}", arm_label(a.arm)),
                arm_color(a.arm),
                &train_grid,
                &per_seed_binned(a, "sampler/acceptance_rate", None),
            )
        })
        .collect();
    if let Some(adv) = arms.iter().find(|a| a.arm == Arm::Adv) {
        sampler_curves.push(curve(
            "mu (ADV)",
            MU_COLOR,
            &train_grid,
            &per_seed_binned(adv, "sampler/mu", None),
        ));
        sampler_curves.push(curve(
            "mean f (ADV)",
            MEAN_F_COLOR,
            &train_grid,
            &per_seed_binned(adv, "sampler/mean_f", None),
        ));
    }
    line_plot(
        &dir.join("sampler.svg"),
        "Acceptance rates, ADV's mu and mean predicted f",
        "environment steps of stage 2",
        "rate / probability (band: range over seeds)",
        &sampler_curves,
    )?;

    let vmc_time = vmc.wall_seconds().max(1e-9);
    let vmc_cpu = vmc.cpu_seconds();
    let cpu_over_vmc = |a: &ArmRuns| Some(a.cpu_seconds()? / vmc_cpu?.max(1e-9));
    let mean_of = |f: &dyn Fn(&SeedRuns) -> Option<f64>| -> Option<f64> {
        let v: Vec<f64> = runs.iter().filter_map(f).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let table1 = json!({
        "wsp": {
            "mean_p_fail_on_failed": mean_of(&|r| r.coach_eval.pooled.wsp.mean_p_fail_on_failed),
            "mean_p_fail_on_success": mean_of(&|r| r.coach_eval.pooled.wsp.mean_p_fail_on_success),
            "auc": mean_of(&|r| r.coach_eval.pooled.wsp.auc),
            "brier": mean_of(&|r| Some(r.coach_eval.pooled.wsp.brier)),
        },
        "mlp": {
            "mean_p_fail_on_failed": mean_of(&|r| r.coach_eval.pooled.mlp.mean_p_fail_on_failed),
            "mean_p_fail_on_success": mean_of(&|r| r.coach_eval.pooled.mlp.mean_p_fail_on_success),
            "auc": mean_of(&|r| r.coach_eval.pooled.mlp.auc),
            "brier": mean_of(&|r| Some(r.coach_eval.pooled.mlp.brier)),
        },
    });
    let versions = within_version(
        runs.iter()
            .flat_map(|r| r.coach_eval.versions.iter().map(|v| &v.report)),
    );
    let by_position = within_version_by_position(runs.iter().map(|r| &r.coach_eval));
    let calibration = [
        pooled_calibration(
            runs.iter()
                .map(|r| r.coach_eval.pooled.wsp.calibration.as_slice()),
        ),
        pooled_calibration(
            runs.iter()
                .map(|r| r.coach_eval.pooled.mlp.calibration.as_slice()),
        ),
    ];
    let mut per_arm = Map::new();
    for (a, own) in arms.iter().zip(&own) {
        let failures: Map<String, Value> = a
            .seeds
            .iter()
            .zip(&a.evals)
            .map(|(seed, evals)| {
                let per_checkpoint: Vec<Value> = grid
                    .iter()
                    .map(|s| {
                        evals
                            .iter()
                            .find(|e| e.env_steps == *s)
                            .map_or(Value::Null, |e| json!(e.eval.failures))
                    })
                    .collect();
                (seed.to_string(), json!(per_checkpoint))
            })
            .collect();
        let coach_score: f64 = a.summaries.iter().map(|s| s.coach_score_seconds).sum();
        let coach_finetune: f64 = a.summaries.iter().map(|s| s.coach_finetune_seconds).sum();
        let (judged, rejected) = a.prefixes();
        per_arm.insert(
            a.arm.name().into(),
            json!({
                "seeds": a.seeds,
                "failure_rate": own.iter().map(|o| o.map(|o| o.0)).collect::<Vec<_>>(),
                "return_iqm": own.iter().map(|o| o.map(|o| o.1)).collect::<Vec<_>>(),
                "failures_per_seed": failures,
                "wall_seconds": a.wall_seconds(),
                "wall_over_vmc": a.wall_seconds() / vmc_time,
                "cpu_seconds": a.cpu_seconds(),
                "cpu_over_vmc": cpu_over_vmc(a),
                "coach_seconds": {"score": coach_score, "finetune": coach_finetune},
                "env_steps_accepted": a.summaries.iter().map(|s| s.env_steps_accepted).collect::<Vec<_>>(),
                "prefixes": {"judged": judged, "rejected": rejected},
            }),
        );
    }
    let summary = json!({
        "env": env_name,
        "seeds": runs.iter().map(|r| r.seed).collect::<Vec<_>>(),
        "arms": arms.iter().map(|a| a.arm.name()).collect::<Vec<_>>(),
        "missing_jobs": missing,
        "checkpoints": grid,
        "eval_episodes": eval_episodes,
        "per_arm": per_arm,
        "comparisons": comparisons,
        "adv_against_controls": adv_against_controls,
        "stage2_progress": progress,
        "failure_profile": profiles,
        "final_window": {
            "checkpoints": window,
            "comparisons": window_comparisons,
            "adv_against_controls": window_against_controls,
        },
        "coach_eval": {
            "mean": table1,
            "within_version": versions,
            "within_version_by_position": by_position,
            "calibration": {"wsp": calibration[0], "mlp": calibration[1]},
            "per_seed": runs.iter().map(|r| (r.seed.to_string(), json!(r.coach_eval.pooled))).collect::<Map<_, _>>(),
            // By age, not by checkpoint path: two runs of one experiment in different places agree.
            "per_seed_versions": runs
                .iter()
                .map(|r| {
                    let versions: Vec<Value> = r
                        .coach_eval
                        .versions
                        .iter()
                        .map(|v| json!({"age": v.age, "report": v.report}))
                        .collect();
                    (r.seed.to_string(), json!(versions))
                })
                .collect::<Map<_, _>>(),
        },
    });
    write_atomic(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)
            .expect("summary serialises")
            .as_bytes(),
    )?;

    // report.md
    let mut md = String::new();
    md.push_str(&format!(
        "# CoachNet on {env_name}: stage-2 arms against vanilla Monte Carlo (VMC)\n\n"
    ));
    if !missing.is_empty() {
        md.push_str(&format!(
            "**Partial report.** These jobs have not finished, and their runs are not in it: {}.\n\n",
            missing.join(", ")
        ));
    }
    md.push_str(&format!(
        "Training seeds: {}. Stage 1 trains PPO until the mean training return reaches {} and then \
         collects for CoachNet {} (horizon H = {}, prefix l = {}); both predictors are \
         trained on them. From that same checkpoint, every arm runs stage 2 for {} environment \
         steps (rejected prefixes count against its budget), evaluated every {} steps on {} \
         held-out seeds with the deterministic policy. Scenarios: {}. The arms: {}.\n\n",
        runs.iter()
            .map(|r| r.seed.to_string())
            .collect::<Vec<_>>()
            .join(", "),
        config.coach.collect_after_return,
        match config.coach.stage1_episodes {
            0 => format!(
                "every finished episode until its {} steps are spent",
                config.experiment.stage1_max_steps
            ),
            n => format!(
                "{n} episodes, or what it has at its cap of {} steps",
                config.experiment.stage1_max_steps
            ),
        },
        config.coach.horizon,
        config.sampler.prefix_len,
        config.experiment.stage2_steps,
        config.experiment.checkpoint_every,
        eval_episodes,
        config.scenario.describe(),
        arms.iter()
            .map(|a| arm_description(a.arm, config))
            .collect::<Vec<_>>()
            .join("; ")
    ));
    md.push_str(&format!(
        "## How to read this report\n\n\
         - **Test-time failure rate** (`test_failures.svg`): the share of held-out episodes that \
         terminated before the step limit, pooled over seeds; lower is better. The band is its \
         {:.0} % interval from {} bootstrap resamples of the training seeds and, within each, \
         their episodes.\n\
         - **Test-time return** (`test_return.svg`): the interquartile mean (IQM) of the \
         held-out returns, with its interval as the band.\n\
         - **Training return** (`training_return.svg`): the mean return of the accepted \
         training episodes, the band the range over seeds. Arms that reject keep the hard ones, \
         so theirs is expected to be lower.\n\
         - **Sampler** (`sampler.svg`): the acceptance rates of the arms that reject, ADV's `mu` \
         and its mean predicted failure probability of scored prefixes.\n\
         - **Failure profile** (`failure_profile.svg`, rliable's performance profile read for \
         failures): at the last checkpoint, the share of training seeds whose agent failed on at \
         most τ of its held-out episodes, for every τ; higher is better. A curve above another \
         everywhere fails less for every share of seeds; one that rises only at the right end \
         rescues the worst seeds; curves that cross say the average hides a trade.\n\
         - **Failure ratio** = arm / VMC failure rate at the same checkpoint, seeds paired (below \
         1: the arm fails less); **P(fails less)** = the probability that a seed's agent of the \
         arm fails less often than a seed's VMC agent (ties half). **Scenarios paired**: where \
         every run was evaluated on the same held-out scenario seeds, the ratio and the return \
         difference again with seeds and scenarios resampled as crossed factors, the same draws \
         for both arms, so that a scenario's own difficulty counts once rather than once per \
         arm: the interval for a claim about this scenario distribution. **About N seeds would \
         resolve it at this estimate**, beside an unresolved comparison: the training seeds whose \
         interval would exclude no difference if the estimate held and the interval narrowed as \
         1/√seeds; a planning figure for widening the experiment, optimistic where the \
         estimate is a lucky draw.\n\
         - **Table 1**: CoachNet's mean predicted p(fail) on held-out episodes that failed within \
         H and on those that did not (the paper's Table 1), plus ROC AUC and Brier score, pooled \
         over the agent versions of each seed and within each version; then calibration.\n\n",
        100.0 * CONFIDENCE,
        BOOTSTRAP_REPS
    ));
    md.push_str("![test-time failures](test_failures.svg)\n\n![test-time return](test_return.svg)\n\n![training return](training_return.svg)\n\n![sampler](sampler.svg)\n\n![failure profile](failure_profile.svg)\n\n");
    md.push_str(&table1_markdown(
        runs,
        config,
        &table1,
        &versions,
        &by_position,
        &calibration,
    ));

    md.push_str(&format!(
        "## How sure: {:.0} % intervals, each arm against VMC\n\n",
        100.0 * CONFIDENCE
    ));
    md.push_str(&comparison_markdown(&comparisons, &grid));
    if !adv_against_controls.is_empty() {
        md.push_str(&format!(
            "## ADV against the control arms: {:.0} % intervals\n\n\
             Whether ADV's lead comes from its ranking of prefixes: random rejection rejects at \
             the same rate without reading them, and the other arms choose scenarios in other \
             ways. The same bootstrap, with ADV as the arm and the control as the baseline \
             (below 1: ADV fails less).\n\n",
            100.0 * CONFIDENCE
        ));
        md.push_str(&comparison_markdown(&adv_against_controls, &grid));
    }
    md.push_str(&window_markdown(
        &window,
        &[window_comparisons, window_against_controls].concat(),
    ));
    md.push_str(&progress_markdown(&progress));
    md.push_str(&profile_markdown(&profiles));
    let last = grid.last().copied().unwrap_or(0);
    md.push_str(&format!(
        "\n## Last checkpoint, per seed ({last} steps): held-out failures out of {eval_episodes}\n\n| seed | {} |\n|---|{}\n",
        arms.iter().map(|a| a.arm.name()).collect::<Vec<_>>().join(" | "),
        "---|".repeat(arms.len())
    ));
    for r in runs {
        let cells: Vec<String> = arms
            .iter()
            .map(|a| {
                a.at(&[r.seed], last)
                    .and_then(|e| e.first().map(|e| e.eval.failures.to_string()))
                    .unwrap_or_else(|| "–".into())
            })
            .collect();
        md.push_str(&format!("| {} | {} |\n", r.seed, cells.join(" | ")));
    }
    md.push_str("\n## Cost\n\nWall and CPU time of stage 2 over all seeds (training only, evaluations excluded), the share of the budget that reached the learner, and the prefixes rejected of those judged (an episode is judged once it has run its prefix). The same run timed twice on a shared machine can differ by 10 % or more in wall time, which also counts the waits for a core; CPU time (every thread of the job's process) does not, so it is the steadier of the two where jobs shared the machine.\n\n| arm | wall s | over VMC | CPU s | over VMC | CoachNet scoring s | CoachNet fine-tuning s | accepted steps | rejected prefixes |\n|---|---|---|---|---|---|---|---|---|\n");
    let or_dash =
        |v: Option<f64>, digits: usize| v.map_or("–".into(), |v| format!("{v:.digits$}"));
    for a in &arms {
        let accepted: u64 = a.summaries.iter().map(|s| s.env_steps_accepted).sum();
        let total: u64 = a.summaries.iter().map(|s| s.env_steps_total).sum();
        let (judged, rejected) = a.prefixes();
        md.push_str(&format!(
            "| {} | {:.1} | {:.3} | {} | {} | {:.2} | {:.2} | {:.3} | {rejected} of {judged} ({:.3}) |\n",
            a.arm.name(),
            a.wall_seconds(),
            a.wall_seconds() / vmc_time,
            or_dash(a.cpu_seconds(), 1),
            or_dash(cpu_over_vmc(a), 3),
            a.summaries
                .iter()
                .map(|s| s.coach_score_seconds)
                .sum::<f64>(),
            a.summaries
                .iter()
                .map(|s| s.coach_finetune_seconds)
                .sum::<f64>(),
            accepted as f64 / total.max(1) as f64,
            rejected as f64 / judged.max(1) as f64
        ));
    }
    write_atomic(&dir.join("report.md"), md.as_bytes())?;
    Ok(())
}

/// The comparisons' text: a line per comparison at the last checkpoint, then a table of every
/// checkpoint.
fn comparison_markdown(comparisons: &[Vec<CheckpointIntervals>], grid: &[u64]) -> String {
    let mut md = String::new();
    for c in comparisons.iter().filter_map(|c| c.last()) {
        md.push_str(&comparison_line(c, &format!("at {} steps", c.env_steps)));
    }
    md.push_str(
        "\n| env steps | arm | baseline | failure rate | baseline failure rate | arm / baseline | verdict | arm / baseline, scenarios paired | IQM return | baseline IQM return | mean return, arm − baseline | the same, scenarios paired | P(fails less) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for &step in grid {
        for c in comparisons
            .iter()
            .filter_map(|c| c.iter().find(|c| c.env_steps == step))
        {
            md.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2} |\n",
                c.env_steps,
                c.arm.name(),
                c.baseline.name(),
                interval_cell(&c.arm_failure_rate, 3),
                interval_cell(&c.baseline_failure_rate, 3),
                interval_cell(&c.failure_ratio, 2),
                c.verdict(),
                paired_cell(&c.failure_ratio_scenarios_paired, 2),
                interval_cell(&c.arm_return_iqm, 1),
                interval_cell(&c.baseline_return_iqm, 1),
                interval_cell(&c.mean_return_difference, 1),
                paired_cell(&c.mean_return_difference_scenarios_paired, 1),
                c.probability_fails_less
            ));
        }
    }
    md.push('\n');
    md
}

/// One comparison in a sentence; `at` says where ("at 200000 steps").
fn comparison_line(c: &CheckpointIntervals, at: &str) -> String {
    format!(
        "- **{}** against **{}** {at}, over {} seeds: failure ratio {}: **{}**{}; \
         P(fails less) {:.2}; mean return difference {} ({}{}){}.\n",
        arm_label(c.arm),
        arm_label(c.baseline),
        c.seeds,
        interval_cell(&c.failure_ratio, 2),
        c.verdict(),
        seeds_note(&c.failure_ratio, Contrast::Ratio, c.seeds),
        c.probability_fails_less,
        interval_cell(&c.mean_return_difference, 1),
        c.return_verdict(),
        seeds_note(&c.mean_return_difference, Contrast::Difference, c.seeds),
        match (
            &c.failure_ratio_scenarios_paired,
            &c.mean_return_difference_scenarios_paired
        ) {
            (Some(ratio), Some(difference)) => format!(
                "; with the held-out scenarios paired too, failure ratio {} and mean return \
                 difference {}",
                interval_cell(ratio, 2),
                interval_cell(difference, 1)
            ),
            _ => String::new(),
        }
    )
}

/// The comparisons over the last checkpoints, each held-out scenario's outcomes averaged over
/// them.
fn window_markdown(window: &[u64], comparisons: &[CheckpointIntervals]) -> String {
    if comparisons.is_empty() {
        return String::new();
    }
    let steps = window
        .iter()
        .map(u64::to_string)
        .collect::<Vec<_>>()
        .join(", ");
    let mut md = format!(
        "## Over the last {} checkpoints: {:.0} % intervals\n\n\
         A run's held-out failures swing from checkpoint to checkpoint, so the comparisons above \
         rest on where each run happened to be at the last one. Here each held-out scenario's \
         outcome is averaged over the checkpoints at {steps} steps (`experiment.final_window`), \
         and the same bootstrap compares the averages: failure rates are means over those \
         checkpoints, and the return is each scenario's mean.\n\n",
        window.len(),
        100.0 * CONFIDENCE,
    );
    for c in comparisons {
        md.push_str(&comparison_line(
            c,
            &format!("over the checkpoints at {steps} steps"),
        ));
    }
    md.push('\n');
    md
}

/// The failure profiles at a few thresholds, an arm a row.
fn profile_markdown(profiles: &[FailureProfile]) -> String {
    const SHOWN: [f64; 6] = [0.0, 0.05, 0.1, 0.2, 0.3, 0.5];
    let Some(first) = profiles.first() else {
        return String::new();
    };
    // Each shown threshold's place on the profile's grid.
    let shown: Vec<usize> = SHOWN
        .iter()
        .map(|t| (t * PROFILE_STEPS as f64).round() as usize)
        .collect();
    let mut md = format!(
        "\n## Failure profile at {} steps\n\nThe share of training seeds whose agent failed on \
         at most τ of its held-out episodes (`failure_profile.svg` draws every τ), with its \
         {:.0} % interval; higher is better.\n\n| arm | seeds |",
        first.env_steps,
        100.0 * CONFIDENCE
    );
    for &j in &shown {
        md.push_str(&format!(" τ = {:.2} |", first.thresholds[j]));
    }
    md.push_str(&format!("\n|---|---|{}\n", "---|".repeat(shown.len())));
    for p in profiles {
        md.push_str(&format!("| {} | {} |", arm_label(p.arm), p.seeds));
        for &j in &shown {
            md.push_str(&format!(" {} |", interval_cell(&p.share[j], 2)));
        }
        md.push('\n');
    }
    md
}

/// Each arm's stage 2 against its own start: whether the budget let the agents learn at all.
fn progress_markdown(progress: &[Stage2Progress]) -> String {
    if progress.is_empty() {
        return String::new();
    }
    let mut md = format!(
        "## Did stage 2 move the agents? Each arm against the stage-1 agent it started from\n\n\
         Every arm starts from the same stage-1 agent, evaluated at step 0 on the same held-out \
         scenarios. Where VMC does not fail less at the end of stage 2 than at its start, the \
         budget did not let the baseline learn on these scenarios: the arms then compare how \
         each way of choosing episodes disturbs an agent that has stopped improving, not how it \
         steers one that learns, and a longer stage 2 (`experiment.stage2_steps`) or a higher \
         `experiment.stage2_learning_rate` is what leaves sampling room to matter. Ratios: last \
         checkpoint / start, {:.0} % intervals, seeds paired.\n\n\
         | arm | seeds | failure rate at the start | at {} steps | last / start | verdict | the same, scenarios paired | mean return, last − start |\n\
         |---|---|---|---|---|---|---|---|\n",
        100.0 * CONFIDENCE,
        progress[0].env_steps
    );
    for p in progress {
        md.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
            arm_label(p.arm),
            p.seeds,
            interval_cell(&p.start_failure_rate, 3),
            interval_cell(&p.end_failure_rate, 3),
            interval_cell(&p.failure_ratio, 2),
            p.verdict(),
            paired_cell(&p.failure_ratio_scenarios_paired, 2),
            interval_cell(&p.mean_return_difference, 1),
        ));
    }
    md.push('\n');
    md
}

/// For an unresolved comparison, the seeds that would resolve it if the estimate held
/// ([`seeds_to_resolve`]); nothing where it is resolved or can never be.
fn seeds_note(interval: &Interval, contrast: Contrast, seeds: usize) -> String {
    match seeds_to_resolve(interval, contrast, seeds) {
        None => String::new(),
        // An estimate this close to no difference: the exact count says nothing more.
        Some(needed) if needed > 1000 => {
            "; more than 1000 seeds would resolve it at this estimate".into()
        }
        Some(needed) => format!("; about {needed} seeds would resolve it at this estimate"),
    }
}

/// An interval that exists only where the arms ran the same scenarios: `–` elsewhere.
fn paired_cell(interval: &Option<Interval>, digits: usize) -> String {
    interval
        .as_ref()
        .map_or("–".into(), |i| interval_cell(i, digits))
}

/// What an arm does, in a phrase for the report.
fn arm_description(arm: Arm, config: &Config) -> String {
    let s = &config.sampler;
    match arm {
        Arm::Vmc => "VMC accepts every episode".into(),
        Arm::Adv => format!(
            "ADV keeps an episode after its prefix with probability p = min(f^{} + mu, 1), mu from \
             {} ({} schedule), CoachNet-{} fine-tuned every {} steps",
            s.alpha,
            s.mu0,
            s.mu_schedule.name(),
            config.coach.model.name().to_uppercase(),
            config.coach.finetune_every
        ),
        Arm::Random => "random rejection keeps an episode with ADV's acceptance rate at the same \
                        step (read from ADV's run of the seed), whatever its prefix"
            .into(),
        Arm::Plr => format!(
            "PLR replays scenario seeds by the rank of their mean positive value loss \
             (temperature {}, staleness weight {}, replay probability {}, buffer {})",
            config.plr.temperature,
            config.plr.staleness_coef,
            config.plr.replay_prob,
            config.plr.buffer_size
        ),
        Arm::Learnability => "learnability keeps an episode with probability proportional to \
                              f (1 - f) of CoachNet's f, scaled to ADV's acceptance rate"
            .into(),
    }
}

/// The report's Table 1 sections: per seed pooled over its agent versions, per agent version,
/// and calibration over every seed.
fn table1_markdown(
    runs: &[SeedRuns],
    config: &Config,
    means: &Value,
    versions: &WithinVersion,
    by_position: &[WithinVersion],
    [wsp_bins, mlp_bins]: &[Vec<CalibrationBin>; 2],
) -> String {
    let mut md = format!(
        "## Table 1: CoachNet after stage 1 ({} held-out episodes per seed, H = {})\n\n\
         Pooled over the seed's agent versions (the first, middle and last checkpoint of \
         collection, a third of the episodes each), where phi alone can tell an early, failing \
         version from a late one:\n\n",
        config.experiment.coach_eval_episodes, config.coach.horizon
    );
    md.push_str("| seed | episodes failed | WSP p(fail) on failed | WSP p(fail) on successful | WSP AUC | WSP Brier | MLP p(fail) on failed | MLP p(fail) on successful | MLP AUC | MLP Brier |\n|---|---|---|---|---|---|---|---|---|---|\n");
    for r in runs {
        let p = &r.coach_eval.pooled;
        md.push_str(&format!(
            "| {} | {}/{} | {} | {} | {} | {:.3} | {} | {} | {} | {:.3} |\n",
            r.seed,
            p.failed,
            p.episodes,
            fmt(p.wsp.mean_p_fail_on_failed),
            fmt(p.wsp.mean_p_fail_on_success),
            fmt(p.wsp.auc),
            p.wsp.brier,
            fmt(p.mlp.mean_p_fail_on_failed),
            fmt(p.mlp.mean_p_fail_on_success),
            fmt(p.mlp.auc),
            p.mlp.brier
        ));
    }
    let t = |k: &str, f: &str| fmt(means[k][f].as_f64());
    md.push_str(&format!(
        "| mean | | {} | {} | {} | {} | {} | {} | {} | {} |\n\n",
        t("wsp", "mean_p_fail_on_failed"),
        t("wsp", "mean_p_fail_on_success"),
        t("wsp", "auc"),
        t("wsp", "brier"),
        t("mlp", "mean_p_fail_on_failed"),
        t("mlp", "mean_p_fail_on_success"),
        t("mlp", "auc"),
        t("mlp", "brier")
    ));
    md.push_str(
        "Within one agent version, where only the scenario (and the first steps of the agent's \
         own noise) can tell the episodes apart. An AUC needs both outcomes among the version's \
         episodes (`–` otherwise):\n\n\
         | seed | agent age (steps) | episodes failed | WSP AUC | WSP Brier | MLP AUC | MLP Brier |\n\
         |---|---|---|---|---|---|---|\n",
    );
    for r in runs {
        for v in &r.coach_eval.versions {
            let q = &v.report;
            md.push_str(&format!(
                "| {} | {} | {}/{} | {} | {:.3} | {} | {:.3} |\n",
                r.seed,
                v.age,
                q.failed,
                q.episodes,
                fmt(q.wsp.auc),
                q.wsp.brier,
                fmt(q.mlp.auc),
                q.mlp.brier
            ));
        }
    }
    md.push_str(&format!(
        "\nOver the {} of {} versions with both outcomes: mean WSP AUC {}, MLP {}; over every \
         (failed, successful) pair of episodes of one version, WSP {}, MLP {}; WSP at least \
         MLP's in {} of them. Mean Brier over all {} versions: WSP {}, MLP {}. Each version's AUC \
         rests on about a third of a seed's held-out episodes, so one version's figure is rough \
         (one with a single success most of all, which the pair count weighs accordingly); \
         `coachnet predictability` on a version's checkpoint gives the AUC that knowing the \
         scenario would reach there (`scenario_auc_ceiling`).\n\n",
        versions.with_both_outcomes,
        versions.versions,
        fmt(versions.wsp_auc_mean),
        fmt(versions.mlp_auc_mean),
        fmt(versions.wsp_auc_pair_weighted),
        fmt(versions.mlp_auc_pair_weighted),
        versions.wsp_at_least_mlp,
        versions.versions,
        fmt(versions.wsp_brier_mean),
        fmt(versions.mlp_brier_mean)
    ));
    if by_position.len() > 1 {
        md.push_str(
            "By the version's place among its seed's versions: the first is the agent at the \
             start of collection, the last the one stage 2 starts from, whose scenarios \
             CoachNet ranks first.\n\n\
             | version | versions with both outcomes | WSP AUC, over pairs | MLP AUC, over pairs | WSP at least MLP's |\n\
             |---|---|---|---|---|\n",
        );
        for (k, w) in by_position.iter().enumerate() {
            let place = match k {
                0 => "1 (first)".to_string(),
                k if k + 1 == by_position.len() => format!("{} (last)", k + 1),
                k => format!("{}", k + 1),
            };
            md.push_str(&format!(
                "| {place} | {} of {} | {} | {} | {} |\n",
                w.with_both_outcomes,
                w.versions,
                fmt(w.wsp_auc_pair_weighted),
                fmt(w.mlp_auc_pair_weighted),
                w.wsp_at_least_mlp
            ));
        }
        md.push('\n');
    }
    md.push_str(
        "Calibration, every seed's held-out episodes together (predicted p(fail) bins: \
         episodes, mean prediction, observed failure rate):\n\n",
    );
    md.push_str(&calibration_markdown(wsp_bins, mlp_bins));
    md.push('\n');
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_leave_timing_out_and_differences_are_found_by_path() {
        let a = json!({"per_arm": {"adv": {"seeds": [1, 2], "wall_seconds": 3.0,
            "coach_seconds": {"score": 1.0}}}, "checkpoints": [0, 10]});
        let b = json!({"per_arm": {"adv": {"seeds": [1, 2], "wall_seconds": 9.0}},
            "checkpoints": [0, 10]});
        assert_eq!(
            first_difference(&report_figures(&a), &report_figures(&b)),
            None
        );
        assert_eq!(
            first_difference(&a, &b).as_deref(),
            Some("per_arm.adv.coach_seconds")
        );
        let c = json!({"per_arm": {"adv": {"seeds": [1, 3]}}, "checkpoints": [0, 10]});
        assert_eq!(
            first_difference(&report_figures(&b), &c).as_deref(),
            Some("per_arm.adv.seeds[1]")
        );
        assert_eq!(
            first_difference(&json!([1]), &json!([1, 2])).as_deref(),
            Some("(the whole)")
        );
    }
}
