//! The paper's experiment, one command: per training seed, stage 1 (PPO until the return
//! threshold, collecting CoachNet's data, then training both predictors), CoachNet's quality on
//! held-out seeds (Table 1), then from the same stage-1 checkpoint stage 2 twice with an equal
//! step budget, once with vanilla Monte Carlo sampling and once with adversarial sampling. Every
//! stage-2 checkpoint is evaluated on held-out seeds. Finally the report.
//!
//! ```text
//! <out>/seed-<s>/stage1/   an ordinary run directory (its final checkpoint holds CoachNet)
//! <out>/seed-<s>/coach_eval.json, coach_eval.md
//! <out>/seed-<s>/vmc/      run directory, with evaluations.jsonl
//! <out>/seed-<s>/adv/      run directory, with evaluations.jsonl
//! <out>/report/            plots, report.md, summary.json
//! ```

use std::path::{Path, PathBuf};

use crate::checkpoint;
use crate::coach::metrics::{ScoredEpisodes, to_markdown};
use crate::coach::predictor::Coach;
use crate::coach_ecs::state::{CoachSettings, FinetuneSchedule, ScoreSource};
use crate::coach_eval::score_episodes;
use crate::config::{Config, SamplerRule};
use crate::env::{EnvSpec, PhysicsSettings};
use crate::envs::factory::EnvFactory;
use crate::error::{Error, Result};
use crate::report::{SeedRuns, write_report};
use crate::run_dir::{create_run_dir, read_jsonl, write_atomic};
use crate::telemetry::log::log_coach_quality;
use crate::telemetry::stream::TelemetrySink;
use crate::train::{CoachSetup, RunSetup, TrainOptions, run};

/// The spec of an environment (built in a throw-away App).
pub fn env_spec(env: &EnvFactory) -> Result<EnvSpec> {
    let mut app = bevy::app::App::new();
    env.install(&mut app);
    app.world()
        .get_resource::<EnvSpec>()
        .cloned()
        .ok_or_else(|| {
            Error::InvalidConfig(format!("environment `{}` inserts no EnvSpec", env.name()))
        })
}

/// Seeds of the coach evaluation: held out from training and from the per-checkpoint
/// evaluation (which uses `eval.seed_start ..`).
pub fn coach_eval_seeds(config: &Config) -> Vec<u64> {
    let start = config.eval.seed_start + 500_000;
    (start..start + config.experiment.coach_eval_episodes as u64).collect()
}

/// The stage-1 checkpoints from the start of data collection on: the first, the middle and the
/// last (fewer if there are fewer).
fn collection_checkpoints(stage1: &Path, started: Option<u64>) -> Result<Vec<PathBuf>> {
    let dir = stage1.join("checkpoints");
    let mut steps: Vec<u64> = std::fs::read_dir(&dir)
        .map_err(|e| Error::io(&dir, e))?
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse().ok())
        .filter(|&s| started.is_none_or(|start| s >= start))
        .collect();
    steps.sort_unstable();
    if steps.is_empty() {
        return Err(Error::checkpoint(
            &dir,
            "holds no checkpoint from the collection",
        ));
    }
    let mut picked = vec![steps[0], steps[steps.len() / 2], steps[steps.len() - 1]];
    picked.dedup();
    Ok(picked
        .into_iter()
        .map(|s| dir.join(s.to_string()))
        .collect())
}

/// The mean episode return of a run's last metrics line, if any episode finished in it.
fn last_training_return(run_dir: &Path) -> Result<Option<f64>> {
    let lines: Vec<serde_json::Value> = read_jsonl(&run_dir.join("metrics.jsonl"))?;
    Ok(lines
        .last()
        .and_then(|line| line["charts/episode_return"].as_f64()))
}

/// The entity-path prefix of one run of an experiment in its Rerun recording.
pub fn telemetry_root(seed: u64, stage: &str) -> String {
    format!("seed-{seed}/{stage}/")
}

/// Every run's entity-path prefix in an experiment over `seeds`, in the order they run.
pub fn telemetry_roots(seeds: &[u64]) -> Vec<String> {
    seeds
        .iter()
        .flat_map(|&seed| ["stage1", "vmc", "adv"].map(|stage| telemetry_root(seed, stage)))
        .collect()
}

