//! The `coachnet` command line, for the built-in environments or for a binary of your own.
//!
//! A binary of your own registers its environments beside (or instead of) the built-in ones
//! and gets every subcommand for them:
//!
//! ```no_run
//! use coachnet::prelude::*;
//!
//! fn main() -> anyhow::Result<()> {
//!     // `.with(EnvFactory::environment(MyEnv))` for each environment of yours.
//!     coachnet::cli::main(EnvRegistry::builtin())
//! }
//! ```
//!
//! This is the binary side of the crate, so its errors are `anyhow`'s, with context.

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

use crate::agent::state::AgentMode;
use crate::bench;
use crate::checkpoint;
use crate::coach::metrics::{CoachEvalReport, to_markdown};
use crate::coach_eval::coach_eval;
use crate::config::{Config, DEFAULT_EXPERIMENT, DEFAULT_PRESET, PRESETS, WorldLayout};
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

/// CoachNet adversarial sampling for RL: train, evaluate and inspect agents.
///
/// With no subcommand, runs the VMC-versus-ADV experiment on the built-in default config
/// (`experiment` preset, seeds 1, 2, 3) into a new directory under runs/.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Train an agent and evaluate it on held-out seeds.
    Train(TrainArgs),
    /// Evaluate a checkpoint; prints the `eval` object as JSON.
    Eval(EvalArgs),
    /// Print a resolved config (every default written out).
    Config(ConfigArgs),
    /// Throughput of the whole pipeline with random actions.
    Bench(BenchArgs),
    /// The VMC-versus-ADV experiment, end to end, with its report.
    Experiment(ExperimentArgs),
    /// CoachNet's predictor quality (Table 1) for a checkpoint that holds CoachNet.
    CoachEval(CoachEvalArgs),
    /// Re-run evaluation episodes from their seeds and log them to Rerun.
    Replay(ReplayArgs),
    /// How much of an agent's failure within H its scenario decides: the bound on what any
    /// predictor of the prefix, CoachNet included, can rank. Prints JSON.
    Predictability(PredictabilityArgs),
}

#[derive(Args)]
struct ExperimentArgs {
    /// A preset name or a TOML file.
    #[arg(long, default_value = DEFAULT_EXPERIMENT)]
    config: String,
    /// Training seeds, e.g. `1,2,3` or `1..4`.
    #[arg(long, default_value = "1,2,3")]
    seeds: String,
    /// Output directory; must not exist or be empty. Default: runs/experiment-<preset>[-k].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Override a config key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Do not draw progress bars.
    #[arg(long)]
    quiet: bool,
    /// Rerun telemetry: off, save=<path.rrd>, connect[=<addr>] or spawn.
    #[arg(long, default_value = "off")]
    rerun: String,
}

#[derive(Args)]
struct CoachEvalArgs {
    /// A checkpoint directory, or a run directory (its newest checkpoint).
    #[arg(long)]
    checkpoint: PathBuf,
    /// Scenario seeds, e.g. `2000000..2000100` or `5,6,7`.
    #[arg(long, default_value = "2000000..2000100")]
    seeds: String,
    /// Instances run in parallel.
    #[arg(long, default_value_t = 10, value_parser = at_least_one)]
    n_envs: usize,
    /// Also write the Markdown tables to this file (they always go to stderr).
    #[arg(long)]
    markdown: Option<PathBuf>,
    /// Take CoachNet from this checkpoint instead (to score an earlier agent version).
    #[arg(long)]
    coach: Option<PathBuf>,
}

