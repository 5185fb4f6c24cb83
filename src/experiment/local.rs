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
use crate::experiment::plan::{
    JobKind, Plan, arm_dir, is_done, job_outputs, log_path, open_experiment, seed_dir,
};
use crate::interrupt;
use crate::run_dir::lock_dir;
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
    check_finished_jobs(ctx.out, plan)?;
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
    check_finished_jobs(out, plan)?;
    let mut running: Vec<(String, Child)> = Vec::new();
    let mut failed: Vec<String> = Vec::new();
    let mut killed: Vec<String> = Vec::new();
    let mut stop_passed_on = false;
    loop {
        if interrupt::requested() && !stop_passed_on {
            // Each job stops at its next control step and writes its resume point, as this
            // process does on Ctrl-C; a signal sent to this process alone would not reach them.
            for (_, child) in &running {
                pass_stop_on(child);
            }
            stop_passed_on = true;
        }
        let mut still = Vec::new();
        for (id, mut child) in running.drain(..) {
            match child.try_wait().map_err(|e| Error::io(&procs.program, e))? {
                Some(status) if status.success() => eprintln!("job {id}: done"),
                Some(_) if interrupt::requested() => eprintln!("job {id}: stopped"),
                Some(status) => {
                    let (what, list) = match killed_by(&status) {
                        Some(signal) => (format!("killed by {signal}"), &mut killed),
                        None => (format!("failed ({status})"), &mut failed),
                    };
                    eprintln!("job {id}: {what}; see {}", log_path(out, &id).display());
                    list.push(id);
                }
                None => still.push((id, child)),
            }
        }
        running = still;
        let stopping = interrupt::requested() || !failed.is_empty() || !killed.is_empty();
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
    if !failed.is_empty() || !killed.is_empty() {
        return Err(Error::Jobs {
            failed,
            killed,
            logs: out.join("jobs"),
        });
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

/// The signal that ended a job's process, by name, or `None` if it exited.
fn killed_by(status: &std::process::ExitStatus) -> Option<String> {
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        let signal = status.signal()?;
        Some(
            nix::sys::signal::Signal::try_from(signal)
                .map_or_else(|_| format!("signal {signal}"), |s| s.as_str().to_string()),
        )
    }
    #[cfg(not(unix))]
    {
        let _ = status;
        None
    }
}

/// Asks a job's process to stop at its next control step (SIGINT, as Ctrl-C would).
fn pass_stop_on(child: &Child) {
    #[cfg(unix)]
    {
        use nix::sys::signal::{Signal, kill};
        use nix::unistd::Pid;
        if let Ok(pid) = i32::try_from(child.id()) {
            let _ = kill(Pid::from_raw(pid), Signal::SIGINT);
        }
    }
    #[cfg(not(unix))]
    let _ = child;
}

/// Makes `command`'s process die with this one, whatever ends this one (`kill -9` included), so
/// that no job goes on writing into an experiment that a later command continues.
fn die_with_parent(command: &mut Command) {
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::process::CommandExt;
        let parent = nix::unistd::getpid();
        // SAFETY: between fork and exec the closure makes two system calls (prctl and getppid),
        // both async-signal-safe, and allocates nothing.
        unsafe {
            command.pre_exec(move || {
                nix::sys::prctl::set_pdeathsig(nix::sys::signal::Signal::SIGKILL)
                    .map_err(std::io::Error::from)?;
                // The parent may have died before the call above: then nothing would kill us.
                if nix::unistd::getppid() != parent {
                    return Err(std::io::Error::other("the experiment's process has ended"));
                }
                Ok(())
            });
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = command;
}

/// Checks that every job marked done left files that parse: a job whose files were broken (by
/// two processes writing them at once, say) is named with the file and how to run it again,
/// before anything reads them.
pub fn check_finished_jobs(out: &Path, plan: &Plan) -> Result<()> {
    for job in plan.jobs.iter().filter(|j| is_done(out, &j.id)) {
        for file in finished_files(out, job.kind) {
            if let Err(e) = parses(&file) {
                return Err(Error::BrokenJob {
                    id: job.id.clone(),
                    file,
                    reason: e,
                    marker: crate::experiment::plan::done_marker(out, &job.id),
                    outputs: job_outputs(out, job.kind),
                });
            }
        }
    }
    Ok(())
}

/// The files a finished job leaves that later jobs and the report read.
fn finished_files(out: &Path, kind: JobKind) -> Vec<PathBuf> {
    let run = |dir: PathBuf| {
        vec![
            dir.join("summary.json"),
            dir.join("metrics.jsonl"),
            dir.join("config.toml"),
        ]
    };
    match kind {
        JobKind::Stage1 { seed } => {
            let mut files = run(seed_dir(out, seed).join("stage1"));
            files.push(seed_dir(out, seed).join("coach_eval.json"));
            files
        }
        JobKind::Arm { seed, arm } => {
            let dir = arm_dir(out, seed, arm);
            let mut files = run(dir.clone());
            files.push(dir.join("evaluations.jsonl"));
            files
        }
        JobKind::Report => vec![out.join("report").join("summary.json")],
    }
}

/// Whether `path` parses as what its name says: JSON, JSON lines or TOML.
fn parses(path: &Path) -> std::result::Result<(), String> {
    let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
    match path.extension().and_then(|e| e.to_str()) {
        Some("json") => serde_json::from_str::<serde_json::Value>(&text)
            .map(|_| ())
            .map_err(|e| e.to_string()),
        Some("jsonl") => text.lines().enumerate().try_for_each(|(i, line)| {
            serde_json::from_str::<serde_json::Value>(line)
                .map(|_| ())
                .map_err(|e| format!("line {}: {e}", i + 1))
        }),
        Some("toml") => toml::from_str::<toml::Table>(&text)
            .map(|_| ())
            .map_err(|e| e.to_string()),
        _ => Ok(()),
    }
}

fn spawn(out: &Path, id: &str, procs: &Processes) -> Result<Child> {
    let log = log_path(out, id);
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log)
        .map_err(|e| Error::io(&log, e))?;
    let err = file.try_clone().map_err(|e| Error::io(&log, e))?;
    let mut command = Command::new(&procs.program);
    die_with_parent(&mut command);
    command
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
    let _writer = lock_dir(out)?;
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
