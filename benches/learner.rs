//! Learner benchmark: the cost of one PPO minibatch step (forward, backward, global gradient
//! clipping, Adam) for the locomotion policy shape, by minibatch size, and what it implies for
//! end-to-end throughput; on one thread and with the actor's and the critic's passes on two
//! (`ppo.learner_threads`), timed alternately in one run so the ratio is fair on a noisy machine.
//!
//! Run with `cargo bench --bench learner`. Arguments: observation size, action size (default
//! 15 3: Hopper).

use burn::tensor::Device;
use coachnet::config::Config;
use coachnet::rl::policy::{ActorCritic, PolicyShape};
use coachnet::rl::ppo::learner::PpoLearner;
use coachnet::rl::rollout::Batch;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use std::time::Instant;

/// The `coachnet` binary's allocator, so that the timings are the binary's.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let (obs_dim, act_dim) = (
        args.first().copied().unwrap_or(15),
        args.get(1).copied().unwrap_or(3),
    );
    let config = Config::resolve("hopper", &[]).expect("hopper preset");
    let shape = PolicyShape {
        observation_dim: obs_dim,
        action_dim: act_dim,
        hidden: config.policy.hidden.clone(),
        activation: config.policy.activation,
        gsde: config.policy.gsde,
        time_feature: config.policy.time_feature,
    };
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0);
    println!(
        "policy {obs_dim} -> {:?} -> {act_dim} (actor and critic), flex backend; threads 2: actor and critic side by side",
        shape.hidden
    );
    println!(
        "minibatch  threads  ms/step  us/sample  (10 epochs: learner us per env step)  speed-up"
    );
    for mb in [64usize, 128, 256, 512, 1024] {
        let device = Device::flex().autodiff();
        let model = ActorCritic::new(
            &shape,
            config.policy.init_log_std,
            config.policy.orthogonal_init,
            &mut rng,
            &device,
        );
        let mut learner = PpoLearner::new(model, &config.ppo, device, obs_dim, act_dim);
        let n = mb * 8;
        let batch = Batch {
            obs: (0..n * obs_dim)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect(),
            actions: (0..n * act_dim)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect(),
            log_probs: (0..n).map(|_| rng.random_range(-3.0..-1.0)).collect(),
            values: (0..n).map(|_| rng.random_range(-1.0..1.0)).collect(),
            advantages: (0..n).map(|_| rng.random_range(-1.0..1.0)).collect(),
            returns: (0..n).map(|_| rng.random_range(-1.0..1.0)).collect(),
        };
        let mut ppo = config.ppo.clone();
        ppo.n_epochs = 1;
        ppo.n_minibatches = 8;
        ppo.target_kl = 0.0;
        // Warm up both, then alternate passes of 8 minibatch steps, 5 per thread count.
        let mut seconds = [0.0f64; 2];
        let mut steps = [0usize; 2];
        for round in 0..6 {
            for (slot, threads) in [1usize, 2].into_iter().enumerate() {
                ppo.learner_threads = threads;
                let started = Instant::now();
                let done = learner
                    .update(&batch, &ppo, 3e-4, ppo.clip_coef, &mut rng)
                    .expect("update")
                    .minibatch_steps;
                if round > 0 {
                    seconds[slot] += started.elapsed().as_secs_f64();
                    steps[slot] += done;
                }
            }
        }
        for slot in 0..2 {
            let per_step = seconds[slot] / steps[slot] as f64;
            let speed_up = if slot == 0 {
                String::new()
            } else {
                let one = seconds[0] / steps[0] as f64;
                format!("{:.2}x", one / per_step)
            };
            println!(
                "{mb:>9}  {:>7}  {:>7.2}  {:>9.2}  {:>8.1}  {speed_up:>36}",
                slot + 1,
                per_step * 1e3,
                per_step * 1e6 / mb as f64,
                10.0 * per_step * 1e6 / mb as f64
            );
        }
    }
}
