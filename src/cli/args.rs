//! The command line's arguments (clap), and the parsers of its values.

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

use crate::config::{DEFAULT_EXPERIMENT, DEFAULT_PRESET};

/// CoachNet adversarial sampling for RL: train, evaluate and inspect agents.
///
/// With no subcommand, runs the main job: the experiment (VMC, ADV and random rejection) on the
/// built-in default config (`hopper-terrain-quick` preset, seeds 1 and 2), the seeds' jobs side
/// by side where there are cores for them, into a new directory under runs/.
#[derive(Parser)]
#[command(version, about)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Option<Command>,
}

#[derive(Subcommand)]
pub(crate) enum Command {
    /// Train an agent and evaluate it on held-out seeds.
    Train(TrainArgs),
    /// Evaluate a checkpoint; prints the `eval` object as JSON.
    Eval(EvalArgs),
    /// Print a resolved config (every default written out).
    Config(ConfigArgs),
    /// Throughput: the whole pipeline with random actions (`--env`), or a preset's training end
    /// to end with where the time went (`--config`).
    Bench(BenchArgs),
    /// The experiment, end to end, with its report: stage 1 per seed, then every stage-2 arm.
    /// The same command continues a killed one; with more seeds or arms it widens a finished
    /// one, running only their jobs.
    Experiment(ExperimentArgs),
    /// Run one job of an experiment's plan (skipped if it has finished).
    Job(JobArgs),
    /// Write an experiment's report from whatever jobs have finished, naming the rest.
    Report(ReportArgs),
    /// Plot training runs' learning curves by environment (mean and range over seeds), from the
    /// checkpoint evaluations of `train --evaluate-checkpoints`, against reference returns.
    Curves(CurvesArgs),
    /// Write an experiment's plan as Slurm job arrays (`<dir>/slurm/submit.sh`).
    Slurm(SlurmArgs),
    /// CoachNet's predictor quality (Table 1) for a checkpoint that holds CoachNet.
    CoachEval(CoachEvalArgs),
    /// Train CoachNet again from scratch on a checkpoint's episode store, with changed `coach.*`
    /// settings, into a new checkpoint beside the same agent (score it with `coach-eval
    /// --coach`): predictor ablations without running stage 1 again.
    CoachTrain(CoachTrainArgs),
    /// Turn an MLP policy trained elsewhere (a JSON file: see the `policy_import` module's
    /// documentation, and `benches/zoo/export_sb3.py` for Stable-Baselines3 models) into a
    /// checkpoint that `eval`, `replay` and `curves` measure like one trained here.
    Import(ImportArgs),
    /// Write a checkpoint's actor as a policy file (JSON, the format `import` reads), to run it in
    /// another simulator (`benches/zoo/pybullet_eval.py` runs one in PyBullet).
    Export(ExportArgs),
    /// Re-run evaluation episodes from their seeds and log them to Rerun.
    Replay(ReplayArgs),
    /// Apply a step trace's recorded actions open loop, from the same scenarios, under a config
    /// (another robot file, say), and trace what this simulator does: one action sequence under
    /// two settings or in two simulators, step by step (`benches/parity`). Prints JSON.
    OpenLoop(OpenLoopArgs),
    /// How much of an agent's failure within H its scenario decides: the bound on what any
    /// predictor of the prefix, CoachNet included, can rank. Prints JSON.
    Predictability(PredictabilityArgs),
    /// What each scenario seed draws under a config (for the locomotion envs the joint offsets
    /// and every `[scenario]` family: terrain, pushes, initial velocity, dynamics), one JSON
    /// object per line, without simulating anything.
    Scenarios(ScenariosArgs),
}

/// The config a subcommand runs: a preset or a TOML file, with overrides.
#[derive(Args)]
pub(crate) struct ConfigSource {
    /// A preset name (see `coachnet config --list`) or a TOML file (a run's or checkpoint's
    /// `config.toml` too).
    #[arg(long, default_value = DEFAULT_PRESET)]
    pub(crate) config: String,
    /// Override a config key, e.g. --set ppo.learning_rate=1e-4 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub(crate) overrides: Vec<String>,
}

/// The checkpoint a subcommand reads.
#[derive(Args)]
pub(crate) struct CheckpointSource {
    /// A checkpoint directory, or a run directory (its newest checkpoint).
    #[arg(long)]
    pub(crate) checkpoint: PathBuf,
}

