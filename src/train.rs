//! The training driver: runs the App until the step budget is spent, writing the run directory.
//!
//! ```text
//! <run>/config.toml          the resolved config, every default written out
//! <run>/metrics.jsonl        one line per PPO update
//! <run>/checkpoints/<step>/  periodic and final checkpoints
//! <run>/summary.json         totals, wall time and the held-out evaluation
//! ```

use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value, json};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::agent::{Agent, AgentMode, AgentPlugin, AgentState, UpdateLog, UpdateRecord};
use crate::app::build_app;
use crate::checkpoint::{self, CoachContent};
use crate::coach::model::CoachKind;
use crate::coach::plugin::CoachPlugin;
use crate::coach::{Coach, CoachTrainStats};
use crate::config::Config;
use crate::env::{EnvFactory, EnvSpec};
use crate::error::{Error, Result};
use crate::eval::{EvalReport, evaluate_checkpoint};
use crate::pipeline::{
    EpisodeEnd, EpisodeLog, FinishedEpisode, PipelineSettings, ScenarioSource, StepCounters,
};
use crate::plugin::CoachNetPlugin;
use crate::sampler::AcceptanceRule;
use crate::systems::coach::{CoachLog, CoachResource, CoachSettings, ScoreSource};
use crate::systems::learn::LearnerFault;
use crate::telemetry::{Telemetry, TelemetryPlugin, TelemetrySink, log_metrics};
use std::collections::VecDeque;

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Environment name.
    pub env: String,
    /// Acceptance rule (`vmc`).
    pub sampler: String,
    /// Master seed.
    pub seed: u64,
    /// Every environment step taken, rejected prefixes included.
    pub env_steps_total: u64,
    /// Steps of accepted episodes (the ones the learner saw).
    pub env_steps_accepted: u64,
    /// Episodes finished during training.
    pub episodes: u64,
    /// Episodes rejected after their prefix.
    pub episodes_rejected: u64,
    /// Verdicts given by the Judge stage.
    pub verdicts: u64,
    /// PPO updates.
    pub updates: u64,
    /// Wall-clock seconds of the training loop (periodic checkpoint writing and evaluation
    /// excluded).
    pub wall_seconds: f64,
    /// `env_steps_total / wall_seconds`, end to end (stepping, inference, updates).
    pub env_steps_per_second: f64,
    /// Wall-clock seconds spent writing and evaluating periodic checkpoints during the run.
    pub evaluation_seconds: f64,
    /// Of `wall_seconds`: CoachNet scoring prefixes.
    pub coach_score_seconds: f64,
    /// Of `wall_seconds`: CoachNet fine-tuning.
    pub coach_finetune_seconds: f64,
    /// The agent's age at the end, in environment steps over all stages.
    pub age: u64,
    /// Step at which CoachNet's data collection started (stage 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collection_started_at: Option<u64>,
    /// The final checkpoint, relative to the run directory.
    pub checkpoint: String,
    /// Held-out evaluation of the final checkpoint.
    pub eval: EvalReport,
}

/// Keys of `metrics.jsonl` and `summary.json` that depend on the wall clock; everything else is
/// a function of the config and seed.
pub const WALL_CLOCK_KEYS: &[&str] = &[
    "charts/sps",
    "time/update_seconds",
    "time/elapsed_seconds",
    "wall_seconds",
    "env_steps_per_second",
    "evaluation_seconds",
    "coach_score_seconds",
    "coach_finetune_seconds",
];

/// Options of a training run that are not part of its config.
#[derive(Debug, Clone, Default)]
pub struct TrainOptions {
    /// Draw a progress bar on stderr (it is hidden anyway when stderr is not a terminal).
    pub progress: bool,
}

/// Creates `dir` for a new run, refusing one that already holds files.
pub fn create_run_dir(dir: &Path) -> Result<()> {
    if dir.exists() {
        let mut entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
        if entries.next().is_some() {
            return Err(Error::RunDirExists(dir.to_path_buf()));
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))
}

/// A run directory under `root` that does not exist yet: `root/<base>`, else `root/<base>-2`, ...
pub fn fresh_run_dir(root: &Path, base: &str) -> PathBuf {
    let mut candidate = root.join(base);
    let mut k = 2;
    while candidate.exists() {
        candidate = root.join(format!("{base}-{k}"));
        k += 1;
    }
    candidate
}

