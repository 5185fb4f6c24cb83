//! The `coachnet` command line.

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

use coachnet::checkpoint;
use coachnet::config::{Config, DEFAULT_PRESET, PRESETS};
use coachnet::env;
use coachnet::eval::evaluate_checkpoint;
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
    }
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
    let report = evaluate_checkpoint(
        &env,
        &checkpoint,
        args.episodes,
        args.seed_start,
        args.n_envs,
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
