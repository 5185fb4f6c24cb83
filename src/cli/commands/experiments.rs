//! The experiment's subcommands: `experiment` (and the main job), `job`, `report`, `slurm`
//! and `curves`.

use anyhow::{Context, Result, bail};

use super::shared::{flush, open_rerun, resolve_config};
use crate::cli::args::{CurvesArgs, ExperimentArgs, JobArgs, ReportArgs, SlurmArgs, parse_seeds};
use crate::error::Error;
use crate::experiment::slurm::write_slurm_scripts;
use crate::experiment::{self, JobContext, JobOutcome, Processes};
use crate::interrupt;
use crate::registry::EnvRegistry;
use crate::report::curves::{CurveRun, write_curves};
use crate::report::{first_difference, report_figures};
use crate::run_dir::fresh_run_dir;
use crate::run_dir::lock_dir;
use crate::train::{TrainOptions, check_strata};

pub(crate) fn run_experiment(registry: &EnvRegistry, args: ExperimentArgs) -> Result<()> {
    let (config, env) = resolve_config(registry, &args.config, &args.overrides)?;
    let seeds = parse_seeds(&args.seeds)?;
    if let Some(arm) = config
        .experiment
        .arms
        .iter()
        .find(|a| a.hard_share(0.5).is_some())
    {
        // Refused now, not after every seed's stage 1.
        check_strata(&env, &config)
            .with_context(|| format!("experiment.arms holds \"{}\"", arm.name()))?;
    }
    let out = match args.out {
        Some(out) => out,
        None => {
            let stem = std::path::Path::new(&args.config)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "experiment".into());
            fresh_run_dir(std::path::Path::new("runs"), &format!("experiment-{stem}"))
        }
    };
    if args.jobs > 1 && args.rerun != "off" {
        bail!(
            "--rerun records one process; with --jobs {} every job runs in its own. Drop --jobs \
             to record the experiment, or --rerun to run it in parallel",
            args.jobs
        );
    }
    // Held until the experiment returns: a second `experiment` on this directory is refused.
    // Its jobs lock themselves, so a `coachnet job` of another job may run beside it.
    let _writer = if args.plan {
        None
    } else {
        Some(lock_dir(&out).with_context(|| format!("experiment into {}", out.display()))?)
    };
    let (plan, opening) = experiment::open_experiment(&out, &config, &seeds)
        .with_context(|| format!("experiment into {}", out.display()))?;
    if let experiment::Opening::Widened { new_jobs } = opening {
        eprintln!(
            "widened the experiment in {} to seeds {:?} and arms {:?}: {new_jobs} new jobs; its \
             finished jobs are kept, and its report is made again",
            out.display(),
            plan.seeds,
            plan.arms.iter().map(|a| a.name()).collect::<Vec<_>>()
        );
    }
    if let Some(from) = &args.stage1_from {
        let adopted = experiment::adopt_stage1(from, &out, &config, &plan, &env)
            .with_context(|| format!("experiment into {}", out.display()))?;
        eprintln!(
            "took the finished stage 1 of seeds {adopted:?} from {}",
            from.display()
        );
    }
    if args.plan {
        eprintln!(
            "plan of {} jobs written to {}; run one with `coachnet job {} <id>`, all with the same \
             `coachnet experiment` command (without --plan), or on Slurm with `coachnet slurm {}`",
            plan.jobs.len(),
            out.join("plan.json").display(),
            out.display(),
            out.display()
        );
        return Ok(());
    }
    eprintln!(
        "experiment on {} with seeds {:?} and arms {:?} into {}",
        config.env.name,
        seeds,
        plan.arms.iter().map(|a| a.name()).collect::<Vec<_>>(),
        out.display()
    );
    interrupt::install_handler();
    if args.jobs > 1 {
        let program = std::env::current_exe().context("finding this program to run the jobs")?;
        let procs = Processes::split_cores(program, args.jobs);
        eprintln!(
            "{} jobs at a time, {} physics thread(s) each; logs in {}",
            procs.jobs,
            procs.physics_threads,
            out.join("jobs").display()
        );
        experiment::run_in_processes(&out, &plan, &procs)
            .with_context(|| format!("experiment into {}", out.display()))?;
    } else {
        let options = TrainOptions {
            progress: !args.quiet,
        };
        let rec = open_rerun(
            &args.rerun,
            &experiment::telemetry_roots(&seeds, &plan.arms),
        )?;
        let ctx = JobContext {
            out: &out,
            config: &config,
            env: &env,
            options,
            telemetry: rec.as_ref(),
        };
        experiment::run_in_process(&ctx, &plan)
            .with_context(|| format!("experiment into {}", out.display()))?;
        flush(&rec);
    }
    print_report(&out.join("report"), args.json)
}

