//! CoachNet's labels from the mean action (`coach.label_action = "mean"`): each record is
//! labelled by the deterministic policy's rollout of its scenario for `H` steps, and those
//! rollouts leave the training run itself as it was.

use coachnet::agent::state::{AgentMode, AgentState};
use coachnet::app::{add_agent, add_coach, build_app};
use coachnet::coach::dataset::EpisodeRecord;
use coachnet::coach::predictor::Coach;
use coachnet::coach_ecs::state::{CoachLog, CoachResource, PendingLabels};
use coachnet::config::Config;
use coachnet::env::PhysicsSettings;
use coachnet::episode::ScenarioSource;
use coachnet::eval::evaluate;
use coachnet::registry::builtin;
use coachnet::train::mean_labels::label_pending;
use coachnet::train::{RunSetup, TrainOptions, WALL_CLOCK_KEYS, run};
use serde_json::Value;

use crate::jobs::wait_for;
use crate::support::{
    coach_settings, coach_setup, pipeline, read_json, run_metrics, smoke_experiment_args, spawn,
    succeeds, temp_dir,
};

/// Queued records come out of the queue labelled as the full-length held-out evaluation of their
/// seeds says (failed: terminated within `H`), whatever label they went in with, in their order,
/// with the rollouts' steps counted apart.
#[test]
fn a_record_is_labelled_by_the_mean_action_rollout_of_its_scenario() {
    let config = Config::resolve("smoke", &["coach.horizon=30".into()]).unwrap();
    let horizon = config.coach.horizon;
    let env = builtin("cartpole").unwrap();
    let physics = PhysicsSettings::from_config(&config.physics);
    let mut app = build_app(
        &env,
        pipeline(2, ScenarioSource::Training { run_seed: 3 }),
        |app, spec| {
            add_agent(app, AgentState::new(&config, spec, AgentMode::Train)?);
            add_coach(
                app,
                Coach::new(&config.coach, spec.observation_dim, 5, 1)?,
                coach_settings(true),
                None,
            );
            app.init_resource::<PendingLabels>();
            Ok(())
        },
    )
    .unwrap();
    // Seed 7 twice, as a replayed level would be; the others in no particular order.
    let seeds: Vec<u64> = vec![12, 3, 7, 40, 7, 0, 25, 19, 8, 31, 2, 16];
    let state_dim = 4;
    let queued: Vec<EpisodeRecord> = seeds
        .iter()
        .enumerate()
        .map(|(k, &seed)| EpisodeRecord {
            states: vec![0.5; horizon * state_dim],
            phi: vec![0.0; horizon],
            length: horizon,
            failed: k % 2 == 0,
            serial: 0,
            seed,
        })
        .collect();
    app.world_mut().resource_mut::<PendingLabels>().0 = queued;
    assert_eq!(label_pending(&mut app, &env, physics).unwrap(), seeds.len());
    assert!(app.world().resource::<PendingLabels>().0.is_empty());
    assert_eq!(label_pending(&mut app, &env, physics).unwrap(), 0);

    let held_out = evaluate(
        &env,
        |spec, _| AgentState::new(&config, spec, AgentMode::Evaluate),
        &seeds,
        3,
        physics,
        None,
        None,
    )
    .unwrap();
    let outcome = |seed: u64| {
        let e = held_out.iter().find(|e| e.seed == seed).unwrap();
        (
            e.failed() && e.length as usize <= horizon,
            (e.length as usize).min(horizon) as u64,
        )
    };
    let stored: Vec<(u64, bool)> = app
        .world_mut()
        .resource_mut::<CoachResource>()
        .coach()
        .dataset
        .records
        .iter()
        .map(|r| (r.seed, r.failed))
        .collect();
    let expected: Vec<(u64, bool)> = seeds.iter().map(|&s| (s, outcome(s).0)).collect();
    assert_eq!(stored, expected);
    assert!(
        expected.iter().any(|e| e.1) && expected.iter().any(|e| !e.1),
        "both outcomes among the scenarios: {expected:?}"
    );
    let log = app.world().resource::<CoachLog>();
    assert_eq!(log.stored, seeds.len() as u64);
    assert_eq!(
        log.label_steps,
        seeds.iter().map(|&s| outcome(s).1).sum::<u64>()
    );
}