#[derive(Args)]
pub(crate) struct ExperimentArgs {
    /// A preset name or a TOML file.
    #[arg(long, default_value = DEFAULT_EXPERIMENT)]
    pub(crate) config: String,
    /// Training seeds, e.g. `1,2,3` or `1..4`.
    #[arg(long, default_value = "1,2,3")]
    pub(crate) seeds: String,
    /// Output directory; must not exist or be empty. Default: runs/experiment-<preset>[-k].
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Override a config key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub(crate) overrides: Vec<String>,
    /// Do not draw progress bars.
    #[arg(long)]
    pub(crate) quiet: bool,
    /// Rerun telemetry: off, save=<path.rrd>, connect[=<addr>] or spawn.
    #[arg(long, default_value = "off")]
    pub(crate) rerun: String,
    /// Write the config and the job list into the output directory, and run nothing.
    #[arg(long)]
    pub(crate) plan: bool,
    /// Jobs at a time, each in a process of its own with the cores split between them; 1 runs
    /// every job in this process.
    #[arg(long, default_value_t = 1, value_parser = count::<usize>(1, MAX_JOBS))]
    pub(crate) jobs: usize,
    /// Print the report's `summary.json` on standard output instead of its headline.
    #[arg(long)]
    pub(crate) json: bool,
    /// Take each seed's finished stage 1 from this experiment directory where it ran with the
    /// same stage-1 settings (a sweep over stage-2 settings runs stage 1 once); the others run
    /// here.
    #[arg(long, value_name = "DIR")]
    pub(crate) stage1_from: Option<PathBuf>,
}

#[derive(Args)]
pub(crate) struct JobArgs {
    /// The experiment directory (holding plan.json).
    pub(crate) dir: PathBuf,
    /// The job's id, as in plan.json (e.g. `stage1-seed-1`, `adv-seed-1`, `report`).
    pub(crate) id: String,
    /// Threads stepping the physics (`physics.threads`); results do not depend on it.
    #[arg(long, value_parser = count::<usize>(1, MAX_THREADS))]
    pub(crate) physics_threads: Option<usize>,
    /// Do not draw progress bars.
    #[arg(long)]
    pub(crate) quiet: bool,
}

#[derive(Args)]
pub(crate) struct ReportArgs {
    /// The experiment directory (holding plan.json).
    pub(crate) dir: PathBuf,
    /// Fail unless the report's figures (timing aside) equal those of this experiment
    /// directory's report: a cluster run against a local one, say.
    #[arg(long, value_name = "DIR")]
    pub(crate) same_as: Option<PathBuf>,
    /// Print the report's `summary.json` on standard output instead of its headline.
    #[arg(long)]
    pub(crate) json: bool,
}

#[derive(Args)]
pub(crate) struct CurvesArgs {
    /// Training run directories (any environments; one run per environment and seed).
    #[arg(required = true)]
    pub(crate) runs: Vec<PathBuf>,
    /// Where to write `learning_curves.svg`, `curves.md` and `curves.json`.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// A reference return, drawn as a dashed line: `ENV=RETURN` or `ENV=RETURN:LABEL`
    /// (repeatable).
    #[arg(long = "reference", value_name = "ENV=RETURN[:LABEL]")]
    pub(crate) references: Vec<crate::report::curves::Reference>,
}

#[derive(Args)]
pub(crate) struct SlurmArgs {
    /// The experiment directory (holding plan.json; write one with `experiment --plan`).
    pub(crate) dir: PathBuf,
    /// `--cpus-per-task` of every job (default: the config's `slurm.cpus_per_task`).
    #[arg(long, value_parser = count::<usize>(1, 1024))]
    pub(crate) cpus_per_task: Option<usize>,
    /// `--mem` of every job, e.g. `8G` (default: `slurm.mem`).
    #[arg(long)]
    pub(crate) mem: Option<String>,
    /// `--time` of every job, e.g. `12:00:00` (default: `slurm.time`).
    #[arg(long)]
    pub(crate) time: Option<String>,
    /// `--partition` (default: `slurm.partition`; empty for the cluster's default).
    #[arg(long)]
    pub(crate) partition: Option<String>,
    /// The binary the jobs run (default: this one).
    #[arg(long)]
    pub(crate) program: Option<PathBuf>,
}