/// Prints the report's headline on standard output, or with `json` its `summary.json`.
fn print_report(report: &std::path::Path, json: bool) -> Result<()> {
    let path = report.join("summary.json");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    if json {
        println!("{text}");
    } else {
        let summary: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
        print!("{}", crate::report::headline::headline(&summary, report));
    }
    Ok(())
}

pub(crate) fn run_job(registry: &EnvRegistry, args: JobArgs) -> Result<()> {
    let (mut config, plan) = experiment::load_experiment(&args.dir)?;
    if let Some(threads) = args.physics_threads {
        config.physics.threads = threads;
    }
    let env = registry.for_config(&config)?;
    interrupt::install_handler();
    let ctx = JobContext {
        out: &args.dir,
        config: &config,
        env: &env,
        options: TrainOptions {
            progress: !args.quiet,
        },
        telemetry: None,
    };
    match experiment::run_job(&ctx, &plan, &args.id) {
        Ok(JobOutcome::AlreadyDone) => eprintln!("job {}: finished before; nothing to do", args.id),
        Ok(JobOutcome::Ran(seconds)) => eprintln!("job {}: done in {seconds:.1} s", args.id),
        Err(Error::Interrupted(at)) => bail!(
            "interrupted {at}; run `coachnet job {} {}` again to go on from there",
            args.dir.display(),
            args.id
        ),
        Err(e) => return Err(e).with_context(|| format!("job {}", args.id)),
    }
    Ok(())
}

pub(crate) fn run_curves(args: CurvesArgs) -> Result<()> {
    let runs = args
        .runs
        .iter()
        .map(|dir| CurveRun::load(dir))
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let report = write_curves(&runs, &args.references, &args.out)?;
    for env in &report.envs {
        eprintln!(
            "{}: seeds {:?}, {} checkpoints, mean return {:.1} at {} env steps",
            env.env,
            env.seeds,
            env.steps.len(),
            env.mean.last().copied().unwrap_or(f64::NAN),
            env.steps.last().copied().unwrap_or(0)
        );
    }
    eprintln!("curves: {}", args.out.join("curves.md").display());
    Ok(())
}

pub(crate) fn run_report(registry: &EnvRegistry, args: ReportArgs) -> Result<()> {
    let (config, plan) = experiment::load_experiment(&args.dir)?;
    let env = registry.for_config(&config)?;
    let missing = experiment::report_finished(&args.dir, &config, &plan, env.distribution())?;
    let report = args.dir.join("report");
    if missing.is_empty() {
        eprintln!("every job has finished");
    } else {
        eprintln!(
            "{} of {} jobs have not finished, so the report leaves them out: {}",
            missing.len(),
            plan.jobs.len() - 1,
            missing.join(", ")
        );
    }
    let summary = std::fs::read_to_string(report.join("summary.json"))?;
    if let Some(other) = &args.same_as {
        let path = other.join("report/summary.json");
        let theirs = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        let figures = |text: &str| -> Result<serde_json::Value> {
            Ok(report_figures(&serde_json::from_str(text)?))
        };
        if let Some(at) = first_difference(&figures(&summary)?, &figures(&theirs)?) {
            bail!(
                "the reports of {} and {} differ at `{at}`",
                args.dir.display(),
                other.display()
            );
        }
        eprintln!("the figures equal those of {}", other.display());
    }
    print_report(&report, args.json)
}

pub(crate) fn run_slurm(args: SlurmArgs) -> Result<()> {
    let (config, plan) = experiment::load_experiment(&args.dir)?;
    let mut resources = config.slurm.clone();
    if let Some(cpus) = args.cpus_per_task {
        resources.cpus_per_task = cpus;
    }
    if let Some(mem) = args.mem {
        resources.mem = mem;
    }
    if let Some(time) = args.time {
        resources.time = time;
    }
    if let Some(partition) = args.partition {
        resources.partition = partition;
    }
    let program = match args.program {
        Some(p) => p,
        None => std::env::current_exe().context("finding this program for the jobs to run")?,
    };
    let submit = write_slurm_scripts(&args.dir, &plan, &resources, &program)?;
    eprintln!(
        "submit the {} jobs with `bash {}`; it prints the report job's id",
        plan.jobs.len(),
        submit.display()
    );
    println!("{}", submit.display());
    Ok(())
}
