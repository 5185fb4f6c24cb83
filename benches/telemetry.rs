//! Telemetry overhead: the same training run with Rerun off and with `save=<file.rrd>` at the
//! default throttling (`[telemetry]`), interleaved in pairs so that a noisy machine affects both
//! sides alike.
//!
//! Prints each pair's wall seconds (training plus flushing the recording, evaluation excluded)
//! and the median ratio on/off. Run with `cargo bench --bench telemetry`; arguments: preset
//! (default `hopper`), env steps per run (default 200000), pairs (default 3).

use coachnet::config::Config;
use coachnet::registry::builtin;
use coachnet::telemetry::stream::{RerunMode, TelemetrySink, open};
use coachnet::train::{RunSetup, TrainOptions, run};
use std::time::Instant;

/// The `coachnet` binary's allocator, so that the timings are the binary's.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> coachnet::error::Result<()> {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let preset = args.first().cloned().unwrap_or_else(|| "hopper".into());
    let steps: u64 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(200_000);
    let pairs: usize = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(3);
    let config = Config::resolve(&preset, &[format!("total_steps={steps}")])?;
    let env = builtin(&config.env.name)?;
    let root =
        std::env::temp_dir().join(format!("coachnet-bench-telemetry-{}", std::process::id()));
    println!(
        "{preset}, {steps} env steps per run, telemetry {:?}",
        config.telemetry
    );
    println!("pair  off_s   on_s  on/off  recording_MB  verdicts");
    let mut ratios = Vec::new();
    for pair in 0..pairs {
        let mut seconds = [0.0f64; 2];
        let mut recording_mb = 0.0;
        let mut verdicts = 0;
        // Alternate which side goes first.
        let order = if pair % 2 == 0 {
            [false, true]
        } else {
            [true, false]
        };
        for on in order {
            let run_dir = root.join(format!("pair{pair}-{}", if on { "on" } else { "off" }));
            let rrd = run_dir.with_extension("rrd");
            let mode = if on {
                RerunMode::Save(rrd.clone())
            } else {
                RerunMode::Off
            };
            let started = Instant::now();
            let rec = open(&mode, "coachnet-bench")?;
            let outcome = run(RunSetup {
                acceptance: None,
                config: &config,
                env: &env,
                run_dir: &run_dir,
                options: TrainOptions::default(),
                resume: None,
                coach: None,
                evaluate_checkpoints: None,
                telemetry: rec.as_ref().map(|rec| TelemetrySink {
                    rec: rec.clone(),
                    root: String::new(),
                }),
            })?;
            if let Some(rec) = &rec {
                rec.flush_blocking().ok();
            }
            drop(rec);
            let summary = outcome.summary;
            seconds[on as usize] = started.elapsed().as_secs_f64() - summary.evaluation_seconds;
            if on {
                recording_mb = std::fs::metadata(&rrd).map(|m| m.len()).unwrap_or(0) as f64 / 1e6;
                verdicts = summary.verdicts;
            }
        }
        let ratio = seconds[1] / seconds[0];
        ratios.push(ratio);
        println!(
            "{pair:>4}  {:>5.1}  {:>5.1}  {ratio:>6.3}  {recording_mb:>12.1}  {verdicts:>8}",
            seconds[0], seconds[1]
        );
    }
    ratios.sort_by(f64::total_cmp);
    println!(
        "median on/off ratio {:.3} (overhead {:+.1}%)",
        ratios[ratios.len() / 2],
        (ratios[ratios.len() / 2] - 1.0) * 100.0
    );
    std::fs::remove_dir_all(&root).ok();
    Ok(())
}