#[derive(Args)]
struct PredictabilityArgs {
    /// A checkpoint directory, or a run directory (its newest checkpoint).
    #[arg(long)]
    checkpoint: PathBuf,
    /// Scenario seeds, e.g. `5000000..5000030`.
    #[arg(long, default_value = "5000000..5000030")]
    seeds: String,
    /// Episodes per scenario seed (each with its own action noise).
    #[arg(long, default_value_t = 8, value_parser = at_least_two)]
    repeats: usize,
    /// Instances run in parallel.
    #[arg(long, default_value_t = 10, value_parser = at_least_one)]
    n_envs: usize,
    /// Act with the mean action (as at test time) instead of sampling: every repeat is then the
    /// same episode.
    #[arg(long)]
    mean_actions: bool,
}

#[derive(Args)]
struct BenchArgs {
    /// Environment name.
    #[arg(long)]
    env: String,
    /// Instances stepped in lock-step.
    #[arg(long, default_value_t = 8, value_parser = at_least_one)]
    n_envs: usize,
    /// Environment steps to time (after a warm-up of 200 control steps).
    #[arg(long, default_value_t = 100_000, value_parser = at_least_one_step)]
    steps: u64,
    /// `separate` (one world per instance) or `shared`.
    #[arg(long, default_value = "separate")]
    worlds: String,
    /// Threads stepping separate worlds.
    #[arg(long, default_value_t = 2, value_parser = at_least_one)]
    threads: usize,
    /// Also record rapier's timers (slower; for profiling, not for headline figures).
    #[arg(long)]
    profile: bool,
    /// Seed of scenarios and random actions.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct TrainArgs {
    /// A preset name (see `coachnet config --list`) or a TOML file.
    #[arg(long, default_value = DEFAULT_PRESET)]
    config: String,
    /// Run directory; must not exist or be empty. Default: runs/<preset>-seed<seed>[-k].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Override a config key, e.g. --set ppo.learning_rate=1e-4 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Do not draw the progress bar.
    #[arg(long)]
    quiet: bool,
    /// Rerun telemetry: off, save=<path.rrd>, connect[=<addr>] or spawn.
    #[arg(long, default_value = "off")]
    rerun: String,
}

#[derive(Args)]
struct EvalArgs {
    /// A checkpoint directory, or a run directory (its newest checkpoint).
    #[arg(long)]
    checkpoint: PathBuf,
    /// Number of episodes.
    #[arg(long, default_value_t = 50, value_parser = at_least_one)]
    episodes: usize,
    /// First scenario seed; episodes use seed-start .. seed-start + episodes.
    #[arg(long, default_value_t = 1_000_000)]
    seed_start: u64,
    /// Instances run in parallel.
    #[arg(long, default_value_t = 10, value_parser = at_least_one)]
    n_envs: usize,
    /// Rerun telemetry: off, save=<path.rrd>, connect[=<addr>] or spawn.
    #[arg(long, default_value = "off")]
    rerun: String,
}

#[derive(Args)]
struct ReplayArgs {
    /// A checkpoint directory, or a run directory (its newest checkpoint).
    #[arg(long)]
    checkpoint: PathBuf,
    /// Scenario seeds, e.g. `1000000..1000050` or `5,6,7`.
    #[arg(long, default_value = "1000000..1000010")]
    seeds: String,
    /// Replay only the K scenarios among the seeds that CoachNet ranks most likely to fail.
    #[arg(long)]
    hardest: Option<usize>,
    /// Instances run in parallel.
    #[arg(long, default_value_t = 10, value_parser = at_least_one)]
    n_envs: usize,
    /// Rerun telemetry: off, save=<path.rrd>, connect[=<addr>] or spawn.
    #[arg(long, default_value = "spawn")]
    rerun: String,
}

#[derive(Args)]
struct ConfigArgs {
    /// A preset name or a TOML file.
    #[arg(long, default_value = DEFAULT_PRESET)]
    config: String,
    /// Override a config key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// List the presets instead.
    #[arg(long)]
    list: bool,
}

/// Parses the process's arguments and runs the subcommand on `registry`'s environments.
pub fn main(registry: EnvRegistry) -> Result<()> {
    run(Cli::parse(), &registry)
}