/// Writes `bytes` to `path` through a temporary file and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// Episode figures accumulated between two metrics lines.
#[derive(Debug, Default)]
struct EpisodeWindow {
    returns: Vec<f64>,
    lengths: Vec<f64>,
    failures: u64,
    verdicts: u64,
    rejected: u64,
    scores: Vec<f32>,
    finetunes: Vec<(u64, CoachTrainStats)>,
    stored: u64,
}

impl EpisodeWindow {
    fn add(&mut self, episode: &FinishedEpisode) {
        self.verdicts += 1;
        if episode.end == EpisodeEnd::Rejected {
            self.rejected += 1;
            return;
        }
        self.returns.push(episode.episode_return);
        self.lengths.push(episode.length as f64);
        if episode.failed() {
            self.failures += 1;
        }
    }
}

fn mean(x: &[f64]) -> Value {
    if x.is_empty() {
        Value::Null
    } else {
        json!(x.iter().sum::<f64>() / x.len() as f64)
    }
}

/// One line of `metrics.jsonl`.
fn metrics_line(
    record: &UpdateRecord,
    counters: &StepCounters,
    window: &EpisodeWindow,
    mu: f32,
    coach_records: Option<u64>,
    sps: f64,
    elapsed: f64,
) -> String {
    let s = &record.stats;
    let mut m = Map::new();
    m.insert("update".into(), json!(record.update));
    m.insert("global_step".into(), json!(counters.env_steps_total));
    m.insert(
        "env_steps_accepted".into(),
        json!(counters.env_steps_accepted),
    );
    m.insert("batch_size".into(), json!(record.batch_size));
    m.insert("charts/episode_return".into(), mean(&window.returns));
    m.insert("charts/episode_length".into(), mean(&window.lengths));
    m.insert("charts/episodes".into(), json!(window.returns.len()));
    m.insert("charts/failures".into(), json!(window.failures));
    m.insert("charts/learning_rate".into(), json!(s.learning_rate));
    m.insert("charts/sps".into(), json!(sps));
    m.insert("losses/policy".into(), json!(s.policy_loss));
    m.insert("losses/value".into(), json!(s.value_loss));
    m.insert("losses/entropy".into(), json!(s.entropy));
    m.insert("losses/approx_kl".into(), json!(s.approx_kl));
    m.insert("losses/clipfrac".into(), json!(s.clip_fraction));
    m.insert(
        "losses/explained_variance".into(),
        json!(s.explained_variance),
    );
    m.insert("losses/grad_norm".into(), json!(s.grad_norm));
    let acceptance = if window.verdicts == 0 {
        Value::Null
    } else {
        json!(1.0 - window.rejected as f64 / window.verdicts as f64)
    };
    m.insert("sampler/acceptance_rate".into(), acceptance);
    m.insert("sampler/rejected".into(), json!(window.rejected));
    m.insert("sampler/mu".into(), json!(mu));
    let scores: Vec<f64> = window.scores.iter().map(|&f| f as f64).collect();
    m.insert("sampler/mean_f".into(), mean(&scores));
    if let Some(records) = coach_records {
        m.insert("coach/records".into(), json!(records));
        m.insert("coach/stored".into(), json!(window.stored));
    }
    if let Some((_, stats)) = window.finetunes.last() {
        m.insert("losses/coach".into(), json!(stats.loss));
        m.insert("losses/coach_bce".into(), json!(stats.bce));
        m.insert("losses/coach_mse".into(), json!(stats.mse));
    }
    m.insert("time/update_seconds".into(), json!(record.seconds));
    m.insert("time/elapsed_seconds".into(), json!(elapsed));
    Value::Object(m).to_string()
}

/// CoachNet in a training run.
pub struct CoachSetup {
    /// Predictors and data.
    pub coach: Coach,
    /// What the coach systems do.
    pub settings: CoachSettings,
    /// Where prefix scores come from (`None`: nothing is scored).
    pub scores: Option<ScoreSource>,
    /// Start collecting once the mean return of the last 100 finished episodes reaches this
    /// (`None`: as `settings.collect` says from the start).
    pub collect_after_return: Option<f64>,
    /// Stop the run once the dataset holds this many new records.
    pub stop_after_records: Option<usize>,
    /// Train each predictor for this many minibatch steps before the final checkpoint.
    pub train_at_end: Option<usize>,
}

