//! Learning curves of training runs, grouped by environment (`coachnet curves`): the held-out
//! evaluation of every checkpoint (`evaluations.jsonl`, which `coachnet train
//! --evaluate-checkpoints` writes), as the mean and the min-max range over training seeds,
//! against reference returns such as a published PPO figure.

use plotters::style::RGBColor;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use crate::config::Config;
use crate::error::{Error, Result};
use crate::report::plot::{Curve, across_seeds, line_plot};
use crate::run_dir::write_atomic;
use crate::train::{CheckpointEvaluation, read_evaluations};

/// A reference return for one environment, drawn as a dashed line.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Reference {
    /// The environment it is for (`env.name`).
    pub env: String,
    /// The reference mean episode return.
    pub mean_return: f64,
    /// What it is, for the legend and the table.
    pub label: String,
}

impl FromStr for Reference {
    type Err = String;

    /// `ENV=RETURN` or `ENV=RETURN:LABEL`, e.g. `hopper=2575:zoo PPO (PyBullet)`.
    fn from_str(text: &str) -> std::result::Result<Self, String> {
        let usage = "give a reference as ENV=RETURN or ENV=RETURN:LABEL, e.g. hopper=2575:zoo";
        let (env, rest) = text
            .split_once('=')
            .ok_or_else(|| format!("`{text}` has no `=`: {usage}"))?;
        let (value, label) = rest.split_once(':').unwrap_or((rest, "reference"));
        let env = env.trim();
        if env.is_empty() {
            return Err(format!("`{text}` names no environment: {usage}"));
        }
        let mean_return: f64 = value
            .trim()
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| format!("`{value}` in `{text}` is not a finite number: {usage}"))?;
        Ok(Reference {
            env: env.to_string(),
            mean_return,
            label: label.trim().to_string(),
        })
    }
}

/// One training run's checkpoint evaluations.
#[derive(Debug, Clone)]
pub struct CurveRun {
    /// Its directory.
    pub dir: PathBuf,
    /// `env.name` of its config.
    pub env: String,
    /// Its training seed.
    pub seed: u64,
    /// One evaluation per checkpoint, in step order.
    pub evaluations: Vec<CheckpointEvaluation>,
}

impl CurveRun {
    /// Reads a run directory: its `config.toml` and `evaluations.jsonl`. A directory without
    /// checkpoint evaluations is an error that says how to make them.
    pub fn load(dir: &Path) -> Result<CurveRun> {
        let config_path = dir.join("config.toml");
        if !config_path.is_file() {
            return Err(Error::Curves(format!(
                "{} is not a run directory (it has no config.toml)",
                dir.display()
            )));
        }
        let config = Config::load(&config_path)?;
        let mut evaluations = read_evaluations(&dir.join("evaluations.jsonl"))?;
        if evaluations.is_empty() {
            return Err(Error::Curves(format!(
                "{} has no checkpoint evaluations (evaluations.jsonl): train it with \
                 `coachnet train --evaluate-checkpoints`",
                dir.display()
            )));
        }
        evaluations.sort_by_key(|e| e.env_steps);
        Ok(CurveRun {
            dir: dir.to_path_buf(),
            env: config.env.name.clone(),
            seed: config.seed,
            evaluations,
        })
    }
}

/// One environment's curve over its seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EnvCurve {
    /// The environment.
    pub env: String,
    /// Its runs' training seeds, ascending.
    pub seeds: Vec<u64>,
    /// The checkpoints that every one of its runs evaluated, in env steps, ascending.
    pub steps: Vec<u64>,
    /// Per step: the mean over seeds of the held-out mean return.
    pub mean: Vec<f64>,
    /// Per step: the lowest seed's held-out mean return.
    pub low: Vec<f64>,
    /// Per step: the highest seed's.
    pub high: Vec<f64>,
    /// Per seed (in `seeds` order): the evaluation at the last of `steps`.
    pub last: Vec<SeedFigures>,
}

/// One seed's figures at a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeedFigures {
    /// The training seed.
    pub seed: u64,
    /// Held-out mean return.
    pub mean_return: f64,
    /// Held-out mean forward distance, m (locomotion).
    pub mean_forward_distance: Option<f64>,
    /// Held-out episodes that terminated early.
    pub failures: usize,
    /// Held-out episodes.
    pub episodes: usize,
}

