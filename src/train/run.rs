//! One training run: setting the App up, the loop that steps it until the budget is spent, and
//! what is written on the way.
//!
//! It is one file of about 800 lines for a reason: the setup, the loop, the checkpoints and the
//! resume point all read and write one `Session` (its App, clocks, metrics file and evaluator),
//! and split apart they would hand a dozen of its fields between files at every step.

use bevy::app::App;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::Value;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::agent::state::{Agent, AgentMode, AgentState, LearnerFault, UpdateLog, UpdateRecord};
use crate::app::{add_agent, add_coach, build_app};
use crate::checkpoint::{self, Checkpoint, CoachContent};
use crate::coach::predictor::Coach;
use crate::coach_ecs::state::{CoachLog, CoachResource, CoachSettings, PendingLabels, ScoreSource};
use crate::config::{CoachKind, Config, LabelAction, SamplerRule};
use crate::cpu_time::process_cpu_time;
use crate::env::{EnvSpec, PhysicsSettings};
use crate::envs::factory::EnvFactory;
use crate::episode::{
    EpisodeEnd, EpisodeLog, PipelineSettings, Sampler, ScenarioSource, StepCounters,
};
use crate::error::{Error, Result};
use crate::eval::evaluate_checkpoint;
use crate::interrupt;
use crate::level_replay::LevelSampler;
use crate::pipeline::clock::StageClock;
use crate::pipeline::plugin::CoachNetPlugin;
use crate::run_dir::{create_run_dir, lock_dir, write_atomic};
use crate::sampler::{AcceptanceCurve, AcceptanceRule};
use crate::seed::splitmix64;
use crate::telemetry::log::{Telemetry, log_metrics};
use crate::telemetry::plugin::TelemetryPlugin;
use crate::telemetry::stream::TelemetrySink;
use crate::train::checkpoints::{Evaluator, final_checkpoint, save_checkpoint};
use crate::train::episode_log::{EPISODES_FILE, EpisodeFile, EpisodeRecord};
use crate::train::mean_labels;
use crate::train::metrics::{EpisodeWindow, MetricsFile, mean, metrics_line};
use crate::train::resume::{self, DriverPoint, ResumePoint};
use crate::train::summary::Summary;

/// Options of a training run that are not part of its config.
#[derive(Debug, Clone, Default)]
pub struct TrainOptions {
    /// Draw a progress bar on stderr (it is hidden anyway when stderr is not a terminal).
    pub progress: bool,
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
    pub resume: Option<&'a Checkpoint>,
    /// CoachNet, if in the loop.
    pub coach: Option<CoachSetup>,
    /// Evaluate the starting point and every checkpoint on this many held-out episodes, into
    /// `evaluations.jsonl` (not counted in the training wall time).
    pub evaluate_checkpoints: Option<usize>,
    /// Rerun telemetry, when a sink is open.
    pub telemetry: Option<TelemetrySink>,
    /// The acceptance rate that `sampler.rule = "random"` and `"learnability"` follow (in an
    /// experiment, ADV's of the same seed); `None` for the other rules.
    pub acceptance: Option<AcceptanceCurve>,
}

/// What a run leaves besides its directory.
pub struct RunOutcome {
    /// `summary.json`.
    pub summary: Summary,
    /// The final checkpoint directory.
    pub final_checkpoint: PathBuf,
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
        acceptance: None,
    })?;
    Ok(outcome.summary)
}

/// Runs a training run as `setup` says, in four steps: check the setup (nothing is written for a
/// bad one), build the App, step it until the budget is spent, then write the final checkpoint,
/// evaluate it and write `summary.json`.
///
/// A run directory that holds a resume point (see [`resume`]) is continued from it, as if the
/// run had never stopped; the setup must be the run's own.
pub fn run(setup: RunSetup<'_>) -> Result<RunOutcome> {
    let rule = check(&setup)?;
    // Held until the run returns: a second process on this directory is refused, not let in.
    let _writer = lock_dir(setup.run_dir)?;
    let point = match resume::find(setup.run_dir) {
        Some(dir) => {
            let point = resume::load(&dir, setup.config)?;
            eprintln!(
                "{}: resuming at {} of {} environment steps",
                setup.run_dir.display(),
                point.env_steps(),
                setup.config.total_steps
            );
            Some(point)
        }
        None => {
            create_run_dir(setup.run_dir)?;
            write_atomic(
                &setup.run_dir.join("config.toml"),
                setup.config.to_toml().as_bytes(),
            )?;
            None
        }
    };
    let progress = setup.options.progress;
    let mut session = Session::build(setup, rule)?;
    let resumed = match point {
        Some(point) => {
            // The files are cut back only once the point is restored: a point whose checkpoint
            // cannot be read leaves them as they were.
            let rewind = point.rewind();
            let restored = session.restore(point).map_err(|e| {
                Error::checkpoint(
                    session.run_dir.join("resume"),
                    format!(
                        "cannot be restored ({e}); the run's files are left as they were: remove \
                         {} to start the run over, or pass another --out",
                        session.run_dir.display()
                    ),
                )
            })?;
            resume::rewind_run_dir(session.run_dir, &rewind)?;
            Some(restored)
        }
        None => None,
    };
    let stepped = session.train(progress, resumed)?;
    session.finish(stepped)
}