#[derive(Args)]
pub(crate) struct CoachEvalArgs {
    #[command(flatten)]
    pub(crate) source: CheckpointSource,
    /// Scenario seeds, e.g. `2000000..2000100` or `5,6,7`.
    #[arg(long, default_value = "2000000..2000100")]
    pub(crate) seeds: String,
    /// Instances run in parallel.
    #[arg(long, default_value_t = 10, value_parser = count::<usize>(1, MAX_INSTANCES))]
    pub(crate) n_envs: usize,
    /// Also write the Markdown tables to this file (they always go to stderr).
    #[arg(long)]
    pub(crate) markdown: Option<PathBuf>,
    /// Take CoachNet from this checkpoint instead (to score an earlier agent version).
    #[arg(long)]
    pub(crate) coach: Option<PathBuf>,
    /// Score the episodes of this file (written by `predictability --episodes` for this
    /// checkpoint's agent) instead of running new ones, so that several CoachNets are compared
    /// on the very same episodes.
    #[arg(long, conflicts_with_all = ["seeds", "n_envs"])]
    pub(crate) episodes: Option<PathBuf>,
}

#[derive(Args)]
pub(crate) struct CoachTrainArgs {
    /// A checkpoint with CoachNet's episode store: a stage-1 run directory of `coachnet
    /// experiment` (its final checkpoint), or that checkpoint itself.
    #[arg(long)]
    pub(crate) checkpoint: PathBuf,
    /// The new checkpoint directory; must not exist.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Change a CoachNet setting, e.g. `coach.train_steps=3000` (repeatable; `coach.*` keys only).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub(crate) overrides: Vec<String>,
    /// Seed of the predictors' initialisation and batch sampling (default: the checkpoint's
    /// training seed, with which the checkpoint's own settings give its CoachNet again).
    #[arg(long)]
    pub(crate) seed: Option<u64>,
}

#[derive(Args)]
pub(crate) struct PredictabilityArgs {
    #[command(flatten)]
    pub(crate) source: CheckpointSource,
    /// Scenario seeds, e.g. `5000000..5000030`.
    #[arg(long, default_value = "5000000..5000030")]
    pub(crate) seeds: String,
    /// Episodes per scenario seed (each with its own action noise).
    #[arg(long, default_value_t = 8, value_parser = count::<usize>(2, MAX_REPEATS))]
    pub(crate) repeats: usize,
    /// Instances run in parallel.
    #[arg(long, default_value_t = 10, value_parser = count::<usize>(1, MAX_INSTANCES))]
    pub(crate) n_envs: usize,
    /// Act with the mean action (as at test time) instead of sampling: every repeat is then the
    /// same episode.
    #[arg(long)]
    pub(crate) mean_actions: bool,
    /// Also score every episode with this checkpoint's CoachNet (a stage-1 run of `coachnet
    /// experiment`, or a `coach-train` output): its AUC on these episodes is its within-version
    /// AUC, beside the ceiling on the same episodes.
    #[arg(long)]
    pub(crate) coach: Option<PathBuf>,
    /// Also write every episode to this file, one JSON object per line: its scenario seed,
    /// length, label (failed within H), phi and raw CoachNet states of the prefix, and with
    /// `--coach` both predictors' p(fail), to fit other predictors of the prefix to the same
    /// labels.
    #[arg(long)]
    pub(crate) episodes: Option<PathBuf>,
}

#[derive(Args)]
#[command(group(clap::ArgGroup::new("what").required(true).args(["env", "config"])))]
pub(crate) struct BenchArgs {
    /// Environment name: step it with random actions through every stage.
    #[arg(long)]
    pub(crate) env: Option<String>,
    /// With `--env`: a robot file of your own (MJCF `.xml` or TOML) in place of the
    /// environment's robot, under its rules, as `--set env.robot=<file>` gives a run.
    #[arg(long, requires = "env", conflicts_with = "config")]
    pub(crate) robot: Option<PathBuf>,
    /// A preset name or TOML file: train it from scratch for `--steps`, end to end, as
    /// `coachnet train` does (its instances, threads and learner are the config's).
    #[arg(long, conflicts_with_all = ["n_envs", "worlds", "threads", "profile"])]
    pub(crate) config: Option<String>,
    /// Override a key of `--config`, e.g. --set ppo.learner_threads=1, or with `--env` an
    /// `env.*` key, e.g. --set env.mjcf_soft_constraints=ignore (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub(crate) overrides: Vec<String>,
    /// Instances stepped in lock-step.
    #[arg(long, default_value_t = 8, value_parser = count::<usize>(1, MAX_INSTANCES))]
    pub(crate) n_envs: usize,
    /// Environment steps to time (random actions: after a warm-up of 200 control steps).
    #[arg(long, default_value_t = 100_000, value_parser = count::<u64>(1, MAX_BENCH_STEPS))]
    pub(crate) steps: u64,
    /// `separate` (one world per instance) or `shared`.
    #[arg(long, default_value = "separate")]
    pub(crate) worlds: String,
    /// Threads stepping separate worlds.
    #[arg(long, default_value_t = 2, value_parser = count::<usize>(1, MAX_THREADS))]
    pub(crate) threads: usize,
    /// Also record rapier's timers (slower; for profiling, not for headline figures). Needs a
    /// build with `--features physics-profiler`.
    #[arg(long)]
    pub(crate) profile: bool,
    /// Seed of scenarios and random actions (with `--config`: the run's seed).
    #[arg(long, default_value_t = 1)]
    pub(crate) seed: u64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub(crate) json: bool,
}

