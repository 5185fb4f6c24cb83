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

/// Starts an experiment in `out` or continues the one there. A new (or empty) directory gets
/// the config and the plan; one that holds a plan continues only if it is the same experiment
/// (same config, seeds and arms), so that finished jobs are never mixed with others.
pub fn open_experiment(out: &Path, config: &Config, seeds: &[u64]) -> Result<Plan> {
    config.validate()?;
    let plan = Plan::new(seeds, &config.experiment.arms)?;
    let plan_file = out.join("plan.json");
    if plan_file.is_file() {
        let (stored_config, stored) = load_experiment(out)?;
        if stored_config != *config {
            return Err(Error::InvalidConfig(format!(
                "{} holds an experiment with another config (see its config.toml); continue it \
                 with the same --config and --set, or pass another --out",
                out.display()
            )));
        }
        if stored != plan {
            return Err(Error::InvalidConfig(format!(
                "{} holds an experiment over seeds {:?} and arms {:?}; continue it with the same \
                 --seeds, or pass another --out",
                out.display(),
                stored.seeds,
                stored.arms.iter().map(|a| a.name()).collect::<Vec<_>>()
            )));
        }
        return Ok(stored);
    }
    create_run_dir(out)?;
    std::fs::create_dir_all(out.join("jobs")).map_err(|e| Error::io(out.join("jobs"), e))?;
    write_atomic(&out.join("config.toml"), config.to_toml().as_bytes())?;
    write_atomic(
        &plan_file,
        serde_json::to_string_pretty(&plan)
            .expect("a plan serialises")
            .as_bytes(),
    )?;
    Ok(plan)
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
        let plan = Plan::new(&[1, 2], &Arm::ALL).unwrap();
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
        assert!(Plan::new(&[1, 1], &Arm::ALL).is_err());
        assert!(Plan::new(&[], &Arm::ALL).is_err());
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
