//! The experiment report: SVG plots (plotters), `report.md` and `summary.json`.

use plotters::prelude::*;
use serde_json::{Map, Value, json};
use std::path::{Path, PathBuf};

use crate::coach::metrics::CoachEvalReport;
use crate::config::Config;
use crate::error::{Error, Result};
use crate::report::intervals::{
    BOOTSTRAP_REPS, CONFIDENCE, CheckpointIntervals, cell as interval_cell, checkpoint_intervals,
};
use crate::run_dir::{read_jsonl, write_atomic};
use crate::train::{CheckpointEvaluation, Summary, read_evaluations};

/// The three runs of one training seed.
pub struct SeedRuns {
    /// The seed.
    pub seed: u64,
    /// Stage 1.
    pub stage1: PathBuf,
    /// Vanilla Monte Carlo stage 2.
    pub vmc: PathBuf,
    /// Adversarial stage 2.
    pub adv: PathBuf,
    /// CoachNet's quality after stage 1.
    pub coach_eval: CoachEvalReport,
}

/// One curve: a name, points, and an optional (lower, upper) spread per point.
struct Curve {
    name: String,
    color: RGBColor,
    points: Vec<(f64, f64)>,
    spread: Vec<(f64, f64, f64)>,
}

const VMC_COLOR: RGBColor = RGBColor(0x1f, 0x77, 0xb4);
const ADV_COLOR: RGBColor = RGBColor(0xd6, 0x27, 0x28);
const MU_COLOR: RGBColor = RGBColor(0x2c, 0xa0, 0x2c);

fn plot_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Serde {
        path: path.to_path_buf(),
        reason: format!("plotting failed: {e}"),
    }
}

