//! Adversarial sampling with a stub predictor: rejection, accounting, and equality with VMC.

use bevy::prelude::*;
use coachnet::agent::state::{Agent, AgentMode, AgentState};
use coachnet::app::{add_agent, add_coach, build_app};
use coachnet::coach::predictor::Coach;
use coachnet::coach_ecs::state::ScoreSource;
use coachnet::config::Config;
use coachnet::episode::{
    Episode, EpisodeEnd, EpisodeLog, EpisodeVerdict, PipelineSettings, ScenarioSource, StepCounters,
};
use coachnet::pipeline::plugin::CoachNetPlugin;
use coachnet::registry::builtin;
use coachnet::sampler::AcceptanceRule;
use coachnet::train::{RunSetup, TrainOptions, WALL_CLOCK_KEYS, run};
use serde_json::Value;

use crate::support::{coach_settings, coach_setup, instances, read_json, temp_dir};

fn adversarial_config(mu0: f32) -> Config {
    Config::resolve(
        "smoke",
        &[
            "sampler.rule=coachnet".into(),
            format!("sampler.mu0={mu0}"),
            "sampler.mu_schedule=constant".into(),
        ],
    )
    .unwrap()
}

/// f = 0 with mu = 0.02: p = 0.02, so nearly every episode is rejected after its prefix, its
/// instance restarts at once, and none of the rejected steps reaches the rollout.
#[test]
fn a_predictor_that_says_never_fails_rejects_nearly_everything() {
    let config = adversarial_config(0.02);
    let rule = AcceptanceRule::from_config(
        &config.sampler,
        config.total_steps,
        None,
        config.coach.horizon as u32,
    );
    let pipeline = CoachNetPlugin {
        settings: PipelineSettings {
            n_envs: config.n_envs,
            prefix_len: config.sampler.prefix_len as u32,
            judge_seed: 5,
            physics: coachnet::env::PhysicsSettings::from_config(&config.physics),
        },
        scenarios: ScenarioSource::Training { run_seed: 5 },
        rule,
    };
    let mut app = build_app(&builtin("cartpole").unwrap(), pipeline, |app, spec| {
        add_agent(app, AgentState::new(&config, spec, AgentMode::Train)?);
        add_coach(
            app,
            Coach::new(&config.coach, spec.observation_dim, 5, 1)?,
            coach_settings(false),
            Some(ScoreSource::Constant(0.0)),
        );
        Ok(())
    })
    .unwrap();
    app.update();
    let entities = instances(&mut app);
    let mut cursor = app
        .world_mut()
        .resource_mut::<Messages<EpisodeVerdict>>()
        .get_cursor();
    let mut verdicts = Vec::new();
    let mut restarts = 0;
    for _ in 0..3000 {
        let before: Vec<u64> = entities
            .iter()
            .map(|&e| app.world().get::<Episode>(e).unwrap().counter)
            .collect();
        app.update();
        let messages = app.world().resource::<Messages<EpisodeVerdict>>();
        let fresh: Vec<EpisodeVerdict> = cursor.read(messages).cloned().collect();
        for v in fresh.iter().filter(|v| !v.accepted) {
            // The rejected instance is already on its next episode, at step 0.
            let episode = app.world().get::<Episode>(v.entity).unwrap();
            assert_eq!(episode.counter, before[v.instance] + 1);
            assert_eq!(episode.step, 0);
            restarts += 1;
        }
        verdicts.extend(fresh);
    }
    let prefix_verdicts: Vec<_> = verdicts
        .iter()
        .filter(|v| v.failure_probability.is_some())
        .collect();
    let rejected = prefix_verdicts.iter().filter(|v| !v.accepted).count();
    assert!(
        prefix_verdicts.len() > 1000,
        "{} verdicts",
        prefix_verdicts.len()
    );
    assert!(
        prefix_verdicts
            .iter()
            .all(|v| (v.acceptance_probability - 0.02).abs() < 1e-6)
    );
    let share = rejected as f64 / prefix_verdicts.len() as f64;
    assert!(share > 0.95, "rejected share {share}");
    assert_eq!(restarts, rejected);
    let counters = *app.world().resource::<StepCounters>();
    assert_eq!(counters.episodes_rejected as usize, rejected);
    let committed = app.world_mut().resource_mut::<Agent>().state().committed;
    // Every transition in the rollout belongs to an accepted episode, and only those.
    assert_eq!(committed, counters.env_steps_accepted);
    assert!(
        counters.env_steps_accepted * 10 < counters.env_steps_total,
        "{counters:?}"
    );
    // Rejected episodes are logged as such, each after exactly l steps.
    let log = &app.world().resource::<EpisodeLog>().finished;
    assert!(
        log.iter()
            .filter(|e| e.end == EpisodeEnd::Rejected)
            .all(|e| e.length == 5)
    );
}

fn strip(value: Value, extra: &[&str]) -> Value {
    let mut value = value;
    if let Value::Object(map) = &mut value {
        for key in WALL_CLOCK_KEYS.iter().chain(extra) {
            map.remove(*key);
        }
        map.retain(|k, _| !k.starts_with("coach/"));
    }
    value
}

fn lines(path: &std::path::Path, extra: &[&str]) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| strip(serde_json::from_str(l).unwrap(), extra))
        .collect()
}

/// f = 1: p = min(1 + mu, 1) = 1, so every episode is accepted and the run is exactly the VMC
/// run of the same seed.
#[test]
fn a_predictor_that_says_always_fails_matches_vmc_exactly() {
    let env = builtin("cartpole").unwrap();
    let vmc_config = Config::resolve("smoke", &[]).unwrap();
    let vmc_dir = temp_dir("vmc-equal");
    run(RunSetup {
        acceptance: None,
        config: &vmc_config,
        env: &env,
        run_dir: &vmc_dir,
        options: TrainOptions::default(),
        resume: None,
        coach: None,
        evaluate_checkpoints: None,
        telemetry: None,
    })
    .unwrap();
    let adv_config = adversarial_config(0.05);
    let adv_dir = temp_dir("adv-equal");
    run(RunSetup {
        acceptance: None,
        config: &adv_config,
        env: &env,
        run_dir: &adv_dir,
        options: TrainOptions::default(),
        resume: None,
        coach: Some(coach_setup(
            Coach::new(&adv_config.coach, 4, 5, 1).unwrap(),
            coach_settings(false),
            Some(ScoreSource::Constant(1.0)),
        )),
        evaluate_checkpoints: None,
        telemetry: None,
    })
    .unwrap();
    let ignore = ["sampler/mu", "sampler/mean_f"];
    let vmc = lines(&vmc_dir.join("metrics.jsonl"), &ignore);
    let adv = lines(&adv_dir.join("metrics.jsonl"), &ignore);
    assert!(!vmc.is_empty());
    assert_eq!(vmc, adv);
    let summary = |dir: &std::path::Path| strip(read_json(&dir.join("summary.json")), &["sampler"]);
    assert_eq!(summary(&vmc_dir), summary(&adv_dir));
}
