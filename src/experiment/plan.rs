//! An experiment as a plan of jobs with dependencies, and where each job's files are.
//!
//! ```text
//! <out>/config.toml, plan.json
//! <out>/jobs/<id>.done.json   written (atomically) when job <id> has finished
//! <out>/jobs/<id>.log         the job's output, when it ran in a process of its own
//! <out>/seed-<s>/stage1/      stage 1: an ordinary run directory (its final checkpoint holds CoachNet)
//! <out>/seed-<s>/coach_eval.json, coach_eval.md
//! <out>/seed-<s>/<arm>/       each stage-2 arm: a run directory with evaluations.jsonl
//! <out>/report/               plots, report.md, summary.json
//! ```

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

use crate::config::{Arm, Config};
use crate::error::{Error, Result};
use crate::run_dir::{create_run_dir, write_atomic};

/// What one job does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum JobKind {
    /// Stage 1 of a training seed, CoachNet's training, and its Table 1 on held-out seeds.
    Stage1 {
        /// The training seed.
        seed: u64,
    },
    /// One stage-2 arm of a training seed, from its stage-1 checkpoint.
    Arm {
        /// The training seed.
        seed: u64,
        /// The arm.
        arm: Arm,
    },
    /// The report over every finished run.
    Report,
}

/// One job: its id, what it does, and the jobs it waits for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Job {
    /// Unique within the plan, e.g. `stage1-seed-3`, `adv-seed-3`, `report`.
    pub id: String,
    /// What it runs.
    #[serde(flatten)]
    pub kind: JobKind,
    /// Ids of the jobs that must have finished first.
    pub after: Vec<String>,
}

/// The jobs of an experiment, in an order that respects their dependencies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// Training seeds.
    pub seeds: Vec<u64>,
    /// Stage-2 arms.
    pub arms: Vec<Arm>,
    /// Every job.
    pub jobs: Vec<Job>,
}

/// The id of a seed's stage-1 job.
pub fn stage1_id(seed: u64) -> String {
    format!("stage1-seed-{seed}")
}

/// The id of a seed's stage-2 job of `arm`.
pub fn arm_id(arm: Arm, seed: u64) -> String {
    format!("{}-seed-{seed}", arm.name())
}

/// The id of the report job.
pub const REPORT_ID: &str = "report";

impl Plan {
    /// The plan of `arms` over `seeds`: stage 1 per seed; then the arms that need only stage 1;
    /// then those that follow ADV's acceptance rate (after ADV of their seed); then the report.
    pub fn new(seeds: &[u64], arms: &[Arm]) -> Result<Plan> {
        if seeds.is_empty() {
            return Err(Error::InvalidConfig(
                "--seeds must name at least one seed".into(),
            ));
        }
        if let Some((_, repeated)) = seeds
            .iter()
            .enumerate()
            .find(|(i, s)| seeds[..*i].contains(s))
        {
            return Err(Error::InvalidConfig(format!(
                "training seed {repeated} is listed twice; each training seed is one run of every \
                 stage, so list each once"
            )));
        }
        let mut jobs: Vec<Job> = seeds
            .iter()
            .map(|&seed| Job {
                id: stage1_id(seed),
                kind: JobKind::Stage1 { seed },
                after: Vec::new(),
            })
            .collect();
        for follows in [false, true] {
            for &seed in seeds {
                for &arm in arms.iter().filter(|a| a.follows_adv() == follows) {
                    let mut after = vec![stage1_id(seed)];
                    if follows {
                        after.push(arm_id(Arm::Adv, seed));
                    }
                    jobs.push(Job {
                        id: arm_id(arm, seed),
                        kind: JobKind::Arm { seed, arm },
                        after,
                    });
                }
            }
        }
        let after = jobs.iter().map(|j| j.id.clone()).collect();
        jobs.push(Job {
            id: REPORT_ID.into(),
            kind: JobKind::Report,
            after,
        });
        Ok(Plan {
            seeds: seeds.to_vec(),
            arms: arms.to_vec(),
            jobs,
        })
    }

