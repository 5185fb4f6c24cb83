//! One function per subcommand: each resolves its inputs, refusing bad ones before any work,
//! runs the job through the drivers and prints its result.

use anyhow::{Context, Result, bail};
use std::io::Write;

use crate::agent::state::AgentMode;
use crate::bench;
use crate::checkpoint;
use crate::cli::args::{
    BenchArgs, CheckpointSource, CoachEvalArgs, CoachTrainArgs, ConfigArgs, ConfigSource,
    CurvesArgs, EvalArgs, ExperimentArgs, ExportArgs, ImportArgs, JobArgs, PredictabilityArgs,
    ReplayArgs, ReportArgs, ScenariosArgs, SlurmArgs, TrainArgs, parse_seeds,
};
use crate::coach::metrics::CoachEvalReport;
use crate::coach_eval::{coach_eval, coach_for, to_markdown};
use crate::coach_retrain::retrain_coach;
use crate::config::{Config, PRESETS, WorldLayout};
use crate::env::PhysicsSettings;
use crate::envs::factory::EnvFactory;
use crate::error::Error;
use crate::eval::{EvalReport, evaluate};
use crate::experiment::slurm::write_slurm_scripts;
use crate::experiment::{self, JobContext, JobOutcome, Processes};
use crate::interrupt;
use crate::policy_import::{ExternalPolicy, export_policy, import_policy};
use crate::predictability::{measure_predictability, read_prefix_episodes, score_prefix_episodes};
use crate::registry::EnvRegistry;
use crate::replay;
use crate::report::curves::{CurveRun, write_curves};
use crate::report::{first_difference, report_figures};
use crate::run_dir::fresh_run_dir;
use crate::seed::MAX_EVAL_SEED;
use crate::telemetry::layout::send_layout;
use crate::telemetry::log::Telemetry;
use crate::telemetry::stream::{self, RerunMode, TelemetrySink};
use crate::train::{self, RunSetup, TrainOptions};

/// Resolves a preset or TOML file with its overrides, and the environment it names among
/// `registry`'s: what every subcommand that starts from a config does first.
fn resolve_config(
    registry: &EnvRegistry,
    source: &str,
    overrides: &[String],
) -> Result<(Config, EnvFactory)> {
    let config = Config::resolve(source, overrides)
        .with_context(|| format!("resolving config `{source}`"))?;
    let env = registry.for_config(&config)?;
    Ok((config, env))
}

impl ConfigSource {
    /// The config and its environment ([`resolve_config`]).
    fn resolve(&self, registry: &EnvRegistry) -> Result<(Config, EnvFactory)> {
        resolve_config(registry, &self.config, &self.overrides)
    }
}

impl CheckpointSource {
    /// The checkpoint and the environment its config names among `registry`'s: what every
    /// subcommand that starts from a checkpoint does first.
    fn load(&self, registry: &EnvRegistry) -> Result<(checkpoint::Checkpoint, EnvFactory)> {
        let checkpoint = checkpoint::load(&self.checkpoint)?;
        let env = registry.for_config(&checkpoint.config)?;
        Ok((checkpoint, env))
    }
}

/// Opens the Rerun stream of `--rerun` (errors only for an unwritable `save` path) and sends
/// the viewer layout for the runs under `roots`.
fn open_rerun(mode: &str, roots: &[String]) -> Result<Option<rerun::RecordingStream>> {
    let mode: RerunMode = mode.parse()?;
    let rec = stream::open(&mode, "coachnet")?;
    if let Some(rec) = &rec {
        send_layout(rec, roots);
    }
    Ok(rec)
}

fn flush(rec: &Option<rerun::RecordingStream>) {
    if let Some(rec) = rec
        && let Err(e) = rec.flush_blocking()
    {
        eprintln!("warning: Rerun stream did not flush: {e}");
    }
}

pub(crate) fn run_replay(registry: &EnvRegistry, args: ReplayArgs) -> Result<()> {
    let seeds = parse_seeds(&args.seeds)?;
    let (checkpoint, env) = args.source.load(registry)?;
    let rec = open_rerun(&args.rerun, &[String::new()])?;
    let sink = rec.as_ref().map(|rec| TelemetrySink {
        rec: rec.clone(),
        root: String::new(),
    });
    let episodes = replay::replay(&env, &checkpoint, &seeds, args.hardest, args.n_envs, sink)?;
    flush(&rec);
    println!("{}", serde_json::to_string_pretty(&episodes)?);
    Ok(())
}