/// Everything about one training run.
pub struct RunSetup<'a> {
    /// The resolved config.
    pub config: &'a Config,
    /// The environment.
    pub env: &'a EnvFactory,
    /// The run directory (new or empty).
    pub run_dir: &'a Path,
    /// Progress bar and such.
    pub options: TrainOptions,
    /// Continue this agent (weights, optimiser, normalisers, random generators, age) under this
    /// run's PPO settings and step budget.
    pub resume: Option<&'a checkpoint::Checkpoint>,
    /// CoachNet, if in the loop.
    pub coach: Option<CoachSetup>,
    /// Evaluate the starting point and every checkpoint on this many held-out episodes, into
    /// `evaluations.jsonl` (not counted in the training wall time).
    pub evaluate_checkpoints: Option<usize>,
    /// Rerun telemetry, when a sink is open.
    pub telemetry: Option<TelemetrySink>,
}

/// What a run leaves besides its directory.
pub struct RunOutcome {
    /// `summary.json`.
    pub summary: Summary,
    /// The final checkpoint directory.
    pub final_checkpoint: PathBuf,
}

/// One line of `evaluations.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointEvaluation {
    /// Environment steps of this run at the checkpoint.
    pub env_steps: u64,
    /// Accepted steps of this run at the checkpoint.
    pub env_steps_accepted: u64,
    /// The agent's age over all stages.
    pub age: u64,
    /// The held-out evaluation.
    pub eval: EvalReport,
}

/// Trains on `config` into `run_dir` and evaluates the result. The directory must be new or
/// empty; the config is validated before anything is written.
pub fn train(
    config: &Config,
    env: &EnvFactory,
    run_dir: &Path,
    options: &TrainOptions,
) -> Result<Summary> {
    let outcome = run(RunSetup {
        config,
        env,
        run_dir,
        options: options.clone(),
        resume: None,
        coach: None,
        evaluate_checkpoints: None,
        telemetry: None,
    })?;
    Ok(outcome.summary)
}