/// The outcome of the run in `run_dir` if it has finished (its `summary.json` is written and
/// its final checkpoint is there), so that a job killed after its training goes on with what
/// follows instead of training again.
pub fn finished_run(run_dir: &Path) -> Result<Option<RunOutcome>> {
    let path = run_dir.join("summary.json");
    if !path.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    let summary: Summary = serde_json::from_str(&text).map_err(|e| Error::Serde {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    let final_checkpoint = run_dir.join(&summary.checkpoint);
    if checkpoint::load(&final_checkpoint).is_err() {
        return Ok(None);
    }
    resume::remove_all(run_dir)?;
    Ok(Some(RunOutcome {
        summary,
        final_checkpoint,
    }))
}

/// The acceptance rule of the run, once the setup is known to be consistent.
fn check(setup: &RunSetup<'_>) -> Result<AcceptanceRule> {
    setup.config.validate()?;
    let sampler = &setup.config.sampler;
    let rule = AcceptanceRule::from_config(
        sampler,
        setup.config.total_steps,
        setup.acceptance.clone(),
        setup.config.coach.horizon as u32,
    );
    if sampler.rule == SamplerRule::Stratum {
        check_strata(setup.env, setup.config)?;
    }
    let scored = setup.coach.as_ref().and_then(|c| c.scores).is_some();
    if rule.needs_scores() && !scored {
        return Err(Error::InvalidConfig(format!(
            "sampler.rule = \"{}\" needs a trained CoachNet (run `coachnet experiment`, which \
             trains one in stage 1)",
            sampler.rule.name()
        )));
    }
    if rule.follows_curve() && setup.acceptance.is_none() {
        return Err(Error::InvalidConfig(format!(
            "sampler.rule = \"{}\" follows another run's acceptance rate; it runs as an arm of \
             `coachnet experiment` (experiment.arms), which reads ADV's",
            sampler.rule.name()
        )));
    }
    Ok(rule)
}

/// Training scenarios the stratum rule looks at to check that both strata occur.
const STRATA_PROBES: u64 = 4096;

/// The stratum rule needs scenarios in both strata: refuses an environment without strata, or
/// a family that gives only one of them.
pub fn check_strata(env: &EnvFactory, config: &Config) -> Result<()> {
    let rule = "sampler.rule = \"stratum\"";
    match env.hard_scenarios_among(config.seed, STRATA_PROBES) {
        None => Err(Error::InvalidConfig(format!(
            "{rule} draws the hard stratum of scenarios at sampler.hard_share, but the \
             scenarios of `{}` have no strata (turn on a family that declares a hard case: \
             scenario.terrain or scenario.init)",
            env.name()
        ))),
        Some(hard) if hard == 0 || hard == STRATA_PROBES => Err(Error::InvalidConfig(format!(
            "{rule} needs both strata, but {hard} of {STRATA_PROBES} training scenarios are \
             hard (set the family's hard share, scenario.terrain.hard_share or \
             scenario.init.hard_share, inside (0, 1))"
        ))),
        Some(_) => Ok(()),
    }
}

/// A run in progress: its App and what the loop needs besides it.
struct Session<'a> {
    config: &'a Config,
    env: &'a EnvFactory,
    run_dir: &'a Path,
    app: App,
    spec: EnvSpec,
    /// The agent's age when the run started (0 for a fresh agent).
    age_offset: u64,
    telemetry: Option<TelemetrySink>,
    evaluator: Option<Evaluator>,
    collect_after_return: Option<f64>,
    stop_after_records: Option<usize>,
    train_at_end: Option<usize>,
    /// Whether the run writes resume points.
    resumable: bool,
}

/// What the training loop measured.
struct Stepped {
    /// Training time: the loop's wall clock less checkpointing and evaluation.
    wall_seconds: f64,
    /// Checkpointing and evaluation inside the loop.
    evaluation_seconds: f64,
    /// This process's CPU time over the same intervals as `wall_seconds`; `None` where the
    /// platform does not report it, or the run resumed from a point that did not keep it.
    cpu_seconds: Option<f64>,
    /// The step at which CoachNet's collection started.
    collection_started_at: Option<u64>,
}

/// Whether the loop goes on.
enum Flow {
    Continue,
    Stop,
}

/// What the loop carries from one control step to the next.
struct LoopState {
    metrics: MetricsFile,
    episodes: EpisodeFile,
    bar: ProgressBar,
    started: Instant,
    window: EpisodeWindow,
    recent_returns: VecDeque<f64>,
    last_return: Option<f64>,
    records_at_start: Option<u64>,
    collection_started_at: Option<u64>,
    /// Checkpoint writing and evaluation inside the loop: not training, not in `wall_seconds`.
    paused: Duration,
    /// Time spent before the run resumed (training and pauses), carried into its figures.
    carried: Duration,
    /// This process's CPU time when the loop started.
    cpu_started: Option<Duration>,
    /// CPU time of this process's checkpointing and evaluation inside the loop.
    cpu_paused: Duration,
    /// Training CPU time before the run resumed (`None`: that part was not measured).
    cpu_carried: Option<Duration>,
    next_checkpoint: u64,
    /// Where the last steps-per-second figure was taken: time and total env steps.
    sps_mark: (Instant, u64),
    /// `StepCounters`' verdicts and rejections when the window last took them: a window counts
    /// the verdicts given in it, when they are given, not when their episodes end.
    verdicts_mark: (u64, u64),
}

impl<'a> Session<'a> {
    /// Builds the App: the environment, the pipeline with the run's rule and seeds, the agent
    /// (fresh or continued), CoachNet and telemetry when set up.
    fn build(setup: RunSetup<'a>, rule: AcceptanceRule) -> Result<Self> {
        let RunSetup {
            config,
            env,
            run_dir,
            options: _,
            resume,
            coach,
            evaluate_checkpoints,
            telemetry,
            acceptance: _,
        } = setup;
        let age_offset = resume.map_or(0, |c| c.manifest.age);
        let pipeline = CoachNetPlugin {
            settings: PipelineSettings {
                n_envs: config.n_envs,
                prefix_len: config.sampler.prefix_len as u32,
                judge_seed: splitmix64(config.seed ^ 0x1d9e),
                physics: PhysicsSettings::from_config(&config.physics),
            },
            scenarios: match config.sampler.rule {
                SamplerRule::Plr => ScenarioSource::Prioritized {
                    run_seed: config.seed,
                    sampler: Box::new(LevelSampler::new(
                        config.plr.clone(),
                        splitmix64(config.seed ^ 0x9e7e),
                    )),
                },
                SamplerRule::Stratum => ScenarioSource::Stratified {
                    run_seed: config.seed,
                    hard_share: config.sampler.hard_share,
                },
                _ => ScenarioSource::Training {
                    run_seed: config.seed,
                },
            },
            rule,
        };
        let (stop_after_records, collect_after_return, train_at_end) =
            coach.as_ref().map_or((None, None, None), |c| {
                (c.stop_after_records, c.collect_after_return, c.train_at_end)
            });
        let mut spec_out: Option<EnvSpec> = None;
        let app = build_app(env, pipeline, |app, spec| {
            spec_out = Some(spec.clone());
            let agent = match resume {
                Some(checkpoint) => {
                    // The weights, optimiser state, normalisers and generators continue; the
                    // hyperparameters and the step budget (for annealing) are this run's.
                    let mut agent = checkpoint.to_agent(spec, config.n_envs, AgentMode::Train)?;
                    agent.continue_under(config);
                    agent
                }
                None => AgentState::new(config, spec, AgentMode::Train)?,
            };
            add_agent(app, agent);
            if let Some(setup) = coach {
                if config.coach.label_action == LabelAction::Mean {
                    app.init_resource::<PendingLabels>();
                }
                add_coach(
                    app,
                    setup.coach,
                    CoachSettings {
                        age_offset,
                        ..setup.settings
                    },
                    setup.scores,
                );
            }
            if let Some(sink) = &telemetry {
                app.add_plugins(TelemetryPlugin {
                    telemetry: Telemetry::new(
                        sink.rec.clone(),
                        config.telemetry.clone(),
                        config.sampler.prefix_len,
                        &sink.root,
                        age_offset,
                    ),
                });
            }
            Ok(())
        })?;
        Ok(Session {
            config,
            env,
            run_dir,
            app,
            spec: spec_out.expect("build_app calls the setup"),
            age_offset,
            telemetry,
            evaluator: evaluate_checkpoints.map(|episodes| Evaluator {
                episodes,
                path: run_dir.join("evaluations.jsonl"),
                last: None,
            }),
            collect_after_return,
            stop_after_records,
            train_at_end,
            resumable: resume::supported(config),
        })
    }

    /// Puts the run back at its resume point; returns the driver's state there.
    fn restore(&mut self, point: ResumePoint) -> Result<DriverPoint> {
        let driver = resume::restore(&mut self.app, point, &self.spec, self.config)?;
        // Resimulation stepped the App; the stage totals are the interrupted run's.
        self.app
            .world_mut()
            .resource_mut::<StageClock>()
            .continue_from(driver.stage_seconds);
        if let Some(evaluator) = &mut self.evaluator {
            evaluator.last.clone_from(&driver.last_evaluation);
        }
        Ok(driver)
    }

    /// Writes a resume point at the current step, when the run can resume.
    fn save_resume_point(&mut self, state: &LoopState) -> Result<bool> {
        // Before the first control step the instances have not been spawned and nothing has
        // happened that a resume could keep: such a run starts again from its beginning.
        let stepped = self
            .app
            .world()
            .get_resource::<StepCounters>()
            .is_some_and(|c| c.env_steps_total > 0);
        if !self.resumable || !stepped {
            return Ok(false);
        }
        let length = |name: &str| std::fs::metadata(self.run_dir.join(name)).map_or(0, |m| m.len());
        let driver = DriverPoint {
            window: state.window.clone(),
            recent_returns: state.recent_returns.clone(),
            last_return: state.last_return,
            records_at_start: state.records_at_start,
            collection_started_at: state.collection_started_at,
            next_checkpoint: state.next_checkpoint,
            metrics_bytes: length("metrics.jsonl"),
            evaluations_bytes: length("evaluations.jsonl"),
            episodes_bytes: length(EPISODES_FILE),
            last_evaluation: self.evaluator.as_ref().and_then(|e| e.last.clone()),
            training_seconds: state.training_time().as_secs_f64(),
            paused_seconds: state.paused.as_secs_f64(),
            training_cpu_seconds: state.training_cpu_time().map(|t| t.as_secs_f64()),
            stage_seconds: self.app.world().resource::<StageClock>().seconds(),
        };
        resume::save(
            &mut self.app,
            self.run_dir,
            &self.spec,
            self.config,
            self.age_offset,
            driver,
        )?;
        Ok(true)
    }

    /// Saves a checkpoint at the current step (see [`save_checkpoint`]).
    fn checkpoint(&mut self, content: CoachContent) -> Result<PathBuf> {
        save_checkpoint(
            &mut self.app,
            self.run_dir,
            &self.spec,
            self.config,
            self.age_offset,
            content,
        )
    }

    /// Saves a checkpoint and evaluates it when checkpoints are evaluated.
    fn checkpoint_and_evaluate(&mut self) -> Result<PathBuf> {
        let dir = self.checkpoint(CoachContent::Models)?;
        if let Some(evaluator) = &mut self.evaluator {
            evaluator.evaluate(self.env, &dir, self.config, self.age_offset)?;
        }
        Ok(dir)
    }

    /// Steps the App until the budget is spent (or stage 1 has collected its episodes),
    /// writing `metrics.jsonl` and the periodic checkpoints on the way.
    fn train(&mut self, progress: bool, resumed: Option<DriverPoint>) -> Result<Stepped> {
        let config = self.config;
        let metrics_path = self.run_dir.join("metrics.jsonl");
        let metrics = if resumed.is_some() {
            MetricsFile::append(&metrics_path)?
        } else {
            MetricsFile::create(&metrics_path)?
        };
        let episodes = EpisodeFile::open(&self.run_dir.join(EPISODES_FILE), resumed.is_some())?;
        let bar = if progress {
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
        if self.evaluator.is_some() && resumed.is_none() {
            // The starting point, for the evaluation curve.
            self.checkpoint_and_evaluate()?;
        }
        let first_checkpoint = if config.checkpoint.every_steps > 0 {
            config.checkpoint.every_steps
        } else {
            u64::MAX
        };
        let driver = resumed.unwrap_or(DriverPoint {
            next_checkpoint: first_checkpoint,
            training_cpu_seconds: Some(0.0),
            ..DriverPoint::default()
        });
        let counters = self.app.world().resource::<StepCounters>();
        let (steps_now, verdicts_mark) = (
            counters.env_steps_total,
            (counters.verdicts, counters.episodes_rejected),
        );
        let paused = Duration::from_secs_f64(driver.paused_seconds);
        let mut state = LoopState {
            metrics,
            episodes,
            bar,
            started: Instant::now(),
            window: driver.window,
            recent_returns: driver.recent_returns,
            last_return: driver.last_return,
            records_at_start: driver.records_at_start,
            collection_started_at: driver.collection_started_at,
            paused,
            carried: Duration::from_secs_f64(driver.training_seconds) + paused,
            cpu_started: process_cpu_time(),
            cpu_paused: Duration::ZERO,
            cpu_carried: driver.training_cpu_seconds.map(Duration::from_secs_f64),
            next_checkpoint: driver.next_checkpoint,
            sps_mark: (Instant::now(), steps_now),
            verdicts_mark,
        };
        loop {
            let counters = *self.app.world().resource::<StepCounters>();
            if counters.env_steps_total >= config.total_steps {
                break;
            }
            if interrupt::requested() {
                state.bar.finish_and_clear();
                let saved = self.save_resume_point(&state)?;
                return Err(Error::Interrupted(format!(
                    "at {} of {} environment steps of {}{}",
                    counters.env_steps_total,
                    config.total_steps,
                    self.run_dir.display(),
                    if saved {
                        " (a resume point was written there)"
                    } else if counters.env_steps_total == 0 {
                        " (before its first step: it starts again from its beginning)"
                    } else {
                        ""
                    }
                )));
            }
            if let Flow::Stop = self.step(&mut state)? {
                break;
            }
        }
        let wall_seconds = state.training_time().as_secs_f64();
        let cpu_seconds = state.training_cpu_time().map(|t| t.as_secs_f64());
        state.bar.finish_and_clear();
        Ok(Stepped {
            wall_seconds,
            evaluation_seconds: state.paused.as_secs_f64(),
            cpu_seconds,
            collection_started_at: state.collection_started_at,
        })
    }

    /// One control step (`app.update()`: Act to Learn), then what the driver does with it:
    /// episode figures, the start of CoachNet's collection, a learner fault, the metrics lines
    /// of the updates that ran, and a periodic checkpoint.
    fn step(&mut self, state: &mut LoopState) -> Result<Flow> {
        self.app.update();
        // Before anything reads the store or writes a point: none waits past its step.
        mean_labels::label_pending(
            &mut self.app,
            self.env,
            PhysicsSettings::from_config(&self.config.physics),
        )?;
        let world = self.app.world_mut();
        let env_steps = world.resource::<StepCounters>().env_steps_total;
        let finished = std::mem::take(&mut world.resource_mut::<EpisodeLog>().finished);
        for episode in &finished {
            state
                .episodes
                .write(&EpisodeRecord::of(episode, env_steps, self.age_offset))?;
        }
        if !finished.is_empty() {
            state.episodes.flush()?;
        }
        for episode in finished {
            if episode.end != EpisodeEnd::Rejected {
                state.recent_returns.push_back(episode.episode_return);
                if state.recent_returns.len() > 100 {
                    state.recent_returns.pop_front();
                }
            }
            state.window.add(&episode);
        }
        let counters = world.resource::<StepCounters>();
        let now = (counters.verdicts, counters.episodes_rejected);
        state.window.verdicts += now.0 - state.verdicts_mark.0;
        state.window.rejected += now.1 - state.verdicts_mark.1;
        state.verdicts_mark = now;
        if let Some(log) = world.get_resource_mut::<CoachLog>() {
            let log = log.into_inner();
            state.window.scores.append(&mut log.scores);
            state.window.finetunes.append(&mut log.finetunes);
            state.window.stored += std::mem::take(&mut log.stored);
        }
        if let Some(threshold) = self.collect_after_return
            && state.recent_returns.len() == 100
            && state.recent_returns.iter().sum::<f64>() / 100.0 >= threshold
            && let Some(mut settings) = world.get_resource_mut::<CoachSettings>()
            && !settings.collect
        {
            settings.collect = true;
            state.collection_started_at = Some(world.resource::<StepCounters>().env_steps_total);
            // The agent version at which collection starts, for CoachNet's evaluation.
            let pause = PauseMark::now();
            self.checkpoint(CoachContent::Models)?;
            state.pause_since(pause);
            return Ok(Flow::Continue);
        }
        if let Some(fault) = world.resource::<LearnerFault>().0.clone() {
            return Err(Error::NonFinite(format!("learner stopped: {fault}")));
        }
        let records: Vec<UpdateRecord> = world
            .resource_mut::<UpdateLog>()
            .records
            .drain(..)
            .collect();
        let counters = *world.resource::<StepCounters>();
        let mu = world.resource::<Sampler>().mu();
        let stored = world
            .get_resource_mut::<CoachResource>()
            .map(|mut c| c.coach().dataset.inserted);
        for record in records {
            self.write_metrics(state, &record, &counters, mu, stored)?;
        }
        state
            .bar
            .set_position(counters.env_steps_total.min(self.config.total_steps));
        let checkpointed = counters.env_steps_total >= state.next_checkpoint;
        if checkpointed {
            let pause = PauseMark::now();
            self.checkpoint_and_evaluate()?;
            state.pause_since(pause);
            state.next_checkpoint += self.config.checkpoint.every_steps;
        }
        if let (Some(limit), Some(stored)) = (self.stop_after_records, stored) {
            let start = *state.records_at_start.get_or_insert(stored);
            if stored - start >= limit as u64 {
                return Ok(Flow::Stop);
            }
        }
        if checkpointed && counters.env_steps_total < self.config.total_steps {
            // Last, so that the run resumes exactly where the next step begins.
            let pause = PauseMark::now();
            self.save_resume_point(state)?;
            state.pause_since(pause);
        }
        Ok(Flow::Continue)
    }

    /// One line of `metrics.jsonl` for an update, to the file, to Rerun and to the progress
    /// bar; the episode window starts afresh.
    fn write_metrics(
        &self,
        state: &mut LoopState,
        record: &UpdateRecord,
        counters: &StepCounters,
        mu: f32,
        stored: Option<u64>,
    ) -> Result<()> {
        let (t0, s0) = state.sps_mark;
        let dt = t0.elapsed().as_secs_f64().max(1e-9);
        let sps = (counters.env_steps_total - s0) as f64 / dt;
        state.sps_mark = (Instant::now(), counters.env_steps_total);
        let levels = self
            .app
            .world()
            .resource::<ScenarioSource>()
            .level_sampler_ref();
        let line = metrics_line(
            record,
            counters,
            &state.window,
            mu,
            stored,
            levels,
            (sps, (state.started.elapsed() + state.carried).as_secs_f64()),
        );
        state.metrics.write_line(&line)?;
        if let (Some(sink), Ok(Value::Object(map))) =
            (&self.telemetry, serde_json::from_str::<Value>(&line))
        {
            log_metrics(&sink.rec, &sink.root, self.age_offset, &map);
        }
        if let Value::Number(r) = mean(&state.window.returns) {
            state.last_return = r.as_f64();
        }
        state.bar.set_message(format!(
            "| return {} | {:.0} steps/s",
            state
                .last_return
                .map_or("-".to_string(), |r| format!("{r:.1}")),
            sps
        ));
        state.window = EpisodeWindow::default();
        Ok(())
    }

    /// The end of the run: CoachNet's training at the end (stage 1), the final checkpoint (with
    /// the episode store) and its evaluation, then the held-out evaluation and `summary.json`.
    fn finish(mut self, stepped: Stepped) -> Result<RunOutcome> {
        let config = self.config;
        if let Some(steps) = self.train_at_end
            && let Some(mut coach) = self.app.world_mut().get_resource_mut::<CoachResource>()
        {
            let coach = coach.coach();
            for kind in [CoachKind::Wsp, CoachKind::Mlp] {
                coach.train(kind, steps)?;
            }
        }
        let final_dir = final_checkpoint(
            &mut self.app,
            self.run_dir,
            &self.spec,
            config,
            self.age_offset,
        )?;
        let counters = *self.app.world().resource::<StepCounters>();
        if let Some(evaluator) = &mut self.evaluator
            && !evaluator.has(counters.env_steps_total)
        {
            evaluator.evaluate(self.env, &final_dir, config, self.age_offset)?;
        }
        let evaluated = self
            .evaluator
            .as_ref()
            .and_then(|e| e.report_at(counters.env_steps_total, config.eval.episodes));
        let updates = self.app.world_mut().resource_mut::<Agent>().state().updates;
        let stage_seconds = self.app.world().resource::<StageClock>().seconds();
        let (coach_score_seconds, coach_finetune_seconds, coach_label_steps) = self
            .app
            .world()
            .get_resource::<CoachLog>()
            .map_or((0.0, 0.0, 0), |l| {
                (l.score_seconds, l.finetune_seconds, l.label_steps)
            });
        drop(self.app);

        let eval = match evaluated {
            Some(report) => report,
            None => evaluate_checkpoint(
                self.env,
                &checkpoint::load(&final_dir)?,
                config.eval.episodes,
                config.eval.seed_start,
                config.eval.n_envs,
                PhysicsSettings::from_config(&config.physics),
            )?,
        };
        let wall_seconds = stepped.wall_seconds;
        let summary = Summary {
            env: self.spec.name.clone(),
            sampler: config.sampler.rule.name().to_string(),
            seed: config.seed,
            env_steps_total: counters.env_steps_total,
            env_steps_accepted: counters.env_steps_accepted,
            episodes: counters.episodes_finished,
            episodes_rejected: counters.episodes_rejected,
            verdicts: counters.verdicts,
            env_steps_unbudgeted: counters.env_steps_unbudgeted,
            coach_label_steps,
            updates,
            wall_seconds,
            cpu_seconds: stepped.cpu_seconds,
            env_steps_per_second: counters.env_steps_total as f64 / wall_seconds.max(1e-9),
            evaluation_seconds: stepped.evaluation_seconds,
            coach_score_seconds,
            coach_finetune_seconds,
            stage_seconds,
            time_breakdown: stage_seconds.breakdown(wall_seconds),
            age: self.age_offset + counters.env_steps_total,
            collection_started_at: stepped.collection_started_at,
            checkpoint: final_dir
                .strip_prefix(self.run_dir)
                .unwrap_or(&final_dir)
                .display()
                .to_string(),
            eval,
        };
        let text = serde_json::to_string_pretty(&summary).expect("summary serialises");
        write_atomic(&self.run_dir.join("summary.json"), text.as_bytes())?;
        resume::remove_all(self.run_dir)?;
        Ok(RunOutcome {
            summary,
            final_checkpoint: final_dir,
        })
    }
}

impl LoopState {
    /// Training time so far: wall clock (with the time before a resume) less pauses.
    fn training_time(&self) -> Duration {
        (self.started.elapsed() + self.carried).saturating_sub(self.paused)
    }

    /// Training CPU time so far: this process's since the loop started, less its pauses, plus
    /// what a resumed run carried.
    fn training_cpu_time(&self) -> Option<Duration> {
        let spent = process_cpu_time()?.saturating_sub(self.cpu_started?);
        Some((spent + self.cpu_carried?).saturating_sub(self.cpu_paused))
    }

    /// Counts the time since `pause` as checkpointing, not training, for the wall time, the CPU
    /// time and the next steps-per-second figure.
    fn pause_since(&mut self, pause: PauseMark) {
        let paused = pause.wall.elapsed();
        self.sps_mark.0 += paused;
        self.paused += paused;
        if let (Some(before), Some(now)) = (pause.cpu, process_cpu_time()) {
            self.cpu_paused += now.saturating_sub(before);
        }
    }
}

/// When a pause of the training clock (a checkpoint, an evaluation) began, on both clocks.
#[derive(Debug, Clone, Copy)]
struct PauseMark {
    wall: Instant,
    cpu: Option<Duration>,
}

impl PauseMark {
    fn now() -> Self {
        Self {
            wall: Instant::now(),
            cpu: process_cpu_time(),
        }
    }
}