pub(crate) fn run_experiment(registry: &EnvRegistry, args: ExperimentArgs) -> Result<()> {
    let (config, env) = resolve_config(registry, &args.config, &args.overrides)?;
    let seeds = parse_seeds(&args.seeds)?;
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

pub(crate) fn run_report(args: ReportArgs) -> Result<()> {
    let (config, plan) = experiment::load_experiment(&args.dir)?;
    let missing = experiment::report_finished(&args.dir, &config, &plan)?;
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

/// Creates an output file before the work that fills it, so that a path that cannot be written
/// fails at once rather than after the work; the caller removes it again if the work fails.
fn create_before_work(path: Option<&std::path::Path>) -> Result<Option<std::fs::File>> {
    path.map(|path| {
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))
    })
    .transpose()
}

pub(crate) fn run_coach_eval(registry: &EnvRegistry, args: CoachEvalArgs) -> Result<()> {
    let seeds = parse_seeds(&args.seeds)?;
    let markdown_file = create_before_work(args.markdown.as_deref())?;
    let report = match &args.episodes {
        Some(path) => stored_episode_quality(&args, path),
        None => held_out_quality(registry, &args, &seeds),
    };
    if let (Err(_), Some(path)) = (&report, &args.markdown) {
        let _ = std::fs::remove_file(path);
    }
    let report = report?;
    let markdown = to_markdown(&report);
    eprintln!("{markdown}");
    println!("{}", serde_json::to_string_pretty(&report)?);
    if let (Some(mut file), Some(path)) = (markdown_file, &args.markdown) {
        file.write_all(markdown.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// `coach-eval`'s Table 1: the checkpoint's agent on `seeds`, scored by its CoachNet (or the
/// one of `--coach`).
fn held_out_quality(
    registry: &EnvRegistry,
    args: &CoachEvalArgs,
    seeds: &[u64],
) -> Result<CoachEvalReport> {
    let (checkpoint, env) = args.source.load(registry)?;
    let coach = load_with_coach(args.coach.as_ref().unwrap_or(&args.source.checkpoint))?;
    Ok(coach_eval(
        &env,
        &checkpoint,
        &coach,
        seeds,
        args.n_envs,
        PhysicsSettings::from_config(&checkpoint.config.physics),
    )?)
}

/// `coach-eval --episodes`: Table 1 of the CoachNet of `--coach` (or the checkpoint's) on the
/// stored episodes of the checkpoint's agent.
fn stored_episode_quality(args: &CoachEvalArgs, path: &std::path::Path) -> Result<CoachEvalReport> {
    let checkpoint = checkpoint::load(&args.source.checkpoint)?;
    let coach_checkpoint = load_with_coach(args.coach.as_ref().unwrap_or(&args.source.checkpoint))?;
    let coach = coach_for(&checkpoint, &coach_checkpoint)?;
    let episodes = read_prefix_episodes(path)?;
    anyhow::ensure!(
        !episodes.is_empty(),
        "{} holds no episodes; write some with `coachnet predictability --episodes`",
        path.display()
    );
    Ok(score_prefix_episodes(&coach, &episodes)?.report(coach.dims.horizon))
}

/// A checkpoint that holds CoachNet, or an error that says where to find one.
fn load_with_coach(path: &std::path::Path) -> Result<checkpoint::Checkpoint> {
    let loaded = checkpoint::load(path)?;
    anyhow::ensure!(
        loaded.has_coach(),
        "checkpoint {} holds no CoachNet; use a stage-1 or ADV checkpoint of `coachnet experiment`",
        loaded.dir.display()
    );
    Ok(loaded)
}

pub(crate) fn run_coach_train(args: CoachTrainArgs) -> Result<()> {
    if let Some(key) = args
        .overrides
        .iter()
        .find(|item| !item.trim_start().starts_with("coach."))
    {
        bail!(
            "--set {key}: coach-train changes CoachNet's settings only (`coach.*` keys); the \
             agent and its episodes stay as the checkpoint has them"
        );
    }
    anyhow::ensure!(
        !args.out.exists(),
        "{} already exists; coach-train writes a new checkpoint directory",
        args.out.display()
    );
    let source = load_with_coach(&args.checkpoint)?;
    let config = Config::from_layers(&source.config.to_toml(), &args.overrides)?;
    let seed = args.seed.unwrap_or(source.config.seed);
    let coach = retrain_coach(&source, &config.coach, seed)?;
    checkpoint::save_with_coach(&source, &args.out, &coach, &config)?;
    eprintln!(
        "wrote {}: CoachNet trained on {} stored episodes ({} failed within H), {} minibatch \
         steps per predictor, seed {seed}; score it with `coachnet coach-eval --checkpoint \
         <agent version> --coach {}`",
        args.out.display(),
        coach.dataset.len(),
        coach.dataset.failures(),
        config.coach.train_steps,
        args.out.display()
    );
    Ok(())
}

pub(crate) fn run_predictability(registry: &EnvRegistry, args: PredictabilityArgs) -> Result<()> {
    let seeds = parse_seeds(&args.seeds)?;
    let (checkpoint, env) = args.source.load(registry)?;
    let coach = args.coach.as_deref().map(load_with_coach).transpose()?;
    let episodes_file = create_before_work(args.episodes.as_deref())?;
    let measured = measure_predictability(
        &env,
        &checkpoint,
        &seeds,
        args.repeats,
        args.n_envs,
        PhysicsSettings::from_config(&checkpoint.config.physics),
        if args.mean_actions {
            AgentMode::Evaluate
        } else {
            AgentMode::Explore
        },
        coach.as_ref(),
    );
    if let (Err(_), Some(path)) = (&measured, &args.episodes) {
        let _ = std::fs::remove_file(path);
    }
    let (report, episodes) = measured?;
    if let (Some(file), Some(path)) = (episodes_file, &args.episodes) {
        let mut out = std::io::BufWriter::new(file);
        for episode in &episodes {
            serde_json::to_writer(&mut out, episode)?;
            out.write_all(b"\n")
                .with_context(|| format!("writing {}", path.display()))?;
        }
        out.flush()
            .with_context(|| format!("writing {}", path.display()))?;
    }
    let auc = |x: Option<f64>| x.map_or("–".to_string(), |v| format!("{v:.3}"));
    if let Some(table) = &report.coach {
        eprintln!(
            "CoachNet on the same {} episodes: WSP AUC {}, MLP AUC {}",
            table.episodes,
            auc(table.wsp.auc),
            auc(table.mlp.auc)
        );
    }
    eprintln!(
        "{} scenarios x {} episodes: failure rate within H = {} of {:.3}; dispersion {:.2} \
         (about 1 when the scenario does not matter); scenario share of the failure variance \
         {:.3}; AUC of knowing the scenario {} (beta-binomial ceiling), {} (in sample); AUC \
         of a logistic regression on the prefix, fitted to these episodes {} (cross-validated \
         by scenario)",
        report.scenarios.len(),
        args.repeats,
        report.horizon,
        report.failure_rate,
        report.dispersion,
        report.scenario_share,
        auc(report.scenario_auc_ceiling),
        auc(report.scenario_auc_in_sample),
        auc(report.prefix_baseline_auc)
    );
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}

pub(crate) fn run_bench(registry: &EnvRegistry, args: BenchArgs) -> Result<()> {
    let Some(name) = &args.env else {
        return run_train_bench(registry, &args);
    };
    if !args.overrides.is_empty() {
        bail!(
            "--set changes a config, and `bench --env` runs none: use `bench --config <preset> \
             --set ...` to time a training run"
        );
    }
    let env = registry.get(name)?;
    let layout = WorldLayout::parse(&args.worlds).with_context(|| {
        format!(
            "--worlds must be `separate` or `shared`, not `{}`",
            args.worlds
        )
    })?;
    let physics = PhysicsSettings {
        layout,
        threads: args.threads,
        counters: args.profile,
    };
    let report = bench::run(&env, args.n_envs, args.steps, physics, args.seed)?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
        return Ok(());
    }
    println!(
        "{} x{} ({} worlds, {} threads): {:.0} env steps/s, {:.1} simulated s per wall s ({} steps, {} episodes, {:.2} s)",
        report.env,
        report.n_envs,
        report.worlds,
        report.threads,
        report.env_steps_per_second,
        report.sim_seconds_per_second,
        report.env_steps,
        report.episodes,
        report.wall_seconds
    );
    let shares: Vec<String> = report
        .stage_share
        .iter()
        .map(|(name, share)| format!("{name} {:.1}%", 100.0 * share))
        .collect();
    println!("  stages: {}", shares.join(", "));
    if args.profile {
        let r = report.rapier_seconds_per_env_step;
        println!(
            "  rapier per env step: {:.1} us (collision detection {:.1}, solver {:.1}, islands {:.1}, update {:.1})",
            r.step * 1e6,
            r.collision_detection * 1e6,
            r.solver * 1e6,
            r.islands * 1e6,
            r.update * 1e6
        );
    }
    Ok(())
}

/// `coachnet bench --config`: one timed training run.
fn run_train_bench(registry: &EnvRegistry, args: &BenchArgs) -> Result<()> {
    let preset = args
        .config
        .as_deref()
        .expect("clap requires --env or --config");
    let mut overrides = vec![format!("seed={}", args.seed)];
    overrides.extend(args.overrides.iter().cloned());
    let (config, env) = resolve_config(registry, preset, &overrides)?;
    let report = bench::train(&config, &env, args.steps)?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
        return Ok(());
    }
    let b = report.breakdown;
    println!(
        "{} (config {preset}, {} instances, {} physics threads, {} learner threads): {:.0} env steps/s end to end ({} steps, {} updates, {:.1} s)",
        report.env,
        report.n_envs,
        report.physics_threads,
        report.learner_threads,
        report.env_steps_per_second,
        report.env_steps,
        report.updates,
        report.wall_seconds
    );
    println!(
        "  simulation {:.1}%, inference {:.1}%, update {:.1}%, bookkeeping {:.1}%; simulation alone: {:.0} env steps/s",
        100.0 * report.share(b.simulation),
        100.0 * report.share(b.inference),
        100.0 * report.share(b.update),
        100.0 * report.share(b.bookkeeping),
        report.simulation_only_steps_per_second
    );
    let stages: Vec<String> = report
        .stage_seconds
        .named()
        .iter()
        .map(|(name, s)| format!("{name} {:.1}%", 100.0 * report.share(*s)))
        .collect();
    println!("  stages: {}", stages.join(", "));
    Ok(())
}

pub(crate) fn run_train(registry: &EnvRegistry, args: TrainArgs) -> Result<()> {
    let (config, env) = args.source.resolve(registry)?;
    let out = match args.out {
        Some(out) => out,
        None => {
            let stem = std::path::Path::new(&args.source.config)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "run".into());
            fresh_run_dir(
                std::path::Path::new("runs"),
                &format!("{stem}-seed{}", config.seed),
            )
        }
    };
    eprintln!(
        "training {} for {} env steps ({} instances, seed {}) into {}",
        config.env.name,
        config.total_steps,
        config.n_envs,
        config.seed,
        out.display()
    );
    let rec = open_rerun(&args.rerun, &[String::new()])?;
    let summary = train::run(RunSetup {
        acceptance: None,
        config: &config,
        env: &env,
        run_dir: &out,
        options: TrainOptions {
            progress: !args.quiet,
        },
        resume: None,
        coach: None,
        evaluate_checkpoints: args.evaluate_checkpoints.then_some(config.eval.episodes),
        telemetry: rec.as_ref().map(|rec| TelemetrySink {
            rec: rec.clone(),
            root: String::new(),
        }),
    })
    .with_context(|| format!("training into {}", out.display()))?
    .summary;
    flush(&rec);
    eprintln!(
        "done: {} env steps in {:.1} s ({:.0} steps/s); eval over {} episodes: mean return {:.1}, {} failures",
        summary.env_steps_total,
        summary.wall_seconds,
        summary.env_steps_per_second,
        summary.eval.episodes,
        summary.eval.mean_return,
        summary.eval.failures
    );
    println!("{}", serde_json::to_string_pretty(&summary)?);
    Ok(())
}

