//! Running a plan on this machine: every job in this process, one after another, or `N` jobs at
//! a time, each in a process of its own (`coachnet job <dir> <id>`), with the cores split
//! between them.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use crate::config::Config;
use crate::envs::factory::EnvFactory;
use crate::error::{Error, Result};
use crate::experiment::jobs::{JobContext, JobOutcome, run_job};
use crate::experiment::plan::{Plan, is_done, log_path, open_experiment};
use crate::interrupt;
use crate::train::TrainOptions;

/// How to say an interrupted experiment goes on.
fn resume_hint(out: &Path) -> String {
    format!(
        "run the same command again to continue {}: finished jobs are kept, and a job that was \
         running goes on from where it stopped (with `physics.worlds = \"shared\"`, from its \
         beginning)",
        out.display()
    )
}

/// Runs every unfinished job of `plan` in this process, in the plan's order.
pub fn run_in_process(ctx: &JobContext<'_>, plan: &Plan) -> Result<()> {
    for job in &plan.jobs {
        match run_job(ctx, plan, &job.id) {
            Ok(JobOutcome::AlreadyDone) => eprintln!("job {}: finished before", job.id),
            Ok(JobOutcome::Ran(seconds)) => eprintln!("job {}: done in {seconds:.1} s", job.id),
            Err(Error::Interrupted(at)) => {
                return Err(Error::Interrupted(format!(
                    "{at} (job {}); {}",
                    job.id,
                    resume_hint(ctx.out)
                )));
            }
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

/// Jobs in processes of their own.
#[derive(Debug, Clone)]
pub struct Processes {
    /// The program that runs `job <dir> <id>` (the `coachnet` binary, or one of your own built
    /// on the crate's command line).
    pub program: PathBuf,
    /// Jobs at a time.
    pub jobs: usize,
    /// `physics.threads` of each job.
    pub physics_threads: usize,
}

impl Processes {
    /// `jobs` at a time with the machine's cores split between them.
    pub fn split_cores(program: PathBuf, jobs: usize) -> Processes {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        Processes {
            program,
            jobs: jobs.max(1),
            physics_threads: (cores / jobs.max(1)).max(1),
        }
    }
}

/// Runs every unfinished job of the experiment in `out`, `procs.jobs` at a time, each as soon as
/// the jobs it waits for have finished. Each job's output goes to `<out>/jobs/<id>.log`. A job
/// that fails stops new starts; the running ones are waited for.
pub fn run_in_processes(out: &Path, plan: &Plan, procs: &Processes) -> Result<()> {
    let mut running: Vec<(String, Child)> = Vec::new();
    let mut failed: Vec<String> = Vec::new();
    loop {
        let mut still = Vec::new();
        for (id, mut child) in running.drain(..) {
            match child.try_wait().map_err(|e| Error::io(&procs.program, e))? {
                Some(status) if status.success() => eprintln!("job {id}: done"),
                Some(_) if interrupt::requested() => eprintln!("job {id}: stopped"),
                Some(status) => {
                    eprintln!(
                        "job {id}: failed ({status}); see {}",
                        log_path(out, &id).display()
                    );
                    failed.push(id);
                }
                None => still.push((id, child)),
            }
        }
        running = still;
        let stopping = interrupt::requested() || !failed.is_empty();
        let ready: Vec<&str> = if stopping {
            Vec::new()
        } else {
            plan.jobs
                .iter()
                .filter(|j| {
                    !is_done(out, &j.id)
                        && !running.iter().any(|(id, _)| id == &j.id)
                        && j.after.iter().all(|dep| is_done(out, dep))
                })
                .map(|j| j.id.as_str())
                .collect()
        };
        for id in ready.into_iter().take(procs.jobs - running.len()) {
            running.push((id.to_string(), spawn(out, id, procs)?));
            eprintln!("job {id}: started");
        }
        if running.is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    if interrupt::requested() {
        return Err(Error::Interrupted(format!(
            "while jobs ran; {}",
            resume_hint(out)
        )));
    }
    if !failed.is_empty() {
        return Err(Error::InvalidConfig(format!(
            "{} job(s) failed: {}; their logs are in {}",
            failed.len(),
            failed.join(", "),
            out.join("jobs").display()
        )));
    }
    let unfinished: Vec<&str> = plan
        .jobs
        .iter()
        .filter(|j| !is_done(out, &j.id))
        .map(|j| j.id.as_str())
        .collect();
    if !unfinished.is_empty() {
        return Err(Error::InvalidConfig(format!(
            "jobs that could not start: {}",
            unfinished.join(", ")
        )));
    }
    Ok(())
}

fn spawn(out: &Path, id: &str, procs: &Processes) -> Result<Child> {
    let log = log_path(out, id);
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log)
        .map_err(|e| Error::io(&log, e))?;
    let err = file.try_clone().map_err(|e| Error::io(&log, e))?;
    Command::new(&procs.program)
        .arg("job")
        .arg(out)
        .arg(id)
        .arg("--physics-threads")
        .arg(procs.physics_threads.to_string())
        .arg("--quiet")
        .stdin(Stdio::null())
        .stdout(file)
        .stderr(err)
        .spawn()
        .map_err(|e| Error::io(&procs.program, e))
}

/// Runs (or continues) the whole experiment into `out` in this process, and writes the report.
/// `out` must be new, empty, or hold the same experiment.
pub fn run_experiment(
    config: &Config,
    env: &EnvFactory,
    seeds: &[u64],
    out: &Path,
    options: &TrainOptions,
    telemetry: Option<&rerun::RecordingStream>,
) -> Result<Plan> {
    let (plan, _) = open_experiment(out, config, seeds)?;
    let ctx = JobContext {
        out,
        config,
        env,
        options: options.clone(),
        telemetry,
    };
    run_in_process(&ctx, &plan)?;
    Ok(plan)
}
