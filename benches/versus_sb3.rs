//! The Hopper preset's end-to-end training throughput against Stable-Baselines3's PPO on
//! Gymnasium's MuJoCo Hopper (one environment, one torch thread, SB3's defaults), run back to
//! back in alternating rounds so that both sides see the same machine, with the breakdown of
//! coachnet's time (simulation, inference, update, bookkeeping).
//!
//! Run with `cargo bench --bench versus_sb3 [-- ROUNDS COACHNET_STEPS SB3_STEPS]` (default 3
//! rounds of the preset's whole run, `total_steps`, and 20,480 SB3 timesteps). The preset's
//! whole run is the default because its cost per env step changes as it learns: `ppo.target_kl`
//! stops more updates early once the agent hops, so a run's first steps are dearer than its
//! mean. SB3's update costs the same at every step (fixed epochs, no KL stop), so a short run
//! gives its rate. SB3 comes from the virtual environment at `$SB3_VENV` (default
//! `~/.cache/coachnet/sb3`), which `benches/sb3/install.sh` makes. Both sides train from
//! scratch, so both include the short episodes of an untrained agent.

use coachnet::bench::{TrainBenchReport, train};
use coachnet::config::Config;
use coachnet::registry::EnvRegistry;
use serde::Deserialize;
use std::path::PathBuf;
use std::process::Command;

/// The `coachnet` binary's allocator, so that the timings are the binary's.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Deserialize)]
struct Sb3Report {
    timesteps: u64,
    seconds: f64,
    timesteps_per_second: f64,
    versions: serde_json::Value,
}

fn sb3_python() -> PathBuf {
    let venv = std::env::var_os("SB3_VENV").map_or_else(
        || PathBuf::from(std::env::var_os("HOME").unwrap_or_default()).join(".cache/coachnet/sb3"),
        PathBuf::from,
    );
    venv.join("bin/python")
}

fn run_sb3(python: &PathBuf, steps: u64) -> Sb3Report {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/sb3/ppo_hopper.py");
    let output = Command::new(python)
        .args([script, "--timesteps", &steps.to_string()])
        .output()
        .unwrap_or_else(|e| panic!("running {}: {e}", python.display()));
    assert!(
        output.status.success(),
        "SB3 failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let stdout = String::from_utf8_lossy(&output.stdout);
    let line = stdout.lines().last().unwrap_or_default();
    serde_json::from_str(line).unwrap_or_else(|e| panic!("SB3 printed `{line}`: {e}"))
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    if n % 2 == 1 {
        xs[n / 2]
    } else {
        0.5 * (xs[n / 2 - 1] + xs[n / 2])
    }
}

fn main() {
    let args: Vec<u64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let rounds = args.first().copied().unwrap_or(3) as usize;
    let sb3_steps = args.get(2).copied().unwrap_or(20_480);
    let python = sb3_python();
    if !python.exists() {
        eprintln!(
            "no Stable-Baselines3 environment at {}: run `bash benches/sb3/install.sh` (or set \
             SB3_VENV to one that has stable-baselines3, gymnasium[mujoco] and torch)",
            python.display()
        );
        std::process::exit(1);
    }
    let config = Config::resolve("hopper", &[]).expect("the hopper preset resolves");
    let env = EnvRegistry::builtin()
        .for_config(&config)
        .expect("hopper is built in");
    let coachnet_steps = args.get(1).copied().unwrap_or(config.total_steps);
    println!(
        "{rounds} rounds, alternating: SB3 PPO on Hopper-v5 for {sb3_steps} timesteps (1 env, 1 \
         torch thread), then coachnet's hopper preset for {coachnet_steps} env steps ({} \
         instances, {} physics threads, {} learner threads)",
        config.n_envs, config.physics.threads, config.ppo.learner_threads
    );
    let mut ours: Vec<TrainBenchReport> = Vec::new();
    let mut theirs: Vec<Sb3Report> = Vec::new();
    for round in 1..=rounds {
        let sb3 = run_sb3(&python, sb3_steps);
        println!(
            "round {round}: SB3       {:>8.0} timesteps/s ({} in {:.1} s)",
            sb3.timesteps_per_second, sb3.timesteps, sb3.seconds
        );
        let report = train(&config, &env, coachnet_steps).expect("the hopper preset trains");
        let b = report.breakdown;
        println!(
            "round {round}: coachnet  {:>8.0} env steps/s ({} in {:.1} s; simulation {:.1}%, \
             inference {:.1}%, update {:.1}%, bookkeeping {:.1}%)  ratio {:.1}x",
            report.env_steps_per_second,
            report.env_steps,
            report.wall_seconds,
            100.0 * report.share(b.simulation),
            100.0 * report.share(b.inference),
            100.0 * report.share(b.update),
            100.0 * report.share(b.bookkeeping),
            report.env_steps_per_second / sb3.timesteps_per_second
        );
        ours.push(report);
        theirs.push(sb3);
    }
    let ratios: Vec<f64> = ours
        .iter()
        .zip(&theirs)
        .map(|(o, t)| o.env_steps_per_second / t.timesteps_per_second)
        .collect();
    let per_step = |f: fn(&TrainBenchReport) -> f64| {
        median(
            ours.iter()
                .map(|r| 1e6 * f(r) / r.env_steps as f64)
                .collect(),
        )
    };
    println!(
        "median: coachnet {:.0} env steps/s, SB3 {:.0} timesteps/s, ratio {:.1}x (per round: {})",
        median(ours.iter().map(|r| r.env_steps_per_second).collect()),
        median(theirs.iter().map(|r| r.timesteps_per_second).collect()),
        median(ratios.clone()),
        ratios
            .iter()
            .map(|r| format!("{r:.1}x"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!(
        "coachnet, median wall us per env step: simulation {:.1}, inference {:.1}, update {:.1}, \
         bookkeeping {:.1}",
        per_step(|r| r.breakdown.simulation),
        per_step(|r| r.breakdown.inference),
        per_step(|r| r.breakdown.update),
        per_step(|r| r.breakdown.bookkeeping)
    );
    let simulation_ratios: Vec<f64> = ours
        .iter()
        .zip(&theirs)
        .map(|(o, t)| o.simulation_only_steps_per_second / t.timesteps_per_second)
        .collect();
    println!(
        "coachnet's simulation alone (the ceiling with a learner that took no time): median {:.0} \
         env steps/s, {:.1}x SB3",
        median(
            ours.iter()
                .map(|r| r.simulation_only_steps_per_second)
                .collect()
        ),
        median(simulation_ratios)
    );
    println!("SB3 side: {}", theirs[0].versions);
}