pub(crate) fn run_eval(registry: &EnvRegistry, args: EvalArgs) -> Result<()> {
    let (checkpoint, env) = args.source.load(registry)?;
    let physics = PhysicsSettings::from_config(&checkpoint.config.physics);
    let rec = open_rerun(&args.rerun, &[String::new()])?;
    let seeds = eval_seeds(args.seed_start, args.episodes)?;
    let telemetry = rec.as_ref().map(|rec| {
        Telemetry::new(
            rec.clone(),
            checkpoint.config.telemetry.clone(),
            checkpoint.config.sampler.prefix_len,
            "",
            0,
        )
    });
    let finished = evaluate(
        &env,
        |spec, n| checkpoint.to_agent(spec, n, AgentMode::Evaluate),
        &seeds,
        args.n_envs,
        physics,
        telemetry,
        args.trace.as_deref(),
    )?;
    flush(&rec);
    let report = EvalReport::from_episodes(&finished);
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}

/// `episodes` evaluation seeds from `start`, all of them evaluation seeds (below the training
/// range, and without wrapping around).
fn eval_seeds(start: u64, episodes: usize) -> Result<Vec<u64>> {
    let end = start
        .checked_add(episodes as u64)
        .filter(|&end| end <= MAX_EVAL_SEED + 1)
        .with_context(|| {
            format!(
                "--seed-start {start} with --episodes {episodes} runs past the largest \
                 evaluation seed {MAX_EVAL_SEED} (seeds above it are training seeds); use a \
                 smaller --seed-start"
            )
        })?;
    Ok((start..end).collect())
}