/// Groups runs by environment (sorted by name) and aggregates each over its seeds, at the
/// checkpoints all of them evaluated. Two runs of one environment with one seed are an error.
pub fn env_curves(runs: &[CurveRun]) -> Result<Vec<EnvCurve>> {
    let mut by_env: BTreeMap<&str, Vec<&CurveRun>> = BTreeMap::new();
    for run in runs {
        by_env.entry(&run.env).or_default().push(run);
    }
    by_env
        .into_iter()
        .map(|(env, mut runs)| {
            runs.sort_by_key(|r| r.seed);
            if let Some(pair) = runs.windows(2).find(|w| w[0].seed == w[1].seed) {
                return Err(Error::Curves(format!(
                    "{} and {} are both {env} with seed {}: give each seed once",
                    pair[0].dir.display(),
                    pair[1].dir.display(),
                    pair[0].seed
                )));
            }
            let at = |run: &CurveRun, step: u64| {
                run.evaluations
                    .iter()
                    .find(|e| e.env_steps == step)
                    .map(|e| e.eval.clone())
            };
            let steps: Vec<u64> = runs[0]
                .evaluations
                .iter()
                .map(|e| e.env_steps)
                .filter(|&s| runs.iter().all(|r| at(r, s).is_some()))
                .collect();
            let Some(&last_step) = steps.last() else {
                return Err(Error::Curves(format!(
                    "the {env} runs share no evaluated checkpoint: give them the same \
                     checkpoint.every_steps"
                )));
            };
            // One series per seed over the common steps, each present by construction.
            let series: Vec<Vec<f64>> = runs
                .iter()
                .map(|r| {
                    steps
                        .iter()
                        .filter_map(|&s| at(r, s).map(|e| e.mean_return))
                        .collect()
                })
                .collect();
            let (mean, spread) = across_seeds(&series);
            Ok(EnvCurve {
                env: env.to_string(),
                seeds: runs.iter().map(|r| r.seed).collect(),
                mean,
                low: spread.iter().map(|s| s.0).collect(),
                high: spread.iter().map(|s| s.1).collect(),
                last: runs
                    .iter()
                    .filter_map(|r| at(r, last_step).map(|e| (r.seed, e)))
                    .map(|(seed, e)| SeedFigures {
                        seed,
                        mean_return: e.mean_return,
                        mean_forward_distance: e.mean_forward_distance,
                        failures: e.failures,
                        episodes: e.episodes,
                    })
                    .collect(),
                steps,
            })
        })
        .collect()
}

/// `value` as a share of `reference`.
pub fn share_of_reference(value: f64, reference: f64) -> f64 {
    value / reference
}

/// The colour of the `k`-th environment's curve.
fn env_color(k: usize) -> RGBColor {
    const PALETTE: [RGBColor; 6] = [
        RGBColor(0x1f, 0x77, 0xb4),
        RGBColor(0xd6, 0x27, 0x28),
        RGBColor(0x2c, 0xa0, 0x2c),
        RGBColor(0x94, 0x67, 0xbd),
        RGBColor(0xff, 0x7f, 0x0e),
        RGBColor(0x7f, 0x7f, 0x7f),
    ];
    PALETTE[k % PALETTE.len()]
}

/// What [`write_curves`] wrote.
#[derive(Debug, Clone, Serialize)]
pub struct CurvesReport {
    /// One curve per environment.
    pub envs: Vec<EnvCurve>,
    /// The references drawn.
    pub references: Vec<Reference>,
}

