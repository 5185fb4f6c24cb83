//! Rerun telemetry through the training code path, decoded back with Rerun's own decoder.

use coachnet::coach::predictor::Coach;
use coachnet::coach_ecs::state::{CoachSettings, ScoreSource};
use coachnet::config::Config;
use coachnet::envs::factory::EnvFactory;
use coachnet::registry::builtin;
use coachnet::telemetry::layout::send_layout;
use coachnet::telemetry::stream::{RerunMode, TelemetrySink, open};
use coachnet::train::{CoachSetup, RunOutcome, RunSetup, TrainOptions, run};
use rerun::external::re_log_encoding::DecoderApp;
use std::collections::HashMap;

use crate::support::temp_dir;

/// Rows logged per entity path in an `.rrd` file: the recording's, and its blueprint's.
fn rows_per_entity(
    path: &std::path::Path,
) -> (HashMap<String, usize>, HashMap<String, usize>, usize) {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let (mut rows, mut blueprint_rows, mut activations) = (HashMap::new(), HashMap::new(), 0);
    for msg in DecoderApp::decode_eager(file).unwrap() {
        match msg.unwrap() {
            rerun::log::LogMsg::ArrowMsg(store, arrow) => {
                let chunk = rerun::log::Chunk::from_arrow_msg(&arrow).unwrap();
                let target = if store.kind() == rerun::StoreKind::Blueprint {
                    &mut blueprint_rows
                } else {
                    &mut rows
                };
                *target.entry(chunk.entity_path().to_string()).or_insert(0) += chunk.num_rows();
            }
            rerun::log::LogMsg::BlueprintActivationCommand(command) => {
                assert!(command.make_active && command.make_default);
                activations += 1;
            }
            rerun::log::LogMsg::SetStoreInfo(_) => {}
        }
    }
    (rows, blueprint_rows, activations)
}

/// Runs `config` on `env` with telemetry saved to an `.rrd` file, and decodes it: the outcome,
/// the recording's and the blueprint's rows per entity path, and the blueprint activations.
fn record_run(
    config: &Config,
    env: &EnvFactory,
    coach: Option<CoachSetup>,
    tag: &str,
) -> (
    RunOutcome,
    HashMap<String, usize>,
    HashMap<String, usize>,
    usize,
) {
    let dir = temp_dir(&format!("{tag}-run"));
    let rrd = temp_dir(&format!("{tag}-file")).with_extension("rrd");
    let rec = open(&RerunMode::Save(rrd.clone()), "coachnet-test")
        .unwrap()
        .unwrap();
    send_layout(&rec, &[String::new()]);
    let outcome = run(RunSetup {
        acceptance: None,
        config,
        env,
        run_dir: &dir,
        options: TrainOptions::default(),
        resume: None,
        coach,
        evaluate_checkpoints: None,
        telemetry: Some(TelemetrySink {
            rec: rec.clone(),
            root: String::new(),
        }),
    })
    .unwrap();
    rec.flush_blocking().unwrap();
    drop(rec);
    let (rows, blueprint, activations) = rows_per_entity(&rrd);
    (outcome, rows, blueprint, activations)
}

