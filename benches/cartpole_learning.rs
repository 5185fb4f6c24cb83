//! Learning benchmark: the `cartpole` preset on three training seeds.
//!
//! For each seed, trains for the preset's 100,000 environment steps and evaluates the final
//! checkpoint on 50 held-out seeds. Prints, per seed, the steps, wall seconds, end-to-end env
//! steps per second and the evaluation, and whether the target (mean return >= 475 with 0
//! failures) was met. Run with `cargo bench --bench cartpole_learning`; pass seeds as arguments
//! to choose others (`cargo bench --bench cartpole_learning -- 4 5 6`).

use coachnet::config::Config;
use coachnet::registry::builtin;
use coachnet::train::{TrainOptions, train};

fn main() -> coachnet::error::Result<()> {
    let seeds: Vec<u64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let seeds = if seeds.is_empty() {
        vec![1, 2, 3]
    } else {
        seeds
    };
    let env = builtin("cartpole")?;
    let root = std::env::temp_dir().join(format!("coachnet-bench-cartpole-{}", std::process::id()));
    let mut met = 0;
    println!(
        "seed  env_steps  wall_s  env_steps/s  eval_mean_return  eval_failures/episodes  target"
    );
    for &seed in &seeds {
        let config = Config::resolve("cartpole", &[format!("seed={seed}")])?;
        let summary = train(
            &config,
            &env,
            &root.join(format!("seed-{seed}")),
            &TrainOptions::default(),
        )?;
        let ok = summary.eval.mean_return >= 475.0 && summary.eval.failures == 0;
        met += ok as usize;
        println!(
            "{seed:>4}  {:>9}  {:>6.1}  {:>11.0}  {:>16.1}  {:>13}/{:<8}  {}",
            summary.env_steps_total,
            summary.wall_seconds,
            summary.env_steps_per_second,
            summary.eval.mean_return,
            summary.eval.failures,
            summary.eval.episodes,
            if ok { "met" } else { "MISSED" }
        );
    }
    println!("target met for {met} of {} seeds", seeds.len());
    Ok(())
}