/// Writes `out/learning_curves.svg`, `out/curves.md` and `out/curves.json`. Every reference must
/// name an environment among the runs.
pub fn write_curves(
    runs: &[CurveRun],
    references: &[Reference],
    out: &Path,
) -> Result<CurvesReport> {
    let envs = env_curves(runs)?;
    for r in references {
        if !envs.iter().any(|e| e.env == r.env) {
            let names: Vec<&str> = envs.iter().map(|e| e.env.as_str()).collect();
            return Err(Error::Curves(format!(
                "reference for `{}`, but the runs are of {}",
                r.env,
                names.join(", ")
            )));
        }
    }
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let x_end = envs
        .iter()
        .filter_map(|e| e.steps.last())
        .max()
        .copied()
        .unwrap_or(0) as f64;
    let mut curves = Vec::new();
    for (k, env) in envs.iter().enumerate() {
        let xs: Vec<f64> = env.steps.iter().map(|&s| s as f64).collect();
        curves.push(Curve {
            name: format!("{} ({} seeds)", env.env, env.seeds.len()),
            color: env_color(k),
            points: xs.iter().copied().zip(env.mean.iter().copied()).collect(),
            spread: xs
                .iter()
                .zip(env.low.iter().zip(&env.high))
                .map(|(&x, (&lo, &hi))| (x, lo, hi))
                .collect(),
            dashed: false,
        });
        for r in references.iter().filter(|r| r.env == env.env) {
            curves.push(Curve {
                name: format!("{}: {} ({:.0})", env.env, r.label, r.mean_return),
                color: env_color(k),
                points: vec![(0.0, r.mean_return), (x_end, r.mean_return)],
                spread: Vec::new(),
                dashed: true,
            });
        }
    }
    line_plot(
        &out.join("learning_curves.svg"),
        "Held-out return at each checkpoint (mean and range over seeds)",
        "environment steps",
        "mean return",
        &curves,
    )?;
    let report = CurvesReport {
        envs,
        references: references.to_vec(),
    };
    write_atomic(&out.join("curves.md"), markdown(&report).as_bytes())?;
    let json = serde_json::to_string_pretty(&report).expect("the report serialises");
    write_atomic(&out.join("curves.json"), json.as_bytes())?;
    Ok(report)
}