    /// The job with this id.
    pub fn job(&self, id: &str) -> Result<&Job> {
        self.jobs.iter().find(|j| j.id == id).ok_or_else(|| {
            Error::InvalidConfig(format!(
                "the plan has no job `{id}`; its jobs are {}",
                self.jobs
                    .iter()
                    .map(|j| j.id.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })
    }

    /// Whether every seed and every arm of `other` is in this plan too, and so every job of
    /// `other` but its report.
    pub fn includes(&self, other: &Plan) -> bool {
        other.seeds.iter().all(|s| self.seeds.contains(s))
            && other.arms.iter().all(|a| self.arms.contains(a))
    }

    /// The jobs in dependency layers: each layer's jobs wait only for earlier layers'.
    pub fn layers(&self) -> Vec<Vec<&Job>> {
        let mut depth: Vec<usize> = Vec::with_capacity(self.jobs.len());
        for job in &self.jobs {
            let d = job
                .after
                .iter()
                .filter_map(|a| self.jobs.iter().position(|j| &j.id == a))
                .map(|i| depth[i] + 1)
                .max()
                .unwrap_or(0);
            depth.push(d);
        }
        let layers = depth.iter().max().map_or(0, |d| d + 1);
        (0..layers)
            .map(|layer| {
                self.jobs
                    .iter()
                    .zip(&depth)
                    .filter(|(_, d)| **d == layer)
                    .map(|(j, _)| j)
                    .collect()
            })
            .collect()
    }
}

/// The directory of a training seed.
pub fn seed_dir(out: &Path, seed: u64) -> PathBuf {
    out.join(format!("seed-{seed}"))
}

/// The run directory of a seed's stage-2 arm.
pub fn arm_dir(out: &Path, seed: u64, arm: Arm) -> PathBuf {
    seed_dir(out, seed).join(arm.name())
}

/// The file that says job `id` has finished.
pub fn done_marker(out: &Path, id: &str) -> PathBuf {
    out.join("jobs").join(format!("{id}.done.json"))
}

/// The log of job `id` when it runs in a process of its own.
pub fn log_path(out: &Path, id: &str) -> PathBuf {
    out.join("jobs").join(format!("{id}.log"))
}

/// Whether job `id` has finished.
pub fn is_done(out: &Path, id: &str) -> bool {
    done_marker(out, id).is_file()
}

/// The files and directories a job writes, removed before it (re)starts so a job killed
/// half-way starts clean.
pub fn job_outputs(out: &Path, kind: JobKind) -> Vec<PathBuf> {
    match kind {
        JobKind::Stage1 { seed } => {
            let dir = seed_dir(out, seed);
            vec![
                dir.join("stage1"),
                dir.join("coach_eval.json"),
                dir.join("coach_eval.md"),
            ]
        }
        JobKind::Arm { seed, arm } => vec![arm_dir(out, seed, arm)],
        JobKind::Report => vec![out.join("report")],
    }
}

/// What [`open_experiment`] found in the directory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Opening {
    /// No experiment: the config and the plan were written.
    New,
    /// The same experiment, continued as it is.
    Continued,
    /// A narrower experiment, widened to the plan; its finished jobs are kept.
    Widened {
        /// Jobs of the plan that the stored one did not have.
        new_jobs: usize,
    },
}

/// Starts an experiment in `out` or continues the one there. A new (or empty) directory gets
/// the config and the plan. One that holds a plan continues only with the same config, and
/// with seeds and arms that include all of its own, so that finished jobs are never mixed with
/// others: the same seeds and arms continue it, and more of either widen it.
pub fn open_experiment(out: &Path, config: &Config, seeds: &[u64]) -> Result<(Plan, Opening)> {
    config.validate()?;
    let plan = Plan::new(seeds, &config.experiment.arms)?;
    let plan_file = out.join("plan.json");
    if plan_file.is_file() {
        let (stored_config, stored) = load_experiment(out)?;
        let mut arms_aside = config.clone();
        arms_aside.experiment.arms = stored_config.experiment.arms.clone();
        if stored_config != arms_aside {
            return Err(Error::InvalidConfig(format!(
                "{} holds an experiment with another config (see its config.toml); continue it \
                 with the same --config and --set (experiment.arms may add arms), or pass \
                 another --out",
                out.display()
            )));
        }
        if stored == plan {
            return Ok((stored, Opening::Continued));
        }
        if !plan.includes(&stored) {
            return Err(Error::InvalidConfig(format!(
                "{} holds an experiment over seeds {:?} and arms {:?}; continue it with the same \
                 --seeds and experiment.arms, widen it with more (keeping every one it has), or \
                 pass another --out",
                out.display(),
                stored.seeds,
                stored.arms.iter().map(|a| a.name()).collect::<Vec<_>>()
            )));
        }
        widen(out, config, &plan)?;
        let new_jobs = plan
            .jobs
            .iter()
            .filter(|job| stored.job(&job.id).is_err())
            .count();
        return Ok((plan, Opening::Widened { new_jobs }));
    }
    create_run_dir(out)?;
    std::fs::create_dir_all(out.join("jobs")).map_err(|e| Error::io(out.join("jobs"), e))?;
    write_experiment(out, config, &plan)?;
    Ok((plan, Opening::New))
}

/// Replaces the experiment in `out` by `plan`, which includes it: its finished jobs are kept
/// (no job reads the list of arms or seeds, so each is what it would have been in the wider
/// plan), the new jobs run when it is continued, and the report is made again. The report's
/// marker goes first and the plan last, so that an experiment stopped part-way through this
/// is widened again by the same command.
fn widen(out: &Path, config: &Config, plan: &Plan) -> Result<()> {
    let marker = done_marker(out, REPORT_ID);
    if marker.is_file() {
        std::fs::remove_file(&marker).map_err(|e| Error::io(&marker, e))?;
    }
    write_experiment(out, config, plan)
}

/// Writes `config.toml`, then `plan.json`, each atomically.
fn write_experiment(out: &Path, config: &Config, plan: &Plan) -> Result<()> {
    write_atomic(&out.join("config.toml"), config.to_toml().as_bytes())?;
    write_atomic(
        &out.join("plan.json"),
        serde_json::to_string_pretty(plan)
            .expect("a plan serialises")
            .as_bytes(),
    )
}

/// The config and plan of the experiment in `out`.
pub fn load_experiment(out: &Path) -> Result<(Config, Plan)> {
    let plan_file = out.join("plan.json");
    if !plan_file.is_file() {
        return Err(Error::InvalidConfig(format!(
            "{} holds no experiment (no plan.json); write one with `coachnet experiment --plan \
             --out {}`",
            out.display(),
            out.display()
        )));
    }
    let config = Config::load(&out.join("config.toml"))?;
    let text = std::fs::read_to_string(&plan_file).map_err(|e| Error::io(&plan_file, e))?;
    let plan: Plan = serde_json::from_str(&text).map_err(|e| Error::Serde {
        path: plan_file.clone(),
        reason: e.to_string(),
    })?;
    Ok((config, plan))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plan_orders_jobs_by_their_dependencies() {
        let plan = Plan::new(&[1, 2], &Arm::DEFAULT).unwrap();
        let ids: Vec<&str> = plan.jobs.iter().map(|j| j.id.as_str()).collect();
        assert_eq!(
            ids,
            [
                "stage1-seed-1",
                "stage1-seed-2",
                "vmc-seed-1",
                "adv-seed-1",
                "plr-seed-1",
                "vmc-seed-2",
                "adv-seed-2",
                "plr-seed-2",
                "random-seed-1",
                "learnability-seed-1",
                "random-seed-2",
                "learnability-seed-2",
                "report",
            ]
        );
        assert_eq!(
            plan.job("random-seed-2").unwrap().after,
            ["stage1-seed-2", "adv-seed-2"]
        );
        // Every dependency comes earlier.
        for (i, job) in plan.jobs.iter().enumerate() {
            for dep in &job.after {
                assert!(plan.jobs[..i].iter().any(|j| &j.id == dep), "{dep}");
            }
        }
        let layers: Vec<usize> = plan.layers().iter().map(Vec::len).collect();
        assert_eq!(layers, [2, 6, 4, 1]);
        assert!(plan.job("nope").is_err());
        assert!(Plan::new(&[1, 1], &Arm::DEFAULT).is_err());
        assert!(Plan::new(&[], &Arm::DEFAULT).is_err());
    }

    fn smoke(arms: &str) -> Config {
        Config::resolve("smoke", &[format!("experiment.arms={arms}")]).unwrap()
    }

    #[test]
    fn more_seeds_or_arms_widen_an_experiment_and_fewer_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("exp");
        let narrow = smoke(r#"["vmc", "adv"]"#);
        let (plan, opening) = open_experiment(&out, &narrow, &[1, 2]).unwrap();
        assert_eq!(opening, Opening::New);
        assert_eq!(plan.jobs.len(), 2 + 4 + 1);
        for id in ["stage1-seed-1", "vmc-seed-1", REPORT_ID] {
            std::fs::write(done_marker(&out, id), "{}").unwrap();
        }
        // The same experiment continues unchanged.
        assert_eq!(
            open_experiment(&out, &narrow, &[1, 2]).unwrap(),
            (plan.clone(), Opening::Continued)
        );
        assert!(is_done(&out, REPORT_ID));
        // Fewer arms, fewer seeds, or another seed in place of one are refused, and the
        // directory is left as it was.
        for (config, seeds) in [
            (smoke(r#"["vmc"]"#), vec![1, 2]),
            (narrow.clone(), vec![1]),
            (narrow.clone(), vec![1, 3]),
            (smoke(r#"["vmc", "plr"]"#), vec![1, 2]),
        ] {
            let err = open_experiment(&out, &config, &seeds)
                .unwrap_err()
                .to_string();
            assert!(err.contains("widen it with more"), "{err}");
        }
        let mut other = narrow.clone();
        other.seed += 1;
        let err = open_experiment(&out, &other, &[1, 2])
            .unwrap_err()
            .to_string();
        assert!(err.contains("another config"), "{err}");
        assert_eq!(
            load_experiment(&out).unwrap(),
            (narrow.clone(), plan.clone())
        );
        assert!(is_done(&out, REPORT_ID));
        // A third arm and a third seed: the wider plan and config are stored, the finished
        // jobs stay finished, and the report is to be made again.
        let wide = smoke(r#"["vmc", "adv", "random"]"#);
        let (widened, opening) = open_experiment(&out, &wide, &[1, 2, 3]).unwrap();
        // Seed 3's stage 1 and three arms, and a random arm for seeds 1 and 2.
        assert_eq!(opening, Opening::Widened { new_jobs: 6 });
        assert_eq!(
            widened,
            Plan::new(&[1, 2, 3], &wide.experiment.arms).unwrap()
        );
        assert!(widened.includes(&plan) && !plan.includes(&widened));
        assert_eq!(
            load_experiment(&out).unwrap(),
            (wide.clone(), widened.clone())
        );
        assert!(is_done(&out, "stage1-seed-1") && is_done(&out, "vmc-seed-1"));
        assert!(!is_done(&out, REPORT_ID));
        assert_eq!(
            open_experiment(&out, &wide, &[1, 2, 3]).unwrap(),
            (widened, Opening::Continued)
        );
    }

    #[test]
    fn a_plan_reads_back_as_written() {
        let plan = Plan::new(&[3], &[Arm::Vmc, Arm::Adv]).unwrap();
        let text = serde_json::to_string(&plan).unwrap();
        assert!(
            text.contains(r#""kind":"arm","seed":3,"arm":"adv""#),
            "{text}"
        );
        assert_eq!(serde_json::from_str::<Plan>(&text).unwrap(), plan);
    }
}
