//! The `coachnet` command line.

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

use coachnet::bench;
use coachnet::checkpoint;
use coachnet::config::{Config, DEFAULT_PRESET, PRESETS};
use coachnet::env;
use coachnet::eval::evaluate_checkpoint;
use coachnet::physics::{PhysicsSettings, WorldLayout};
use coachnet::train::{TrainOptions, fresh_run_dir, train};

/// CoachNet adversarial sampling for RL: train, evaluate and inspect agents.
///
/// With no subcommand, trains on the built-in default config into a new directory under runs/.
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
}

#[derive(Args)]
struct BenchArgs {
    /// Environment name.
    #[arg(long)]
    env: String,
    /// Instances stepped in lock-step.
    #[arg(long, default_value_t = 8)]
    n_envs: usize,
    /// Environment steps to time (after a warm-up of 200 control steps).
    #[arg(long, default_value_t = 100_000)]
    steps: u64,
    /// `separate` (one world per instance) or `shared`.
    #[arg(long, default_value = "separate")]
    worlds: String,
    /// Threads stepping separate worlds.
    #[arg(long, default_value_t = 2)]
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
}

#[derive(Args)]
struct EvalArgs {
    /// A checkpoint directory, or a run directory (its newest checkpoint).
    #[arg(long)]
    checkpoint: PathBuf,
    /// Number of episodes.
    #[arg(long, default_value_t = 50)]
    episodes: usize,
    /// First scenario seed; episodes use seed-start .. seed-start + episodes.
    #[arg(long, default_value_t = 1_000_000)]
    seed_start: u64,
    /// Instances run in parallel.
    #[arg(long, default_value_t = 10)]
    n_envs: usize,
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

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        None => run_train(TrainArgs {
            config: DEFAULT_PRESET.into(),
            out: None,
            overrides: Vec::new(),
            quiet: false,
        }),
        Some(Command::Train(args)) => run_train(args),
        Some(Command::Eval(args)) => run_eval(args),
        Some(Command::Config(args)) => run_config(args),
        Some(Command::Bench(args)) => run_bench(args),
    }
}

fn run_bench(args: BenchArgs) -> Result<()> {
    let env = env::builtin(&args.env)?;
    let layout = WorldLayout::parse(&args.worlds).with_context(|| {
        format!(
            "--worlds must be `separate` or `shared`, not `{}`",
            args.worlds
        )
    })?;
    anyhow::ensure!(args.n_envs >= 1, "--n-envs must be at least 1");
    let physics = PhysicsSettings {
        layout,
        threads: args.threads.max(1),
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

fn run_train(args: TrainArgs) -> Result<()> {
    let config = Config::resolve(&args.config, &args.overrides)
        .with_context(|| format!("resolving config `{}`", args.config))?;
    let env = env::builtin(&config.env.name)?;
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
    let summary = train(
        &config,
        &env,
        &out,
        &TrainOptions {
            progress: !args.quiet,
        },
    )
    .with_context(|| format!("training into {}", out.display()))?;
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

fn run_eval(args: EvalArgs) -> Result<()> {
    let checkpoint = checkpoint::load(&args.checkpoint)?;
    let env = env::builtin(&checkpoint.manifest.env.name)?;
    let physics = checkpoint.config.physics_settings();
    let report = evaluate_checkpoint(
        &env,
        &checkpoint,
        args.episodes,
        args.seed_start,
        args.n_envs,
        physics,
    )?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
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