#[derive(Args)]
pub(crate) struct TrainArgs {
    #[command(flatten)]
    pub(crate) source: ConfigSource,
    /// Run directory; must not exist or be empty. Default: runs/<preset>-seed<seed>[-k].
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Do not draw the progress bar.
    #[arg(long)]
    pub(crate) quiet: bool,
    /// Rerun telemetry: off, save=<path.rrd>, connect[=<addr>] or spawn.
    #[arg(long, default_value = "off")]
    pub(crate) rerun: String,
    /// Evaluate every checkpoint as it is written (`checkpoint.every_steps`) on the run's
    /// held-out seeds (`eval.episodes` of them, from `eval.seed_start`), one line per checkpoint
    /// in `evaluations.jsonl`: the learning curve that `coachnet curves` draws.
    #[arg(long)]
    pub(crate) evaluate_checkpoints: bool,
}

#[derive(Args)]
pub(crate) struct EvalArgs {
    #[command(flatten)]
    pub(crate) source: CheckpointSource,
    /// Number of episodes.
    #[arg(long, default_value_t = 50, value_parser = count::<usize>(1, MAX_EPISODES))]
    pub(crate) episodes: usize,
    /// First scenario seed; episodes use seed-start .. seed-start + episodes.
    #[arg(long, default_value_t = 1_000_000)]
    pub(crate) seed_start: u64,
    /// Instances run in parallel.
    #[arg(long, default_value_t = 10, value_parser = count::<usize>(1, MAX_INSTANCES))]
    pub(crate) n_envs: usize,
    /// Rerun telemetry: off, save=<path.rrd>, connect[=<addr>] or spawn.
    #[arg(long, default_value = "off")]
    pub(crate) rerun: String,
    /// Write every step (seed, step, observation, action, reward, end) to this JSON-lines file.
    #[arg(long)]
    pub(crate) trace: Option<PathBuf>,
}

#[derive(Args)]
pub(crate) struct OpenLoopArgs {
    /// The config whose environment replays the actions (a run's `config.toml`, or a preset).
    #[command(flatten)]
    pub(crate) source: ConfigSource,
    /// The step trace whose actions are replayed (what `eval --trace` writes; each line's
    /// `seed`, `step` and `action` are read).
    #[arg(long)]
    pub(crate) actions: PathBuf,
    /// Where this simulator's steps go, as a step trace of the same format.
    #[arg(long)]
    pub(crate) trace: PathBuf,
    /// Instances run in parallel.
    #[arg(long, default_value_t = 10, value_parser = count::<usize>(1, MAX_INSTANCES))]
    pub(crate) n_envs: usize,
}

#[derive(Args)]
pub(crate) struct ImportArgs {
    /// The policy file (JSON).
    pub(crate) policy: PathBuf,
    /// The checkpoint directory to write; must not exist.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// The preset or TOML file whose settings the checkpoint carries (evaluation seeds, physics,
    /// the rest of PPO). Default: the preset named as the policy's environment.
    #[arg(long)]
    pub(crate) config: Option<String>,
    /// Override a config key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub(crate) overrides: Vec<String>,
}

#[derive(Args)]
pub(crate) struct ExportArgs {
    #[command(flatten)]
    pub(crate) source: CheckpointSource,
    /// The policy file to write (JSON).
    #[arg(long)]
    pub(crate) out: PathBuf,
}

