//! One function per subcommand: each resolves its inputs, refusing bad ones before any work,
//! runs the job through the drivers and prints its result.

use anyhow::{Context, Result};

use crate::agent::state::AgentMode;
use crate::bench;
use crate::checkpoint;
use crate::cli::args::{
    BenchArgs, CoachEvalArgs, ConfigArgs, EvalArgs, ExperimentArgs, PredictabilityArgs, ReplayArgs,
    TrainArgs, parse_seeds,
};
use crate::coach::metrics::{CoachEvalReport, to_markdown};
use crate::coach_eval::coach_eval;
use crate::config::{Config, PRESETS, WorldLayout};
use crate::env::PhysicsSettings;
use crate::eval::{EvalReport, evaluate};
use crate::experiment;
use crate::predictability::measure_predictability;
use crate::registry::EnvRegistry;
use crate::replay;
use crate::run_dir::fresh_run_dir;
use crate::seed::MAX_EVAL_SEED;
use crate::telemetry::layout::send_layout;
use crate::telemetry::log::Telemetry;
use crate::telemetry::stream::{self, RerunMode, TelemetrySink};
use crate::train::{self, RunSetup, TrainOptions};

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
    let checkpoint = checkpoint::load(&args.checkpoint)?;
    let env = registry.get(&checkpoint.manifest.env.name)?;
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
    let config = Config::resolve(&args.config, &args.overrides)
        .with_context(|| format!("resolving config `{}`", args.config))?;
    let seeds = parse_seeds(&args.seeds)?;
    let env = registry.get(&config.env.name)?;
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
    eprintln!(
        "experiment on {} with seeds {:?} into {}",
        config.env.name,
        seeds,
        out.display()
    );
    let options = TrainOptions {
        progress: !args.quiet,
    };
    let rec = open_rerun(&args.rerun, &experiment::telemetry_roots(&seeds))?;
    experiment::run_experiment(&config, &env, &seeds, &out, &options, rec.as_ref())
        .with_context(|| format!("experiment into {}", out.display()))?;
    flush(&rec);
    let report = out.join("report");
    eprintln!("report: {}", report.join("report.md").display());
    println!("{}", std::fs::read_to_string(report.join("summary.json"))?);
    Ok(())
}

pub(crate) fn run_coach_eval(registry: &EnvRegistry, args: CoachEvalArgs) -> Result<()> {
    let seeds = parse_seeds(&args.seeds)?;
    // Opened before the work, so that a path that cannot be written fails at once; removed
    // again if the work fails.
    let markdown_file = args
        .markdown
        .as_ref()
        .map(|path| {
            std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))
        })
        .transpose()?;
    let report = held_out_quality(registry, &args, &seeds);
    if let (Err(_), Some(path)) = (&report, &args.markdown) {
        let _ = std::fs::remove_file(path);
    }
    let report = report?;
    let markdown = to_markdown(&report);
    eprintln!("{markdown}");
    println!("{}", serde_json::to_string_pretty(&report)?);
    if let (Some(mut file), Some(path)) = (markdown_file, &args.markdown) {
        use std::io::Write;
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
    let checkpoint = checkpoint::load(&args.checkpoint)?;
    let coach = match &args.coach {
        Some(path) => checkpoint::load(path)?,
        None => checkpoint::load(&args.checkpoint)?,
    };
    anyhow::ensure!(
        coach.has_coach(),
        "checkpoint {} holds no CoachNet; use a stage-1 or ADV checkpoint of `coachnet experiment`",
        coach.dir.display()
    );
    let env = registry.get(&checkpoint.manifest.env.name)?;
    Ok(coach_eval(
        &env,
        &checkpoint,
        &coach,
        seeds,
        args.n_envs,
        PhysicsSettings::from_config(&checkpoint.config.physics),
    )?)
}

pub(crate) fn run_predictability(registry: &EnvRegistry, args: PredictabilityArgs) -> Result<()> {
    let seeds = parse_seeds(&args.seeds)?;
    let checkpoint = checkpoint::load(&args.checkpoint)?;
    let env = registry.get(&checkpoint.manifest.env.name)?;
    let report = measure_predictability(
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
    )?;
    eprintln!(
        "{} scenarios x {} episodes: failure rate within H = {} of {:.3}; dispersion {:.2} \
         (about 1 when the scenario does not matter); scenario share of the failure variance \
         {:.3}",
        report.scenarios.len(),
        args.repeats,
        report.horizon,
        report.failure_rate,
        report.dispersion,
        report.scenario_share
    );
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}

pub(crate) fn run_bench(registry: &EnvRegistry, args: BenchArgs) -> Result<()> {
    let env = registry.get(&args.env)?;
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

pub(crate) fn run_train(registry: &EnvRegistry, args: TrainArgs) -> Result<()> {
    let config = Config::resolve(&args.config, &args.overrides)
        .with_context(|| format!("resolving config `{}`", args.config))?;
    let env = registry.get(&config.env.name)?;
    let out = match args.out {
        Some(out) => out,
        None => {
            let stem = std::path::Path::new(&args.config)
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
        config: &config,
        env: &env,
        run_dir: &out,
        options: TrainOptions {
            progress: !args.quiet,
        },
        resume: None,
        coach: None,
        evaluate_checkpoints: None,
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
    let checkpoint = checkpoint::load(&args.checkpoint)?;
    let env = registry.get(&checkpoint.manifest.env.name)?;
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

pub(crate) fn run_config(args: ConfigArgs) -> Result<()> {
    if args.list {
        for (name, _) in PRESETS {
            println!("{name}");
        }
        return Ok(());
    }
    let config = Config::resolve(&args.config, &args.overrides)?;
    print!("{}", config.to_toml());
    Ok(())
}