/// The table: per environment and seed, the figures at the last common checkpoint, their mean,
/// and the mean return as a share of each reference.
fn markdown(report: &CurvesReport) -> String {
    let mut text = String::from(
        "# Learning curves\n\n![held-out return](learning_curves.svg)\n\nHeld-out evaluation \
         (mean action) at the last checkpoint that every seed of an environment evaluated.\n\n\
         | env | seed | env steps | mean return | distance (m) | failures |\n\
         |---|---|---|---|---|---|\n",
    );
    let distance = |d: Option<f64>| d.map_or("–".to_string(), |d| format!("{d:.2}"));
    for env in &report.envs {
        let step = env.steps.last().copied().unwrap_or(0);
        for s in &env.last {
            text += &format!(
                "| {} | {} | {step} | {:.1} | {} | {} of {} |\n",
                env.env,
                s.seed,
                s.mean_return,
                distance(s.mean_forward_distance),
                s.failures,
                s.episodes
            );
        }
        let n = env.last.len() as f64;
        let mean_distance = env
            .last
            .iter()
            .map(|s| s.mean_forward_distance)
            .sum::<Option<f64>>()
            .map(|d| d / n);
        text += &format!(
            "| **{}** | mean | {step} | **{:.1}** | {} | {} of {} |\n",
            env.env,
            env.mean.last().copied().unwrap_or(f64::NAN),
            distance(mean_distance),
            env.last.iter().map(|s| s.failures).sum::<usize>(),
            env.last.iter().map(|s| s.episodes).sum::<usize>()
        );
    }
    if !report.references.is_empty() {
        text +=
            "\n| env | reference | its return | our mean return | share |\n|---|---|---|---|---|\n";
        for r in &report.references {
            let ours = report
                .envs
                .iter()
                .find(|e| e.env == r.env)
                .and_then(|e| e.mean.last().copied())
                .unwrap_or(f64::NAN);
            text += &format!(
                "| {} | {} | {:.1} | {ours:.1} | {:.0} % |\n",
                r.env,
                r.label,
                r.mean_return,
                100.0 * share_of_reference(ours, r.mean_return)
            );
        }
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::EvalReport;

    fn evaluation(env_steps: u64, mean_return: f64) -> CheckpointEvaluation {
        CheckpointEvaluation {
            env_steps,
            env_steps_accepted: env_steps,
            age: env_steps,
            eval: EvalReport {
                episodes: 10,
                failures: 2,
                mean_return,
                std_return: 0.0,
                mean_length: 100.0,
                mean_forward_distance: Some(mean_return / 100.0),
                mean_reward_terms: None,
            },
            episodes: Vec::new(),
        }
    }

    fn run(env: &str, seed: u64, points: &[(u64, f64)]) -> CurveRun {
        CurveRun {
            dir: PathBuf::from(format!("runs/{env}-{seed}")),
            env: env.into(),
            seed,
            evaluations: points.iter().map(|&(s, r)| evaluation(s, r)).collect(),
        }
    }

    #[test]
    fn references_parse_with_and_without_a_label() {
        let r: Reference = "hopper=2575:zoo PPO".parse().unwrap();
        assert_eq!(
            r,
            Reference {
                env: "hopper".into(),
                mean_return: 2575.0,
                label: "zoo PPO".into()
            }
        );
        let r: Reference = "walker2d = 2110.5".parse().unwrap();
        assert_eq!((r.env.as_str(), r.mean_return), ("walker2d", 2110.5));
        assert_eq!(r.label, "reference");
        for bad in ["hopper", "=12", "hopper=abc", "hopper=inf", "hopper=:x"] {
            let e = bad.parse::<Reference>().unwrap_err();
            assert!(e.contains("ENV=RETURN"), "{bad}: {e}");
        }
    }

    #[test]
    fn curves_are_the_mean_and_range_over_seeds_at_the_steps_every_seed_evaluated() {
        let runs = [
            run("walker2d", 2, &[(0, 10.0), (500, 300.0), (1000, 900.0)]),
            run("hopper", 1, &[(0, 20.0), (500, 100.0), (1000, 400.0)]),
            run("hopper", 2, &[(0, 40.0), (500, 200.0)]),
            run("hopper", 3, &[(0, 30.0), (500, 600.0), (1000, 500.0)]),
        ];
        let curves = env_curves(&runs).unwrap();
        let names: Vec<&str> = curves.iter().map(|c| c.env.as_str()).collect();
        assert_eq!(names, ["hopper", "walker2d"]);
        let hopper = &curves[0];
        assert_eq!(hopper.seeds, [1, 2, 3]);
        assert_eq!(hopper.steps, [0, 500], "seed 2 has no step 1000");
        assert_eq!(hopper.mean, [30.0, 300.0]);
        assert_eq!(hopper.low, [20.0, 100.0]);
        assert_eq!(hopper.high, [40.0, 600.0]);
        let last: Vec<(u64, f64)> = hopper
            .last
            .iter()
            .map(|s| (s.seed, s.mean_return))
            .collect();
        assert_eq!(last, [(1, 100.0), (2, 200.0), (3, 600.0)]);
        assert_eq!(curves[1].steps, [0, 500, 1000]);
        assert_eq!(curves[1].mean, [10.0, 300.0, 900.0]);
    }

    #[test]
    fn a_seed_given_twice_or_runs_without_a_common_checkpoint_are_errors() {
        let twice = [run("hopper", 1, &[(0, 1.0)]), run("hopper", 1, &[(0, 2.0)])];
        let e = env_curves(&twice).unwrap_err().to_string();
        assert!(
            e.contains("seed 1") && e.contains("give each seed once"),
            "{e}"
        );
        let apart = [
            run("hopper", 1, &[(100, 1.0)]),
            run("hopper", 2, &[(200, 2.0)]),
        ];
        let e = env_curves(&apart).unwrap_err().to_string();
        assert!(e.contains("share no evaluated checkpoint"), "{e}");
    }

    #[test]
    fn the_share_of_a_reference_is_the_ratio() {
        assert_eq!(share_of_reference(2060.0, 2575.0), 0.8);
        assert_eq!(share_of_reference(0.0, 10.0), 0.0);
    }

    #[test]
    fn the_table_gives_each_seed_the_mean_and_the_share_of_the_reference() {
        let runs = [
            run("hopper", 1, &[(0, 20.0), (500, 1000.0)]),
            run("hopper", 2, &[(0, 40.0), (500, 2000.0)]),
        ];
        let dir = tempfile::tempdir().unwrap();
        let refs = ["hopper=2000:zoo".parse().unwrap()];
        let report = write_curves(&runs, &refs, dir.path()).unwrap();
        assert_eq!(report.envs[0].mean, [30.0, 1500.0]);
        let md = std::fs::read_to_string(dir.path().join("curves.md")).unwrap();
        assert!(
            md.contains("| hopper | 1 | 500 | 1000.0 | 10.00 | 2 of 10 |"),
            "{md}"
        );
        assert!(
            md.contains("| **hopper** | mean | 500 | **1500.0** | 15.00 | 4 of 20 |"),
            "{md}"
        );
        assert!(
            md.contains("| hopper | zoo | 2000.0 | 1500.0 | 75 % |"),
            "{md}"
        );
        assert!(dir.path().join("learning_curves.svg").is_file());
        let e = write_curves(&runs, &["walker2d=1:x".parse().unwrap()], dir.path())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("reference for `walker2d`, but the runs are of hopper"),
            "{e}"
        );
    }
}