pub(crate) fn run_import(registry: &EnvRegistry, args: ImportArgs) -> Result<()> {
    let policy = ExternalPolicy::read(&args.policy)?;
    let source = args.config.as_deref().unwrap_or(&policy.env);
    let (config, env) = resolve_config(registry, source, &args.overrides)?;
    import_policy(&policy, &args.policy, &config, &env, &args.out)?;
    eprintln!(
        "wrote {} ({}: {} -> {:?} -> action{}); evaluate it with `coachnet eval --checkpoint {}`",
        args.out.display(),
        policy.env,
        if policy.time_feature {
            "observation + time feature"
        } else {
            "observation"
        },
        policy.hidden(),
        if policy.observation_normalization.is_some() {
            ", normalised input"
        } else {
            ""
        },
        args.out.display()
    );
    Ok(())
}

pub(crate) fn run_export(registry: &EnvRegistry, args: ExportArgs) -> Result<()> {
    let (checkpoint, env) = args.source.load(registry)?;
    let spec = experiment::env_spec(&env)?;
    let policy = export_policy(&checkpoint, &spec)?;
    let json = serde_json::to_string(&policy)?;
    let tmp = args.out.with_extension("json.tmp");
    std::fs::write(&tmp, json).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, &args.out).with_context(|| format!("writing {}", args.out.display()))?;
    eprintln!(
        "wrote {} ({}: {:?} hidden, from {})",
        args.out.display(),
        policy.env,
        policy.hidden(),
        checkpoint.dir.display()
    );
    Ok(())
}

pub(crate) fn run_config(args: ConfigArgs) -> Result<()> {
    if args.list {
        for (name, _) in PRESETS {
            println!("{name}");
        }
        return Ok(());
    }
    let config = Config::resolve(&args.source.config, &args.source.overrides)?;
    print!("{}", config.to_toml());
    Ok(())
}

pub(crate) fn run_scenarios(registry: &EnvRegistry, args: ScenariosArgs) -> Result<()> {
    let (_, env) = args.source.resolve(registry)?;
    let seeds = parse_seeds(&args.seeds)?;
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    for seed in seeds {
        let record = env.describe_scenario(seed).with_context(|| {
            format!(
                "environment `{}` does not describe its scenarios: implement \
                 `Environment::describe_scenario` for it (the built-in envs, cartpole, hopper, \
                 walker2d and halfcheetah, do)",
                env.name()
            )
        })?;
        serde_json::to_writer(&mut out, &record)?;
        writeln!(out)?;
    }
    out.flush()?;
    Ok(())
}