/// Runs a training run as `setup` says.
pub fn run(setup: RunSetup<'_>) -> Result<RunOutcome> {
    let RunSetup {
        config,
        env,
        run_dir,
        options,
        resume,
        coach,
        evaluate_checkpoints,
        telemetry,
    } = setup;
    config.validate()?;
    let rule =
        AcceptanceRule::from_config(&config.sampler, config.total_steps).ok_or_else(|| {
            Error::OutOfRange {
                key: "sampler.rule".into(),
                value: config.sampler.rule.clone(),
                allowed: "vmc, coachnet".into(),
            }
        })?;
    if rule.needs_scores() && coach.as_ref().and_then(|c| c.scores).is_none() {
        return Err(Error::InvalidConfig(
            "sampler.rule = \"coachnet\" needs a trained CoachNet (run `coachnet experiment`, \
             which trains one in stage 1)"
                .into(),
        ));
    }
    create_run_dir(run_dir)?;
    write_atomic(&run_dir.join("config.toml"), config.to_toml().as_bytes())?;
    let age_offset = resume.map_or(0, |c| c.manifest.age);

    let pipeline = CoachNetPlugin {
        settings: PipelineSettings {
            n_envs: config.n_envs,
            prefix_len: config.sampler.prefix_len as u32,
            judge_seed: crate::env::splitmix64(config.seed ^ 0x1d9e),
            physics: config.physics_settings(),
        },
        scenarios: ScenarioSource::Training {
            run_seed: config.seed,
        },
        rule,
    };
    let mut spec_out: Option<EnvSpec> = None;
    let mut stop_after_records = None;
    let mut collect_after_return = None;
    let mut train_at_end = None;
    let mut app = build_app(env, pipeline, |app, spec| {
        spec_out = Some(spec.clone());
        let agent = match resume {
            Some(checkpoint) => {
                // The weights, optimiser state, normalisers and generators continue; the
                // hyperparameters and the step budget (for annealing) are this run's.
                let mut agent = checkpoint.to_agent(spec, config.n_envs, AgentMode::Train)?;
                agent.ppo = config.ppo.clone();
                agent.total_steps = config.total_steps;
                agent
            }
            None => AgentState::new(config, spec, AgentMode::Train)?,
        };
        app.add_plugins(AgentPlugin::new(agent));
        if let Some(setup) = coach {
            stop_after_records = setup.stop_after_records;
            collect_after_return = setup.collect_after_return;
            train_at_end = setup.train_at_end;
            app.add_plugins(CoachPlugin {
                coach: std::sync::Mutex::new(Some(setup.coach)),
                settings: CoachSettings {
                    age_offset,
                    ..setup.settings
                },
                scores: setup.scores,
            });
        }
        if let Some(sink) = &telemetry {
            app.add_plugins(TelemetryPlugin {
                telemetry: std::sync::Mutex::new(Some(Telemetry::new(
                    sink.rec.clone(),
                    config.telemetry.clone(),
                    config.sampler.prefix_len,
                    &sink.root,
                    age_offset,
                ))),
            });
        }
        Ok(())
    })?;
    let spec = spec_out.expect("build_app calls the setup");

    let metrics_path = run_dir.join("metrics.jsonl");
    let mut metrics = std::io::BufWriter::new(
        std::fs::File::create(&metrics_path).map_err(|e| Error::io(&metrics_path, e))?,
    );
    let bar = if options.progress {
        ProgressBar::new(config.total_steps)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {human_pos}/{human_len} steps {msg}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );

    let mut evaluator = evaluate_checkpoints.map(|episodes| Evaluator {
        episodes,
        path: run_dir.join("evaluations.jsonl"),
    });
    if let Some(evaluator) = &mut evaluator {
        let dir = save_checkpoint(
            &mut app,
            run_dir,
            &spec,
            config,
            age_offset,
            CoachContent::Models,
        )?;
        evaluator.evaluate(env, &dir, config, age_offset)?;
    }

    let started = Instant::now();
    let mut window = EpisodeWindow::default();
    let mut recent_returns: VecDeque<f64> = VecDeque::new();
    let mut last_return: Option<f64> = None;
    let mut records_at_start = None;
    let mut collection_started_at = None;
    // Checkpoint writing and evaluation inside the loop: not training, not in wall_seconds.
    let mut paused_seconds = 0.0f64;
    let mut next_checkpoint = if config.checkpoint.every_steps > 0 {
        config.checkpoint.every_steps
    } else {
        u64::MAX
    };
    let mut sps_mark = (Instant::now(), 0u64);
    loop {
        let counters = *app.world().resource::<StepCounters>();
        if counters.env_steps_total >= config.total_steps {
            break;
        }
        app.update();
        let world = app.world_mut();
        for episode in world.resource_mut::<EpisodeLog>().finished.drain(..) {
            if episode.end != EpisodeEnd::Rejected {
                recent_returns.push_back(episode.episode_return);
                if recent_returns.len() > 100 {
                    recent_returns.pop_front();
                }
            }
            window.add(&episode);
        }
        if let Some(log) = world.get_resource_mut::<CoachLog>() {
            let log = log.into_inner();
            window.scores.append(&mut log.scores);
            window.finetunes.append(&mut log.finetunes);
            window.stored += std::mem::take(&mut log.stored);
        }
        if let Some(threshold) = collect_after_return
            && recent_returns.len() == 100
            && recent_returns.iter().sum::<f64>() / 100.0 >= threshold
            && let Some(mut settings) = world.get_resource_mut::<CoachSettings>()
            && !settings.collect
        {
            settings.collect = true;
            let steps = world.resource::<StepCounters>().env_steps_total;
            collection_started_at = Some(steps);
            // The agent version at which collection starts, for CoachNet's evaluation.
            let pause = Instant::now();
            save_checkpoint(
                &mut app,
                run_dir,
                &spec,
                config,
                age_offset,
                CoachContent::Models,
            )?;
            sps_mark.0 += pause.elapsed();
            paused_seconds += pause.elapsed().as_secs_f64();
            continue;
        }
        if let Some(fault) = world.resource::<LearnerFault>().0.clone() {
            metrics.flush().map_err(|e| Error::io(&metrics_path, e))?;
            return Err(Error::NonFinite(format!("learner stopped: {fault}")));
        }
        let records: Vec<UpdateRecord> = world
            .resource_mut::<UpdateLog>()
            .records
            .drain(..)
            .collect();
        let counters = *world.resource::<StepCounters>();
        let mu = world.resource::<AcceptanceRule>().mu();
        let stored = world
            .get_resource_mut::<CoachResource>()
            .map(|mut c| c.coach().dataset.inserted);
        for record in records {
            let (t0, s0) = sps_mark;
            let dt = t0.elapsed().as_secs_f64().max(1e-9);
            let sps = (counters.env_steps_total - s0) as f64 / dt;
            sps_mark = (Instant::now(), counters.env_steps_total);
            let line = metrics_line(
                &record,
                &counters,
                &window,
                mu,
                stored,
                sps,
                started.elapsed().as_secs_f64(),
            );
            writeln!(metrics, "{line}").map_err(|e| Error::io(&metrics_path, e))?;
            if let (Some(sink), Ok(Value::Object(map))) =
                (&telemetry, serde_json::from_str::<Value>(&line))
            {
                log_metrics(&sink.rec, &sink.root, age_offset, &map);
            }
            if let Value::Number(r) = mean(&window.returns) {
                last_return = r.as_f64();
            }
            bar.set_message(format!(
                "| return {} | {:.0} steps/s",
                last_return.map_or("-".to_string(), |r| format!("{r:.1}")),
                sps
            ));
            window = EpisodeWindow::default();
        }
        bar.set_position(counters.env_steps_total.min(config.total_steps));
        if counters.env_steps_total >= next_checkpoint {
            let pause = Instant::now();
            let dir = save_checkpoint(
                &mut app,
                run_dir,
                &spec,
                config,
                age_offset,
                CoachContent::Models,
            )?;
            if let Some(evaluator) = &mut evaluator {
                evaluator.evaluate(env, &dir, config, age_offset)?;
            }
            sps_mark.0 += pause.elapsed();
            paused_seconds += pause.elapsed().as_secs_f64();
            next_checkpoint += config.checkpoint.every_steps;
        }
        if let (Some(limit), Some(stored)) = (stop_after_records, stored) {
            let start = *records_at_start.get_or_insert(stored);
            if stored - start >= limit as u64 {
                break;
            }
        }
    }
    let evaluation_seconds = paused_seconds;
    let wall_seconds = started.elapsed().as_secs_f64() - paused_seconds;
    metrics.flush().map_err(|e| Error::io(&metrics_path, e))?;
    bar.finish_and_clear();

    if let Some(steps) = train_at_end
        && let Some(mut coach) = app.world_mut().get_resource_mut::<CoachResource>()
    {
        let coach = coach.coach();
        for kind in [CoachKind::Wsp, CoachKind::Mlp] {
            coach.train(kind, steps)?;
        }
    }
    let final_dir = final_checkpoint(&mut app, run_dir, &spec, config, age_offset)?;
    if let Some(evaluator) = &mut evaluator
        && !evaluator.has(app.world().resource::<StepCounters>().env_steps_total)?
    {
        evaluator.evaluate(env, &final_dir, config, age_offset)?;
    }
    let counters = *app.world().resource::<StepCounters>();
    let updates = app.world_mut().resource_mut::<Agent>().state().updates;
    let (coach_score_seconds, coach_finetune_seconds) = app
        .world()
        .get_resource::<CoachLog>()
        .map_or((0.0, 0.0), |l| (l.score_seconds, l.finetune_seconds));
    drop(app);

    let checkpoint = checkpoint::load(&final_dir)?;
    let eval = evaluate_checkpoint(
        env,
        &checkpoint,
        config.eval.episodes,
        config.eval.seed_start,
        config.eval.n_envs,
        config.physics_settings(),
    )?;
    let summary = Summary {
        env: spec.name.clone(),
        sampler: config.sampler.rule.clone(),
        seed: config.seed,
        env_steps_total: counters.env_steps_total,
        env_steps_accepted: counters.env_steps_accepted,
        episodes: counters.episodes_finished,
        episodes_rejected: counters.episodes_rejected,
        verdicts: counters.verdicts,
        updates,
        wall_seconds,
        env_steps_per_second: counters.env_steps_total as f64 / wall_seconds.max(1e-9),
        evaluation_seconds,
        coach_score_seconds,
        coach_finetune_seconds,
        age: age_offset + counters.env_steps_total,
        collection_started_at,
        checkpoint: final_dir
            .strip_prefix(run_dir)
            .unwrap_or(&final_dir)
            .display()
            .to_string(),
        eval,
    };
    let text = serde_json::to_string_pretty(&summary).expect("summary serialises");
    write_atomic(&run_dir.join("summary.json"), text.as_bytes())?;
    Ok(RunOutcome {
        summary,
        final_checkpoint: final_dir,
    })
}