/// Draws `curves` (with shaded spreads) into an SVG file.
fn line_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    curves: &[Curve],
) -> Result<()> {
    let xs = curves.iter().flat_map(|c| c.points.iter().map(|p| p.0));
    let ys = curves.iter().flat_map(|c| {
        c.points
            .iter()
            .map(|p| p.1)
            .chain(c.spread.iter().flat_map(|s| [s.1, s.2]))
    });
    let (mut x0, mut x1) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in xs {
        x0 = x0.min(x);
        x1 = x1.max(x);
    }
    let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
    for y in ys.filter(|y| y.is_finite()) {
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() || !y0.is_finite() {
        return Ok(());
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    let pad = ((y1 - y0) * 0.08).max(1e-3);
    let (y0, y1) = (y0 - pad, y1 + pad);
    let root = SVGBackend::new(path, (860, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(14)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| plot_error(path, e))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .x_label_formatter(&|x| {
            if x1 >= 10_000.0 {
                format!("{:.0}k", x / 1000.0)
            } else {
                format!("{x:.0}")
            }
        })
        .draw()
        .map_err(|e| plot_error(path, e))?;
    for curve in curves {
        if curve.spread.len() > 1 {
            let mut outline: Vec<(f64, f64)> = curve.spread.iter().map(|s| (s.0, s.2)).collect();
            outline.extend(curve.spread.iter().rev().map(|s| (s.0, s.1)));
            chart
                .draw_series(std::iter::once(Polygon::new(
                    outline,
                    curve.color.mix(0.18),
                )))
                .map_err(|e| plot_error(path, e))?;
        }
        let color = curve.color;
        chart
            .draw_series(LineSeries::new(curve.points.clone(), color.stroke_width(2)))
            .map_err(|e| plot_error(path, e))?
            .label(curve.name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 22, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .border_style(BLACK)
        .background_style(WHITE.mix(0.85))
        .draw()
        .map_err(|e| plot_error(path, e))?;
    root.present().map_err(|e| plot_error(path, e))?;
    Ok(())
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| Error::Serde {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}

/// The mean over seeds and the (min, max) spread, point by point.
fn across_seeds(series: &[Vec<f64>]) -> (Vec<f64>, Vec<(f64, f64)>) {
    let n = series.iter().map(Vec::len).min().unwrap_or(0);
    let mut mean = Vec::with_capacity(n);
    let mut spread = Vec::with_capacity(n);
    for k in 0..n {
        let vals: Vec<f64> = series
            .iter()
            .map(|s| s[k])
            .filter(|v| v.is_finite())
            .collect();
        if vals.is_empty() {
            mean.push(f64::NAN);
            spread.push((f64::NAN, f64::NAN));
            continue;
        }
        mean.push(vals.iter().sum::<f64>() / vals.len() as f64);
        spread.push((
            vals.iter().cloned().fold(f64::INFINITY, f64::min),
            vals.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        ));
    }
    (mean, spread)
}

fn curve(name: &str, color: RGBColor, xs: &[f64], series: &[Vec<f64>]) -> Curve {
    let (mean, spread) = across_seeds(series);
    Curve {
        name: name.to_string(),
        color,
        points: xs
            .iter()
            .zip(&mean)
            .filter(|(_, y)| y.is_finite())
            .map(|(&x, &y)| (x, y))
            .collect(),
        spread: xs
            .iter()
            .zip(&spread)
            .filter(|(_, s)| s.0.is_finite())
            .map(|(&x, s)| (x, s.0, s.1))
            .collect(),
    }
}

/// Mean of `key` over the metrics lines whose `global_step` falls in each bin `(grid[k-1], grid[k]]`,
/// weighted by `weight_key` when given.
fn binned(lines: &[Value], grid: &[f64], key: &str, weight_key: Option<&str>) -> Vec<f64> {
    grid.iter()
        .enumerate()
        .map(|(k, &hi)| {
            let lo = if k == 0 {
                f64::NEG_INFINITY
            } else {
                grid[k - 1]
            };
            let (mut sum, mut weight) = (0.0, 0.0);
            for line in lines {
                let step = line["global_step"].as_f64().unwrap_or(0.0);
                if step <= lo || step > hi {
                    continue;
                }
                if let Some(v) = line[key].as_f64() {
                    let w = weight_key.and_then(|w| line[w].as_f64()).unwrap_or(1.0);
                    sum += v * w;
                    weight += w;
                }
            }
            if weight > 0.0 { sum / weight } else { f64::NAN }
        })
        .collect()
}

fn fmt(x: Option<f64>) -> String {
    x.map_or("–".into(), |v| format!("{v:.3}"))
}

fn json_f(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

/// Each seed's evaluation at `env_steps`, in seed order; `None` if a seed has none there.
fn at_step(
    evals: &[Vec<CheckpointEvaluation>],
    env_steps: u64,
) -> Option<Vec<&CheckpointEvaluation>> {
    evals
        .iter()
        .map(|seed| seed.iter().find(|e| e.env_steps == env_steps))
        .collect()
}

/// Writes `<out>/report/`: the plots, `report.md` and `summary.json`.
pub fn write_report(config: &Config, out: &Path, runs: &[SeedRuns]) -> Result<()> {
    let dir = out.join("report");
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    let mut vmc_evals: Vec<Vec<CheckpointEvaluation>> = Vec::new();
    let mut adv_evals: Vec<Vec<CheckpointEvaluation>> = Vec::new();
    let mut vmc_metrics = Vec::new();
    let mut adv_metrics = Vec::new();
    let mut vmc_summaries: Vec<Summary> = Vec::new();
    let mut adv_summaries: Vec<Summary> = Vec::new();
    for r in runs {
        vmc_evals.push(read_evaluations(&r.vmc.join("evaluations.jsonl"))?);
        adv_evals.push(read_evaluations(&r.adv.join("evaluations.jsonl"))?);
        vmc_metrics.push(read_jsonl(&r.vmc.join("metrics.jsonl"))?);
        adv_metrics.push(read_jsonl(&r.adv.join("metrics.jsonl"))?);
        vmc_summaries.push(read_json(&r.vmc.join("summary.json"))?);
        adv_summaries.push(read_json(&r.adv.join("summary.json"))?);
    }
    // The checkpoint grid: the steps every VMC and ADV run evaluated.
    let mut grid: Vec<u64> = vmc_evals[0].iter().map(|e| e.env_steps).collect();
    for evals in vmc_evals.iter().chain(&adv_evals) {
        grid.retain(|s| evals.iter().any(|e| e.env_steps == *s));
    }
    let xs: Vec<f64> = grid.iter().map(|&s| s as f64).collect();
    let at =
        |evals: &Vec<CheckpointEvaluation>, f: &dyn Fn(&CheckpointEvaluation) -> f64| -> Vec<f64> {
            grid.iter()
                .map(|s| evals.iter().find(|e| e.env_steps == *s).map_or(f64::NAN, f))
                .collect()
        };
    let failures = |e: &CheckpointEvaluation| e.eval.failures as f64;
    let returns = |e: &CheckpointEvaluation| e.eval.mean_return;
    let vmc_fail: Vec<Vec<f64>> = vmc_evals.iter().map(|e| at(e, &failures)).collect();
    let adv_fail: Vec<Vec<f64>> = adv_evals.iter().map(|e| at(e, &failures)).collect();
    let vmc_ret: Vec<Vec<f64>> = vmc_evals.iter().map(|e| at(e, &returns)).collect();
    let adv_ret: Vec<Vec<f64>> = adv_evals.iter().map(|e| at(e, &returns)).collect();
    let eval_episodes = config.experiment.eval_episodes;
    // How sure the comparison is at each checkpoint (none for evaluations without per-episode
    // outcomes).
    let intervals: Vec<CheckpointIntervals> = grid
        .iter()
        .filter_map(|&s| {
            let vmc = at_step(&vmc_evals, s)?;
            let adv = at_step(&adv_evals, s)?;
            checkpoint_intervals(s, &vmc, &adv)
        })
        .collect();

    line_plot(
        &dir.join("test_failures.svg"),
        &format!("Test-time failures out of {eval_episodes} held-out episodes"),
        "environment steps of stage 2 (rejected prefixes included)",
        "failures",
        &[
            curve("VMC", VMC_COLOR, &xs, &vmc_fail),
            curve("ADV (CoachNet)", ADV_COLOR, &xs, &adv_fail),
        ],
    )?;
    line_plot(
        &dir.join("test_return.svg"),
        "Test-time mean return (held-out episodes)",
        "environment steps of stage 2 (rejected prefixes included)",
        "mean return",
        &[
            curve("VMC", VMC_COLOR, &xs, &vmc_ret),
            curve("ADV (CoachNet)", ADV_COLOR, &xs, &adv_ret),
        ],
    )?;
    let train_grid: Vec<f64> = xs.iter().copied().filter(|&x| x > 0.0).collect();
    // Episode-weighted mean training return per seed, on the checkpoint grid.
    let training_return = |runs: &[Vec<Value>]| -> Vec<Vec<f64>> {
        runs.iter()
            .map(|m| {
                binned(
                    m,
                    &train_grid,
                    "charts/episode_return",
                    Some("charts/episodes"),
                )
            })
            .collect()
    };
    let vmc_train = training_return(&vmc_metrics);
    let adv_train = training_return(&adv_metrics);
    line_plot(
        &dir.join("training_return.svg"),
        "Training episode return (accepted episodes)",
        "environment steps of stage 2 (rejected prefixes included)",
        "mean return",
        &[
            curve("VMC", VMC_COLOR, &train_grid, &vmc_train),
            curve("ADV (CoachNet)", ADV_COLOR, &train_grid, &adv_train),
        ],
    )?;
    let acceptance: Vec<Vec<f64>> = adv_metrics
        .iter()
        .map(|m| binned(m, &train_grid, "sampler/acceptance_rate", None))
        .collect();
    let mu: Vec<Vec<f64>> = adv_metrics
        .iter()
        .map(|m| binned(m, &train_grid, "sampler/mu", None))
        .collect();
    let mean_f: Vec<Vec<f64>> = adv_metrics
        .iter()
        .map(|m| binned(m, &train_grid, "sampler/mean_f", None))
        .collect();
    line_plot(
        &dir.join("sampler.svg"),
        "Adversarial sampling: acceptance rate, mu and mean predicted f",
        "environment steps of stage 2",
        "rate / probability",
        &[
            curve("acceptance rate", ADV_COLOR, &train_grid, &acceptance),
            curve("mu", MU_COLOR, &train_grid, &mu),
            curve("mean f", VMC_COLOR, &train_grid, &mean_f),
        ],
    )?;

    // Ratios at each checkpoint.
    let ratio = |a: f64, v: f64| if v > 0.0 { a / v } else { f64::NAN };
    let mut per_seed = Map::new();
    for (i, r) in runs.iter().enumerate() {
        let failure_ratio: Vec<Value> = adv_fail[i]
            .iter()
            .zip(&vmc_fail[i])
            .map(|(&a, &v)| json_f(ratio(a, v)))
            .collect();
        let return_difference: Vec<Value> = adv_ret[i]
            .iter()
            .zip(&vmc_ret[i])
            .map(|(&a, &v)| json_f(a - v))
            .collect();
        per_seed.insert(
            r.seed.to_string(),
            json!({
                "failure_ratio": failure_ratio,
                "return_difference": return_difference,
                "vmc_failures": vmc_fail[i],
                "adv_failures": adv_fail[i],
                "vmc_return": vmc_ret[i],
                "adv_return": adv_ret[i],
                "wall_seconds": {"vmc": vmc_summaries[i].wall_seconds, "adv": adv_summaries[i].wall_seconds},
                "env_steps_accepted": {"vmc": vmc_summaries[i].env_steps_accepted, "adv": adv_summaries[i].env_steps_accepted},
                "coach_eval": r.coach_eval,
            }),
        );
    }
    let (vmc_fail_mean, _) = across_seeds(&vmc_fail);
    let (adv_fail_mean, _) = across_seeds(&adv_fail);
    let (vmc_ret_mean, _) = across_seeds(&vmc_ret);
    let (adv_ret_mean, _) = across_seeds(&adv_ret);
    let avg_ratio: Vec<f64> = adv_fail_mean
        .iter()
        .zip(&vmc_fail_mean)
        .map(|(&a, &v)| ratio(a, v))
        .collect();
    let avg_diff: Vec<f64> = adv_ret_mean
        .iter()
        .zip(&vmc_ret_mean)
        .map(|(&a, &v)| a - v)
        .collect();
    let wall_vmc: f64 = vmc_summaries.iter().map(|s| s.wall_seconds).sum();
    let wall_adv: f64 = adv_summaries.iter().map(|s| s.wall_seconds).sum();
    let coach_score: f64 = adv_summaries.iter().map(|s| s.coach_score_seconds).sum();
    let coach_finetune: f64 = adv_summaries.iter().map(|s| s.coach_finetune_seconds).sum();
    // The denominator of every share of VMC's time, kept off zero.
    let vmc_time = wall_vmc.max(1e-9);
    let mean_of = |f: &dyn Fn(&SeedRuns) -> Option<f64>| -> Option<f64> {
        let v: Vec<f64> = runs.iter().filter_map(f).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let table1 = json!({
        "wsp": {
            "mean_p_fail_on_failed": mean_of(&|r| r.coach_eval.wsp.mean_p_fail_on_failed),
            "mean_p_fail_on_success": mean_of(&|r| r.coach_eval.wsp.mean_p_fail_on_success),
            "auc": mean_of(&|r| r.coach_eval.wsp.auc),
            "brier": mean_of(&|r| Some(r.coach_eval.wsp.brier)),
        },
        "mlp": {
            "mean_p_fail_on_failed": mean_of(&|r| r.coach_eval.mlp.mean_p_fail_on_failed),
            "mean_p_fail_on_success": mean_of(&|r| r.coach_eval.mlp.mean_p_fail_on_success),
            "auc": mean_of(&|r| r.coach_eval.mlp.auc),
            "brier": mean_of(&|r| Some(r.coach_eval.mlp.brier)),
        },
    });
    let summary = json!({
        "env": vmc_summaries[0].env,
        "seeds": runs.iter().map(|r| r.seed).collect::<Vec<_>>(),
        "checkpoints": grid,
        "eval_episodes": eval_episodes,
        "per_seed": per_seed,
        "intervals": intervals,
        "average": {
            "failure_ratio": avg_ratio.iter().map(|&x| json_f(x)).collect::<Vec<_>>(),
            "return_difference": avg_diff.iter().map(|&x| json_f(x)).collect::<Vec<_>>(),
            "vmc_failures": vmc_fail_mean.iter().map(|&x| json_f(x)).collect::<Vec<_>>(),
            "adv_failures": adv_fail_mean.iter().map(|&x| json_f(x)).collect::<Vec<_>>(),
            "vmc_return": vmc_ret_mean.iter().map(|&x| json_f(x)).collect::<Vec<_>>(),
            "adv_return": adv_ret_mean.iter().map(|&x| json_f(x)).collect::<Vec<_>>(),
            "wall_seconds": {"vmc": wall_vmc, "adv": wall_adv, "adv_over_vmc": wall_adv / vmc_time},
            "adv_coach_seconds": {"score": coach_score, "finetune": coach_finetune},
            "coach_eval": table1,
        },
    });
    write_atomic(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)
            .expect("summary serialises")
            .as_bytes(),
    )?;

    // report.md
    let last = grid.len().saturating_sub(1);
    let mut md = String::new();
    md.push_str(&format!(
        "# CoachNet on {}: vanilla Monte Carlo (VMC) against adversarial sampling (ADV)\n\n",
        vmc_summaries[0].env
    ));
    md.push_str(&format!(
        "Training seeds: {}. Stage 1 trains PPO until the mean training return reaches {} and then \
         collects {} episodes for CoachNet (horizon H = {}, prefix l = {}); both predictors are trained \
         on them. From that same checkpoint, stage 2 runs twice for {} environment steps each \
         (rejected prefixes count against ADV's budget): VMC accepts every episode, ADV keeps an \
         episode after its prefix with probability p = min(f^{} + mu, 1), mu from {} ({} schedule), \
         CoachNet-{} fine-tuned every {} steps. Every {} steps both are evaluated on {} held-out \
         seeds with the deterministic policy.\n\n",
        runs.iter().map(|r| r.seed.to_string()).collect::<Vec<_>>().join(", "),
        config.coach.collect_after_return,
        config.coach.stage1_episodes,
        config.coach.horizon,
        config.sampler.prefix_len,
        config.experiment.stage2_steps,
        config.sampler.alpha,
        config.sampler.mu0,
        config.sampler.mu_schedule.name(),
        config.coach.model.name().to_uppercase(),
        config.coach.finetune_every,
        config.experiment.checkpoint_every,
        eval_episodes
    ));
    md.push_str("## How to read this report\n\n- **Test-time failures** (`test_failures.svg`): episodes out of the held-out set that terminated before the step limit, at each stage-2 checkpoint; lower is better. The line is the mean over training seeds, the band their range.\n- **Test-time return** (`test_return.svg`): mean return on the same episodes.\n- **Training return** (`training_return.svg`): mean return of the accepted training episodes. ADV is expected to be lower: it keeps the hard ones.\n- **Sampler** (`sampler.svg`): ADV's acceptance rate, `mu` and the mean predicted failure probability of scored prefixes.\n- **Failure ratio** = ADV failures / VMC failures at the same checkpoint (below 1: ADV fails less); **return difference** = ADV − VMC mean test return.\n- **Table 1**: CoachNet's mean predicted p(fail) on held-out episodes that failed within H and on those that did not (the paper's Table 1), plus ROC AUC and Brier score.\n\n");
    md.push_str("![test-time failures](test_failures.svg)\n\n![test-time return](test_return.svg)\n\n![training return](training_return.svg)\n\n![sampler](sampler.svg)\n\n");
    md.push_str(&format!(
        "## Table 1: CoachNet after stage 1 ({} held-out episodes per seed, H = {})\n\n",
        config.experiment.coach_eval_episodes, config.coach.horizon
    ));
    md.push_str("| seed | episodes failed | WSP p(fail) on failed | WSP p(fail) on successful | WSP AUC | MLP p(fail) on failed | MLP p(fail) on successful | MLP AUC |\n|---|---|---|---|---|---|---|---|\n");
    for r in runs {
        let (w, m) = (&r.coach_eval.wsp, &r.coach_eval.mlp);
        md.push_str(&format!(
            "| {} | {}/{} | {} | {} | {} | {} | {} | {} |\n",
            r.seed,
            r.coach_eval.failed,
            r.coach_eval.episodes,
            fmt(w.mean_p_fail_on_failed),
            fmt(w.mean_p_fail_on_success),
            fmt(w.auc),
            fmt(m.mean_p_fail_on_failed),
            fmt(m.mean_p_fail_on_success),
            fmt(m.auc)
        ));
    }
    let t = |k: &str, f: &str| fmt(table1[k][f].as_f64());
    md.push_str(&format!(
        "| mean | | {} | {} | {} | {} | {} | {} |\n\n",
        t("wsp", "mean_p_fail_on_failed"),
        t("wsp", "mean_p_fail_on_success"),
        t("wsp", "auc"),
        t("mlp", "mean_p_fail_on_failed"),
        t("mlp", "mean_p_fail_on_success"),
        t("mlp", "auc")
    ));
    md.push_str("## Stage 2 at each checkpoint (mean over seeds)\n\n| env steps | VMC failures | ADV failures | failure ratio | VMC return | ADV return | return difference |\n|---|---|---|---|---|---|---|\n");
    for k in 0..grid.len() {
        md.push_str(&format!(
            "| {} | {:.1} | {:.1} | {} | {:.1} | {:.1} | {:.1} |\n",
            grid[k],
            vmc_fail_mean[k],
            adv_fail_mean[k],
            if avg_ratio[k].is_finite() {
                format!("{:.2}", avg_ratio[k])
            } else {
                "–".into()
            },
            vmc_ret_mean[k],
            adv_ret_mean[k],
            avg_diff[k]
        ));
    }
    if let Some(last_interval) = intervals.last() {
        md.push_str(&format!(
            "\n## How sure: {:.0} % intervals\n\nFailure rates and the failure ratio from {} bootstrap resamples of the training seeds and, within each, their {} held-out episodes (the two arms paired by seed); IQM = interquartile mean of the held-out returns; P(ADV fails less) = the probability that a seed's ADV agent fails less often than a seed's VMC agent (ties half).\n\n**At the last checkpoint ({} steps) the failure ratio ADV/VMC is {}: {}.**\n\n| env steps | VMC failure rate | ADV failure rate | ADV / VMC | difference | VMC return IQM | ADV return IQM | P(ADV fails less) |\n|---|---|---|---|---|---|---|---|\n",
            100.0 * CONFIDENCE,
            BOOTSTRAP_REPS,
            eval_episodes,
            last_interval.env_steps,
            interval_cell(&last_interval.failure_ratio, 2),
            last_interval.verdict()
        ));
        for c in &intervals {
            md.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {:.2} |\n",
                c.env_steps,
                interval_cell(&c.vmc_failure_rate, 3),
                interval_cell(&c.adv_failure_rate, 3),
                interval_cell(&c.failure_ratio, 2),
                c.verdict(),
                interval_cell(&c.vmc_return_iqm, 1),
                interval_cell(&c.adv_return_iqm, 1),
                c.probability_adv_fails_less
            ));
        }
    }
    md.push_str(&format!(
        "\n## Last checkpoint, per seed ({} steps)\n\n| seed | VMC failures | ADV failures | VMC return | ADV return | VMC wall s | ADV wall s | ADV accepted steps |\n|---|---|---|---|---|---|---|---|\n",
        grid.get(last).copied().unwrap_or(0)
    ));
    for (i, r) in runs.iter().enumerate() {
        md.push_str(&format!(
            "| {} | {:.0} | {:.0} | {:.1} | {:.1} | {:.1} | {:.1} | {} of {} |\n",
            r.seed,
            vmc_fail[i].get(last).copied().unwrap_or(f64::NAN),
            adv_fail[i].get(last).copied().unwrap_or(f64::NAN),
            vmc_ret[i].get(last).copied().unwrap_or(f64::NAN),
            adv_ret[i].get(last).copied().unwrap_or(f64::NAN),
            vmc_summaries[i].wall_seconds,
            adv_summaries[i].wall_seconds,
            adv_summaries[i].env_steps_accepted,
            adv_summaries[i].env_steps_total
        ));
    }
    md.push_str(&format!(
        "\nWall time of stage 2 over all seeds (training only, evaluations excluded): VMC {:.1} s, ADV {:.1} s, ratio {:.3}. Of ADV's, CoachNet's scoring took {:.2} s and its fine-tuning {:.2} s ({:.1} % of VMC's time); the same run timed twice on a shared machine can differ by 10 % or more.\n",
        wall_vmc,
        wall_adv,
        wall_adv / vmc_time,
        coach_score,
        coach_finetune,
        100.0 * (coach_score + coach_finetune) / vmc_time
    ));
    write_atomic(&dir.join("report.md"), md.as_bytes())?;
    Ok(())
}