fn strip(mut value: Value) -> Value {
    if let Value::Object(map) = &mut value {
        for key in WALL_CLOCK_KEYS {
            map.remove(*key);
        }
    }
    value
}

/// A run that collects for CoachNet with labels from the mean action trains exactly as the same
/// run with the sampled label (the rollouts draw nothing from it), stores as many records, and
/// reports the rollouts' steps apart.
#[test]
fn labels_from_the_mean_action_leave_the_training_run_as_it_was() {
    let env = builtin("cartpole").unwrap();
    let go = |label: &str| {
        let config =
            Config::resolve("smoke", &[format!("coach.label_action=\"{label}\"")]).unwrap();
        let dir = temp_dir(&format!("labels-{label}"));
        run(RunSetup {
            acceptance: None,
            config: &config,
            env: &env,
            run_dir: &dir,
            options: TrainOptions::default(),
            resume: None,
            coach: Some(coach_setup(
                Coach::new(&config.coach, 4, config.sampler.prefix_len, 1).unwrap(),
                coach_settings(true),
                None,
            )),
            evaluate_checkpoints: None,
            telemetry: None,
        })
        .unwrap();
        (
            run_metrics(&dir),
            strip(read_json(&dir.join("summary.json"))),
        )
    };
    let (sampled_metrics, mut sampled) = go("sampled");
    let (mean_metrics, mut mean) = go("mean");
    assert!(!sampled_metrics.is_empty());
    assert_eq!(sampled_metrics, mean_metrics);
    assert!(sampled.get("coach_label_steps").is_none());
    let label_steps = mean["coach_label_steps"].as_u64().unwrap();
    let records = sampled_metrics.last().unwrap()["coach/records"]
        .as_u64()
        .unwrap();
    let episodes = mean["episodes"].as_u64().unwrap();
    assert!(records > 0);
    assert!(
        (records..=episodes * 30).contains(&label_steps),
        "{label_steps} label steps for {records} records by the last update and {episodes} \
         episodes in all, each labelled in at most H = 30 steps"
    );
    let label = mean.as_object_mut().unwrap().remove("coach_label_steps");
    assert!(label.is_some());
    sampled.as_object_mut().unwrap().remove("coach_label_steps");
    assert_eq!(sampled, mean);
}

/// Killed in stage 1 once a resume point is written, a run whose records take their labels
/// from the mean action continues to the uninterrupted run's store: its update lines and the
/// stage-1 CoachNet's Table 1, which is trained on those labels, are the same.
#[test]
fn a_killed_stage_1_with_labels_from_the_mean_action_resumes_to_the_same_store() {
    let mean = ["--set", "coach.label_action=\"mean\""];
    let whole = temp_dir("labels-whole");
    let mut args = smoke_experiment_args(&whole, &mean);
    args[4] = "1";
    succeeds(&args);
    let killed = temp_dir("labels-killed");
    let mut args = smoke_experiment_args(&killed, &mean);
    args[4] = "1";
    let mut child = spawn(&args);
    wait_for(&killed.join("seed-1/stage1/resume/state.cbor"), &mut child);
    child.kill().unwrap();
    child.wait().unwrap();
    let stderr = succeeds(&args);
    assert!(stderr.contains("seed-1/stage1: resuming at"), "{stderr}");
    let stage1 = |root: &std::path::Path| run_metrics(&root.join("seed-1/stage1"));
    assert_eq!(stage1(&killed), stage1(&whole), "update for update");
    let table1 = |root: &std::path::Path| {
        let mut table = read_json(&root.join("seed-1/coach_eval.json"));
        // The agent versions' checkpoints are named by their run directories.
        for version in table["versions"].as_array_mut().unwrap() {
            version.as_object_mut().unwrap().remove("checkpoint");
        }
        table
    };
    assert_eq!(table1(&killed), table1(&whole));
    let labelled = read_json(&whole.join("seed-1/stage1/summary.json"))["coach_label_steps"]
        .as_u64()
        .unwrap();
    assert!(labelled > 0);
}