/// Evaluates checkpoints as they are written.
struct Evaluator {
    episodes: usize,
    path: PathBuf,
}

impl Evaluator {
    fn evaluate(
        &mut self,
        env: &EnvFactory,
        dir: &Path,
        config: &Config,
        age_offset: u64,
    ) -> Result<()> {
        let checkpoint = checkpoint::load(dir)?;
        let eval = evaluate_checkpoint(
            env,
            &checkpoint,
            self.episodes,
            config.eval.seed_start,
            config.eval.n_envs,
            config.physics_settings(),
        )?;
        let counters = checkpoint.manifest.counters;
        let line = CheckpointEvaluation {
            env_steps: counters.env_steps_total,
            env_steps_accepted: counters.env_steps_accepted,
            age: age_offset + counters.env_steps_total,
            eval,
        };
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.path)
            .map_err(|e| Error::io(&self.path, e))?;
        writeln!(
            file,
            "{}",
            serde_json::to_string(&line).expect("evaluation serialises")
        )
        .map_err(|e| Error::io(&self.path, e))?;
        Ok(())
    }

    fn has(&self, env_steps: u64) -> Result<bool> {
        Ok(read_evaluations(&self.path)?
            .iter()
            .any(|e| e.env_steps == env_steps))
    }
}

/// Reads `evaluations.jsonl` (empty if absent).
pub fn read_evaluations(path: &Path) -> Result<Vec<CheckpointEvaluation>> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    read_jsonl(path)
}