/// Runs the command line `args` (the program name first) on `registry`'s environments.
pub fn run_args<I, T>(args: I, registry: &EnvRegistry) -> Result<()>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    run(Cli::try_parse_from(args)?, registry)
}

fn run(cli: Cli, registry: &EnvRegistry) -> Result<()> {
    match cli.command {
        None => run_experiment(
            registry,
            ExperimentArgs {
                config: DEFAULT_EXPERIMENT.into(),
                seeds: "1,2,3".into(),
                out: None,
                overrides: Vec::new(),
                quiet: false,
                rerun: "off".into(),
            },
        ),
        Some(Command::Train(args)) => run_train(registry, args),
        Some(Command::Eval(args)) => run_eval(registry, args),
        Some(Command::Config(args)) => run_config(args),
        Some(Command::Bench(args)) => run_bench(registry, args),
        Some(Command::Experiment(args)) => run_experiment(registry, args),
        Some(Command::CoachEval(args)) => run_coach_eval(registry, args),
        Some(Command::Replay(args)) => run_replay(registry, args),
        Some(Command::Predictability(args)) => run_predictability(registry, args),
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

fn run_replay(registry: &EnvRegistry, args: ReplayArgs) -> Result<()> {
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

/// A count that must be at least 1 (episodes, instances, steps, threads).
fn at_least_one(text: &str) -> std::result::Result<usize, String> {
    match text.parse::<usize>() {
        Ok(0) => Err("must be at least 1".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(e.to_string()),
    }
}

/// Repeats per scenario: a scenario's failure rate needs two episodes at least.
fn at_least_two(text: &str) -> std::result::Result<usize, String> {
    match text.parse::<usize>() {
        Ok(n) if n < 2 => Err("must be at least 2".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(e.to_string()),
    }
}

/// A step count that must be at least 1.
fn at_least_one_step(text: &str) -> std::result::Result<u64, String> {
    at_least_one(text).map(|n| n as u64)
}

/// Parses `1,2,3`, `1..4` (end exclusive) or a mix: `1..3,7`. Each seed may appear once: a seed
/// is one run or one scenario, so a repeat would count it twice.
fn parse_seeds(text: &str) -> Result<Vec<u64>> {
    let mut seeds = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        if let Some((a, b)) = part.split_once("..") {
            let (a, b): (u64, u64) = (
                a.trim()
                    .parse()
                    .with_context(|| format!("bad seed range `{part}`"))?,
                b.trim()
                    .parse()
                    .with_context(|| format!("bad seed range `{part}`"))?,
            );
            anyhow::ensure!(a < b, "empty seed range `{part}` (the end is exclusive)");
            seeds.extend(a..b);
        } else {
            seeds.push(part.parse().with_context(|| format!("bad seed `{part}`"))?);
        }
    }
    anyhow::ensure!(!seeds.is_empty(), "no seeds in `{text}`");
    let mut seen = std::collections::HashSet::new();
    if let Some(repeated) = seeds.iter().find(|&&seed| !seen.insert(seed)) {
        anyhow::bail!(
            "seed {repeated} appears more than once in `{text}`: list each seed once (a seed is \
             one run, or one scenario; `predictability --repeats` runs a scenario several times)"
        );
    }
    Ok(seeds)
}

fn run_experiment(registry: &EnvRegistry, args: ExperimentArgs) -> Result<()> {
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

fn run_coach_eval(registry: &EnvRegistry, args: CoachEvalArgs) -> Result<()> {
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

fn run_predictability(registry: &EnvRegistry, args: PredictabilityArgs) -> Result<()> {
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

fn run_bench(registry: &EnvRegistry, args: BenchArgs) -> Result<()> {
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

fn run_train(registry: &EnvRegistry, args: TrainArgs) -> Result<()> {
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

fn run_eval(registry: &EnvRegistry, args: EvalArgs) -> Result<()> {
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

fn run_config(args: ConfigArgs) -> Result<()> {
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