/// Runs the whole experiment into `out` (which must be new or empty).
pub fn run_experiment(
    config: &Config,
    env: &EnvFactory,
    seeds: &[u64],
    out: &Path,
    options: &TrainOptions,
    telemetry: Option<&rerun::RecordingStream>,
) -> Result<Vec<SeedRuns>> {
    config.validate()?;
    if seeds.is_empty() {
        return Err(Error::InvalidConfig(
            "--seeds must name at least one seed".into(),
        ));
    }
    let mut seen = std::collections::HashSet::new();
    if let Some(repeated) = seeds.iter().find(|&&seed| !seen.insert(seed)) {
        return Err(Error::InvalidConfig(format!(
            "training seed {repeated} is listed twice; each training seed is one run of every \
             stage, so list each once"
        )));
    }
    create_run_dir(out)?;
    write_atomic(&out.join("config.toml"), config.to_toml().as_bytes())?;
    let spec = env_spec(env)?;
    let kind = config.coach.model;
    let mut results = Vec::new();
    for &seed in seeds {
        let dir = out.join(format!("seed-{seed}"));
        std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        let sink = |stage: &str| {
            telemetry.map(|rec| TelemetrySink {
                rec: rec.clone(),
                root: telemetry_root(seed, stage),
            })
        };

        // Stage 1: PPO (VMC) until the threshold, then collect, then train CoachNet.
        let mut stage1 = config.clone();
        stage1.seed = seed;
        stage1.total_steps = config.experiment.stage1_max_steps;
        stage1.sampler.rule = SamplerRule::Vmc;
        stage1.checkpoint.every_steps = config.experiment.checkpoint_every;
        let stage1_dir = dir.join("stage1");
        let coach = Coach::new(
            &config.coach,
            spec.observation_dim,
            config.sampler.prefix_len,
            seed,
        )?;
        let outcome = run(RunSetup {
            config: &stage1,
            env,
            run_dir: &stage1_dir,
            options: options.clone(),
            resume: None,
            coach: Some(CoachSetup {
                coach,
                settings: CoachSettings {
                    age_offset: 0,
                    age_frozen: false,
                    phi_scale: config.coach.phi_scale,
                    collect: false,
                    finetune: None,
                },
                scores: None,
                collect_after_return: Some(config.coach.collect_after_return),
                stop_after_records: Some(config.coach.stage1_episodes),
                train_at_end: Some(config.coach.train_steps),
            }),
            evaluate_checkpoints: None,
            telemetry: sink("stage1"),
        })?;
        let stage1_checkpoint = checkpoint::load(&outcome.final_checkpoint)?;
        let coach = stage1_checkpoint.to_coach(seed)?;
        let records = coach.dataset.len();
        let failures = coach.dataset.failures();
        if records == 0 {
            let threshold = config.coach.collect_after_return;
            let budget = config.experiment.stage1_max_steps;
            let finished = outcome.summary.episodes - outcome.summary.episodes_rejected;
            let why = if finished < 100 {
                format!(
                    "only {finished} episodes finished within experiment.stage1_max_steps = \
                     {budget} steps, and collection waits for the mean return of the last 100 \
                     to reach coach.collect_after_return = {threshold}; raise \
                     experiment.stage1_max_steps"
                )
            } else {
                let last = last_training_return(&stage1_dir)?
                    .map_or("none".to_string(), |r| format!("{r:.1}"));
                format!(
                    "the mean return of the last 100 training episodes never reached \
                     coach.collect_after_return = {threshold} within \
                     experiment.stage1_max_steps = {budget} steps (the last update's episodes \
                     returned {last} on average); lower coach.collect_after_return or raise \
                     experiment.stage1_max_steps"
                )
            };
            return Err(Error::InvalidConfig(format!(
                "seed {seed}: stage 1 collected no episode for CoachNet: {why}"
            )));
        }
        let asked = config.coach.stage1_episodes.min(config.coach.capacity);
        if records < asked {
            eprintln!(
                "warning: seed {seed}: stage 1 reached its cap of experiment.stage1_max_steps = \
                 {} steps with {records} of the {asked} episodes coach.stage1_episodes asks for; \
                 CoachNet is trained on those",
                config.experiment.stage1_max_steps
            );
        }
        eprintln!(
            "seed {seed}: stage 1 done at {} steps; CoachNet trained on {records} episodes ({failures} failed within H)",
            outcome.summary.env_steps_total
        );

        // Table 1 on held-out seeds, over the agent versions CoachNet was trained on: the
        // checkpoints from the start of collection to the end of stage 1 (first, middle, last),
        // a third of the seeds each.
        let versions = collection_checkpoints(&stage1_dir, outcome.summary.collection_started_at)?;
        let seeds_all = coach_eval_seeds(config);
        let share = seeds_all.len().div_ceil(versions.len());
        let mut pooled = ScoredEpisodes::default();
        let mut per_version = Vec::new();
        for (version, seeds) in versions.iter().zip(seeds_all.chunks(share)) {
            let agent = checkpoint::load(version)?;
            let scored = score_episodes(
                env,
                &agent,
                &stage1_checkpoint,
                seeds,
                config.eval.n_envs,
                PhysicsSettings::from_config(&config.physics),
            )?;
            per_version.push(serde_json::json!({
                "checkpoint": version.display().to_string(),
                "age": agent.manifest.age,
                "report": scored.report(config.coach.horizon),
            }));
            pooled.extend(scored);
        }
        let report = pooled.report(config.coach.horizon);
        write_atomic(
            &dir.join("coach_eval.json"),
            serde_json::to_string_pretty(&serde_json::json!({
                "pooled": report,
                "versions": per_version,
            }))
            .expect("report serialises")
            .as_bytes(),
        )?;
        write_atomic(&dir.join("coach_eval.md"), to_markdown(&report).as_bytes())?;
        if let Some(sink) = sink("stage1") {
            log_coach_quality(&sink.rec, &sink.root, outcome.summary.age, &report);
        }

        // Stage 2, twice from the same checkpoint with the same budget.
        let mut stage2 = config.clone();
        stage2.seed = seed;
        stage2.total_steps = config.experiment.stage2_steps;
        stage2.ppo.learning_rate = config.experiment.stage2_learning_rate;
        stage2.checkpoint.every_steps = config.experiment.checkpoint_every;
        let mut vmc = stage2.clone();
        vmc.sampler.rule = SamplerRule::Vmc;
        let vmc_dir = dir.join("vmc");
        run(RunSetup {
            config: &vmc,
            env,
            run_dir: &vmc_dir,
            options: options.clone(),
            resume: Some(&stage1_checkpoint),
            coach: None,
            evaluate_checkpoints: Some(config.experiment.eval_episodes),
            telemetry: sink("vmc"),
        })?;
        let mut adv = stage2;
        adv.sampler.rule = SamplerRule::Coachnet;
        let adv_dir = dir.join("adv");
        run(RunSetup {
            config: &adv,
            env,
            run_dir: &adv_dir,
            options: options.clone(),
            resume: Some(&stage1_checkpoint),
            coach: Some(CoachSetup {
                coach,
                settings: CoachSettings {
                    age_offset: 0,
                    age_frozen: false,
                    phi_scale: config.coach.phi_scale,
                    collect: true,
                    finetune: Some(FinetuneSchedule {
                        kind,
                        every: config.coach.finetune_every,
                        steps: config.coach.finetune_steps,
                        budget: adv.total_steps,
                    }),
                },
                scores: Some(ScoreSource::Coach(kind)),
                collect_after_return: None,
                stop_after_records: None,
                train_at_end: None,
            }),
            evaluate_checkpoints: Some(config.experiment.eval_episodes),
            telemetry: sink("adv"),
        })?;
        results.push(SeedRuns {
            seed,
            stage1: stage1_dir,
            vmc: vmc_dir,
            adv: adv_dir,
            coach_eval: report,
        });
    }
    write_report(config, out, &results)?;
    Ok(results)
}