#[derive(Args)]
pub(crate) struct ReplayArgs {
    #[command(flatten)]
    pub(crate) source: CheckpointSource,
    /// Scenario seeds, e.g. `1000000..1000050` or `5,6,7`.
    #[arg(long, default_value = "1000000..1000010")]
    pub(crate) seeds: String,
    /// Replay only the K scenarios among the seeds that CoachNet ranks most likely to fail.
    #[arg(long, value_parser = count::<usize>(1, MAX_SCENARIOS))]
    pub(crate) hardest: Option<usize>,
    /// Instances run in parallel.
    #[arg(long, default_value_t = 10, value_parser = count::<usize>(1, MAX_INSTANCES))]
    pub(crate) n_envs: usize,
    /// Rerun telemetry: off, save=<path.rrd>, connect[=<addr>] or spawn.
    #[arg(long, default_value = "spawn")]
    pub(crate) rerun: String,
}

#[derive(Args)]
pub(crate) struct ConfigArgs {
    #[command(flatten)]
    pub(crate) source: ConfigSource,
    /// List the presets instead.
    #[arg(long)]
    pub(crate) list: bool,
}

#[derive(Args)]
pub(crate) struct ScenariosArgs {
    #[command(flatten)]
    pub(crate) source: ConfigSource,
    /// Scenario seeds, e.g. `7000000..7000400`.
    #[arg(long)]
    pub(crate) seeds: String,
}

/// The most seeds a list may name (`--seeds`): the list itself is held in memory.
pub(crate) const MAX_SEEDS: u64 = 1_000_000;
/// The most episodes a command that keeps each one's prefix or outcome runs or scores
/// (`coach-eval --seeds`, `predictability --seeds` times `--repeats`, `replay --seeds`).
pub(crate) const MAX_SCENARIOS: usize = 100_000;
/// The most held-out episodes of `eval --episodes`.
pub(crate) const MAX_EPISODES: usize = 1_000_000;
/// The most repeats of one scenario (`predictability --repeats`).
pub(crate) const MAX_REPEATS: usize = 1_000;
/// The most instances stepped side by side (`--n-envs`), as the config's `eval.n_envs`.
pub(crate) const MAX_INSTANCES: usize = 4_096;
/// The most threads (`--threads`, `--physics-threads`), as the config's `physics.threads`.
pub(crate) const MAX_THREADS: usize = 64;
/// The most jobs at a time (`experiment --jobs`).
pub(crate) const MAX_JOBS: usize = 256;
/// The most environment steps `bench` times.
pub(crate) const MAX_BENCH_STEPS: u64 = 10_000_000_000;

/// A count in `min..=max`: instances, episodes, threads, steps, repeats (a scenario's failure
/// rate needs two episodes). The limits are documented and checked before anything is
/// allocated, and an error names the one that was passed.
fn count<T: TryFrom<u64> + Clone + Send + Sync + 'static>(
    min: u64,
    max: impl TryInto<u64> + Copy + Send + Sync + 'static,
) -> impl Fn(&str) -> std::result::Result<T, String> + Clone + Send + Sync + 'static {
    let max: u64 = max.try_into().unwrap_or(u64::MAX);
    move |text| match text.parse::<u64>() {
        Ok(n) if n < min => Err(format!("must be at least {min}")),
        Ok(n) if n > max => Err(format!("must be at most {max}")),
        Ok(n) => T::try_from(n).map_err(|_| format!("{n} is too large")),
        Err(e) => Err(e.to_string()),
    }
}

/// Refuses a command that would run or score more than [`MAX_SCENARIOS`] episodes: `what` says
/// which flags make up `episodes`.
pub(crate) fn check_episode_count(episodes: u64, what: &str) -> Result<()> {
    anyhow::ensure!(
        episodes <= MAX_SCENARIOS as u64,
        "{what} make {episodes} episodes; a command that keeps every episode runs at most \
         {MAX_SCENARIOS}: split the seeds over several runs"
    );
    Ok(())
}

/// Parses `1,2,3`, `1..4` (end exclusive) or a mix: `1..3,7`. Each seed may appear once: a seed
/// is one run or one scenario, so a repeat would count it twice.
pub(crate) fn parse_seeds(text: &str) -> Result<Vec<u64>> {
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
            anyhow::ensure!(
                b - a <= MAX_SEEDS - seeds.len() as u64,
                "`{text}` names more than {MAX_SEEDS} seeds; a list holds at most that many"
            );
            seeds.extend(a..b);
        } else {
            anyhow::ensure!(
                (seeds.len() as u64) < MAX_SEEDS,
                "`{text}` names more than {MAX_SEEDS} seeds; a list holds at most that many"
            );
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