/// Reads a JSON-lines file, one `T` per line.
pub fn read_jsonl<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Vec<T>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    text.lines()
        .map(|l| {
            serde_json::from_str(l).map_err(|e| Error::Serde {
                path: path.to_path_buf(),
                reason: e.to_string(),
            })
        })
        .collect()
}

/// Saves the final checkpoint, CoachNet's episode store included. A periodic checkpoint at the
/// same step (written without the store) is replaced.
fn final_checkpoint(
    app: &mut bevy::app::App,
    run_dir: &Path,
    spec: &EnvSpec,
    config: &Config,
    age_offset: u64,
) -> Result<PathBuf> {
    let steps = app.world().resource::<StepCounters>().env_steps_total;
    let dir = run_dir.join("checkpoints").join(steps.to_string());
    if dir.exists() && app.world().get_resource::<CoachResource>().is_some() {
        std::fs::remove_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    }
    save_checkpoint(
        app,
        run_dir,
        spec,
        config,
        age_offset,
        CoachContent::Everything,
    )
}

/// Saves `checkpoints/<env_steps_total>/` unless it already exists (a periodic checkpoint that
/// coincides with the final one). Returns its path.
fn save_checkpoint(
    app: &mut bevy::app::App,
    run_dir: &Path,
    spec: &EnvSpec,
    config: &Config,
    age_offset: u64,
    content: checkpoint::CoachContent,
) -> Result<PathBuf> {
    let counters = *app.world().resource::<StepCounters>();
    let dir = run_dir
        .join("checkpoints")
        .join(counters.env_steps_total.to_string());
    if dir.exists() {
        return Ok(dir);
    }
    let world = app.world_mut();
    let mut coach = world.remove_resource::<CoachResource>();
    let result = {
        let mut agent = world.resource_mut::<Agent>();
        checkpoint::save(
            &dir,
            agent.state(),
            coach.as_mut().map(|c| (&*c.coach(), content)),
            spec,
            counters,
            age_offset + counters.env_steps_total,
            config,
        )
    };
    if let Some(coach) = coach {
        world.insert_resource(coach);
    }
    result.map(|_| dir)
}
