//! CoachNet training cost: one minibatch step (forward, backward, Adam) of each predictor, at the
//! CPU defaults and at the paper's sizes, for the Hopper setting (S = 15, l = 5, H = 300,
//! stride 15: 20 predicted states), and one scoring pass of 16 prefixes.
//!
//! Run with `cargo bench --bench coach`.

use coachnet::coach::dataset::EpisodeRecorder;
use coachnet::coach::predictor::Coach;
use coachnet::config::{CoachKind, Config};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use std::time::Instant;

/// The `coachnet` binary's allocator, so that the timings are the binary's.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Hidden sizes of both predictors.
struct Sizes {
    label: &'static str,
    lstm: Vec<usize>,
    classifier: Vec<usize>,
    mlp: Vec<usize>,
}

fn main() {
    let base = Config::resolve("hopper", &[]).expect("hopper preset").coach;
    let sizes = [
        Sizes {
            label: "CPU defaults",
            lstm: base.wsp_lstm.clone(),
            classifier: base.wsp_classifier.clone(),
            mlp: base.mlp_hidden.clone(),
        },
        Sizes {
            label: "paper sizes",
            lstm: vec![1024, 512],
            classifier: vec![1024, 512],
            mlp: vec![1024, 512, 256, 128],
        },
    ];
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    println!(
        "batch {}, S = 15, l = 5, H = {}, stride {}",
        base.batch_size, base.horizon, base.predict_stride
    );
    println!("sizes         predictor  ms/train step  ms/score 16 prefixes");
    for Sizes {
        label,
        lstm,
        classifier,
        mlp,
    } in sizes
    {
        let mut config = base.clone();
        config.wsp_lstm = lstm;
        config.wsp_classifier = classifier;
        config.mlp_hidden = mlp;
        let mut coach = Coach::new(&config, 15, 5, 1).expect("coach");
        for k in 0..400 {
            let mut recorder = EpisodeRecorder::default();
            let steps = if k % 2 == 0 { 120 } else { 300 };
            for _ in 0..steps {
                let s: Vec<f32> = (0..15).map(|_| rng.random_range(-1.0..1.0)).collect();
                recorder.push(&s, 0.3, config.horizon);
            }
            coach.add_record(recorder.finish(k % 2 == 0, steps, config.horizon, 15));
        }
        let records: Vec<_> = coach.dataset.records.iter().take(16).cloned().collect();
        for kind in [CoachKind::Wsp, CoachKind::Mlp] {
            let steps = if label == "paper sizes" && kind == CoachKind::Wsp {
                2
            } else {
                10
            };
            coach.train(kind, 1).expect("warm-up");
            let started = Instant::now();
            coach.train(kind, steps).expect("train");
            let train_ms = started.elapsed().as_secs_f64() * 1e3 / steps as f64;
            let started = Instant::now();
            for _ in 0..5 {
                let _ = coach.predict_records(kind, &records);
            }
            let score_ms = started.elapsed().as_secs_f64() * 1e3 / 5.0;
            println!(
                "{label:<13} {:<9}  {train_ms:>13.1}  {score_ms:>20.2}",
                kind.name()
            );
        }
    }
}