#[test]
fn a_training_run_logs_bodies_verdicts_and_curves_to_an_rrd_file() {
    // f = 0.3 and mu = 0.2: p = 0.5, so both accepted and rejected verdicts occur.
    let config = Config::resolve(
        "smoke",
        &[
            "sampler.rule=coachnet".into(),
            "sampler.mu0=0.2".into(),
            "sampler.mu_schedule=constant".into(),
            "telemetry.instances=2".into(),
            "telemetry.every_episodes=1".into(),
        ],
    )
    .unwrap();
    let coach = CoachSetup {
        coach: Coach::new(&config.coach, 4, 5, 1).unwrap(),
        settings: CoachSettings {
            age_offset: 0,
            age_frozen: false,
            phi_scale: 1e6,
            collect: false,
            finetune: None,
        },
        scores: Some(ScoreSource::Constant(0.3)),
        collect_after_return: None,
        stop_after_records: None,
        train_at_end: None,
    };
    let (outcome, rows, blueprint, activations) =
        record_run(&config, &builtin("cartpole").unwrap(), Some(coach), "rrd");
    // The layout: one 3D view, one text log and five time-series views, activated once.
    assert_eq!(activations, 1);
    assert_eq!(
        blueprint
            .keys()
            .filter(|p| p.starts_with("/view/") && !p.ends_with("/ViewContents"))
            .count(),
        7,
        "{:?}",
        blueprint.keys().collect::<Vec<_>>()
    );
    for path in [
        "/world/ground",
        "/world/instance_0/cart",
        "/world/instance_0/pole",
        "/world/instance_0/pole/shape",
        "/world/instance_0/torso_path",
        "/world/instance_1/cart",
        "/verdicts/log",
        "/episodes/log",
        "/charts/episode_return",
        "/charts/sps",
        "/losses/policy",
        "/losses/value",
        "/sampler/acceptance_rate",
        "/sampler/mu",
        "/sampler/f_accepted",
        "/sampler/f_rejected",
        "/sampler/keep_p_failed",
    ] {
        assert!(
            rows.contains_key(path),
            "no {path} in {:?}",
            rows.keys().collect::<Vec<_>>()
        );
    }
    assert!(
        rows.keys()
            .any(|p| p.starts_with("/verdicts/accepted/instance_"))
    );
    assert!(
        rows.keys()
            .any(|p| p.starts_with("/verdicts/rejected/instance_"))
    );
    assert!(
        !rows.keys().any(|p| p.starts_with("/world/instance_2")),
        "only 2 instances are tracked"
    );
    let summary = &outcome.summary;
    assert!(summary.episodes_rejected > 0 && summary.verdicts > summary.episodes_rejected);
    assert_eq!(
        rows["/verdicts/log"] as u64, summary.verdicts,
        "one logged line per verdict"
    );
    let accepted: usize = rows
        .iter()
        .filter(|(p, _)| p.starts_with("/verdicts/accepted/"))
        .map(|(_, n)| n)
        .sum();
    let rejected: usize = rows
        .iter()
        .filter(|(p, _)| p.starts_with("/verdicts/rejected/"))
        .map(|(_, n)| n)
        .sum();
    assert_eq!(rejected as u64, summary.episodes_rejected);
    // Every verdict had a score (the stub's f = 0.3), as a point coloured by the verdict. The
    // static style row of each series adds one.
    assert_eq!(
        (rows["/sampler/f_accepted"] - 1) as u64,
        summary.verdicts - summary.episodes_rejected
    );
    assert_eq!(
        (rows["/sampler/f_rejected"] - 1) as u64,
        summary.episodes_rejected
    );
    assert_eq!((accepted + rejected) as u64, summary.verdicts);
}

#[test]
fn an_unwritable_save_path_is_an_error_and_a_missing_viewer_only_a_warning() {
    let blocker = temp_dir("rrd-blocker");
    std::fs::write(&blocker, b"a file, not a directory").unwrap();
    let err = open(&RerunMode::Save(blocker.join("run.rrd")), "coachnet-test").unwrap_err();
    assert!(
        err.to_string().contains("run.rrd")
            || err.to_string().contains(&blocker.display().to_string()),
        "{err}"
    );
    // Nothing listens on this port: a warning and no stream.
    let none = open(
        &RerunMode::Connect(Some("rerun+http://127.0.0.1:9/proxy".into())),
        "coachnet-test",
    )
    .unwrap();
    assert!(none.is_none());
    assert!("save=".parse::<RerunMode>().is_err());
    assert!("bogus".parse::<RerunMode>().is_err());
    assert_eq!(
        "connect".parse::<RerunMode>().unwrap(),
        RerunMode::Connect(None)
    );
}

/// A Hopper run on terrain with pushes shows each tracked episode's blocks and every push as an
/// arrow at the step it acts.
#[test]
fn terrain_and_pushes_are_in_the_recording() {
    let config = Config::resolve(
        "smoke",
        &[
            "env.name=\"hopper\"".into(),
            "total_steps=1024".into(),
            "eval.episodes=2".into(),
            "telemetry.instances=1".into(),
            "telemetry.every_episodes=1".into(),
            "telemetry.every_steps=3".into(),
            "scenario.terrain.enabled=true".into(),
            "scenario.push.enabled=true".into(),
            "scenario.push.count=[1, 1]".into(),
            "scenario.push.step=[2, 4]".into(),
        ],
    )
    .unwrap();
    let env = coachnet::registry::EnvRegistry::builtin()
        .for_config(&config)
        .unwrap();
    let (_, rows, _, _) = record_run(&config, &env, None, "rrd-terrain");
    let terrain = rows.get("/world/instance_0/terrain").copied().unwrap_or(0);
    let push = rows.get("/world/instance_0/push").copied().unwrap_or(0);
    // Episodes of an untrained Hopper last tens of steps: 1024 steps over 4 instances give
    // instance 0 several episodes, each with its blocks and its push (an arrow, then a clear).
    assert!(terrain >= 3, "{terrain} terrain rows");
    assert!(
        push >= 2 * terrain - 2,
        "{push} push rows for {terrain} episodes"
    );
}
