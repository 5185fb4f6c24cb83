//! The subcommands of one run or checkpoint: `train`, `eval`, `bench`, `replay`, `import`,
//! `export`, `open-loop`, `config` and `scenarios`.

use anyhow::{Context, Result, bail};
use std::io::Write;

use super::shared::{flush, open_rerun, refuse_a_run_file, resolve_config};
use crate::agent::state::AgentMode;
use crate::bench;
use crate::cli::args::{
    BenchArgs, ConfigArgs, EvalArgs, ExportArgs, ImportArgs, OpenLoopArgs, ReplayArgs,
    ScenariosArgs, TrainArgs, check_episode_count, parse_seeds,
};
use crate::config::{Config, PRESETS, WorldLayout};
use crate::env::PhysicsSettings;
use crate::error::Error;
use crate::eval::{EvalReport, evaluate, evaluate_into};
use crate::eval_resume::{EvalResume, evaluation_key, resume_dir};
use crate::experiment::{self};
use crate::interrupt;
use crate::open_loop::{RecordedActions, replay_actions};
use crate::policy_import::{ExternalPolicy, export_policy, import_policy};
use crate::registry::EnvRegistry;
use crate::replay;
use crate::run_dir::fresh_run_dir;
use crate::seed::MAX_EVAL_SEED;
use crate::telemetry::log::Telemetry;
use crate::telemetry::stream::TelemetrySink;
use crate::train::{self, RunSetup, TrainOptions};

pub(crate) fn run_replay(registry: &EnvRegistry, args: ReplayArgs) -> Result<()> {
    let seeds = parse_seeds(&args.seeds)?;
    check_episode_count(seeds.len() as u64, "--seeds")?;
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

pub(crate) fn run_bench(registry: &EnvRegistry, args: BenchArgs) -> Result<()> {
    let Some(name) = &args.env else {
        return run_train_bench(registry, &args);
    };
    if let Some(key) = args
        .overrides
        .iter()
        .find(|o| !o.trim().starts_with("env."))
    {
        bail!(
            "--set {key}: `bench --env` takes only `env.*` keys (the environment's own, such as \
             env.mjcf_soft_constraints); use `bench --config <preset> --set ...` to time a \
             training run"
        );
    }
    let env = if args.robot.is_none() && args.overrides.is_empty() {
        registry.get(name)?
    } else {
        let mut config = Config::from_layers("", &args.overrides)?;
        config.env.name = name.clone();
        config.env.robot = args.robot.clone();
        let described = match &args.robot {
            Some(path) => format!("the robot file {}", path.display()),
            None => format!("environment {name}"),
        };
        registry.resolve(config).with_context(|| described)?.1
    };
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
    interrupt::install_handler();
    let outcome = train::run(RunSetup {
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
    });
    flush(&rec);
    let summary = match outcome {
        Ok(outcome) => outcome.summary,
        Err(Error::Interrupted(at)) => bail!(
            "interrupted {at}; run the same command again (with `--out {}`) to go on from there",
            out.display()
        ),
        Err(e) => return Err(e).with_context(|| format!("training into {}", out.display())),
    };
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
    if let Some(trace) = &args.trace {
        refuse_a_run_file(trace)?;
    }
    let make_agent = |spec: &_, n| checkpoint.to_agent(spec, n, AgentMode::Evaluate);
    // A per-step trace or a Rerun stream holds every episode's steps, which a continuation
    // would not write again: only an evaluation without them keeps a resume point.
    // A resume directory that cannot be written costs the resume point, not the evaluation.
    let point = if args.trace.is_none() && rec.is_none() {
        let config = toml::to_string(&checkpoint.config)?;
        let key = evaluation_key("eval", &checkpoint.dir, &config, &seeds)?;
        match EvalResume::open(&resume_dir(), key) {
            Ok(point) => Some(point),
            Err(Error::Io { path, source }) => {
                eprintln!(
                    "warning: no resume point for this evaluation ({}: {source}); set \
                     COACHNET_RESUME_DIR to a writable directory to keep one",
                    path.display()
                );
                None
            }
            Err(e) => return Err(e.into()),
        }
    } else {
        None
    };
    let finished = if let Some(mut point) = point {
        let remaining = point.remaining(&seeds);
        if remaining.len() < seeds.len() {
            eprintln!(
                "resuming: {} of {} episodes finished before a stop ({})",
                seeds.len() - remaining.len(),
                seeds.len(),
                point.path().display()
            );
        }
        let mut finished = std::mem::take(&mut point.finished);
        let result = evaluate_into(
            &env,
            make_agent,
            &remaining,
            args.n_envs,
            physics,
            None,
            None,
            &mut finished,
        );
        point.finished = finished;
        match result {
            Ok(()) => point.finish()?,
            Err(Error::Interrupted(at)) => {
                point.save()?;
                bail!(
                    "interrupted {at}; the {} finished episodes are saved in {}: run the same \
                     command again to evaluate only the other {}",
                    point.finished.len(),
                    point.path().display(),
                    seeds.len() - point.finished.len()
                );
            }
            Err(e) => return Err(e.into()),
        }
    } else {
        evaluate(
            &env,
            make_agent,
            &seeds,
            args.n_envs,
            physics,
            telemetry,
            args.trace.as_deref(),
        )?
    };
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

pub(crate) fn run_open_loop(registry: &EnvRegistry, args: OpenLoopArgs) -> Result<()> {
    let (config, env) = args.source.resolve(registry)?;
    refuse_a_run_file(&args.trace)?;
    if args.trace == args.actions {
        bail!(
            "--trace {} is the --actions file: write the replay's trace elsewhere",
            args.trace.display()
        );
    }
    let recorded = RecordedActions::read(&args.actions)?;
    let physics = PhysicsSettings::from_config(&config.physics);
    let finished = replay_actions(&env, &recorded, args.n_envs, physics, &args.trace)?;
    let report = EvalReport::from_episodes(&finished);
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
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
    refuse_a_run_file(&args.out)?;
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

pub(crate) fn run_config(registry: &EnvRegistry, args: ConfigArgs) -> Result<()> {
    if args.list {
        for (name, _) in PRESETS {
            println!("{name}");
        }
        return Ok(());
    }
    // Checked as `train` checks it, the environment's own refusals included.
    let (config, _) = args.source.resolve(registry)?;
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
