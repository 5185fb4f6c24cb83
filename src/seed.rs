//! Seeds: one master seed per run, and one scenario seed per episode.
//!
//! Every random stream of a run (scenario draws, action noise, weight initialisation, minibatch
//! order, acceptance draws) derives from the run's seed through [`splitmix64`], so one config
//! and seed give one run. Every initial state of an episode is a function of its scenario seed
//! through [`scenario_rng`], so any episode can be replayed from its seed alone.

use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

/// Largest evaluation seed. Training scenario seeds have their top bit set, so seeds up to this
/// value are never seen in training.
pub const MAX_EVAL_SEED: u64 = (1 << 63) - 1;

/// The scenario seed of a training episode, from (run seed, instance index, episode counter).
///
/// The top bit is set so that training scenarios never coincide with evaluation seeds.
pub fn training_scenario_seed(run_seed: u64, instance: usize, episode: u64) -> u64 {
    let mut h = splitmix64(run_seed ^ 0x5ce7_a710_0000_0000);
    h = splitmix64(h ^ instance as u64);
    h = splitmix64(h ^ episode);
    h | (1 << 63)
}

/// The random generator that sets up a scenario. Every initial state is a function of its seed.
pub fn scenario_rng(seed: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(seed)
}

/// SplitMix64 finaliser: a bijective 64-bit mix, used to derive independent seeds.
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The random draws that set up one scenario: a [`scenario_rng`] with the seed it came from.
///
/// Environments draw their initial state from it in their reset, in a fixed order, so that a
/// seed is one scenario in training, evaluation, replay and predictability alike.
pub struct Scenario {
    seed: u64,
    rng: Xoshiro256PlusPlus,
}

impl Scenario {
    /// The scenario of `seed`.
    pub fn new(seed: u64) -> Self {
        Scenario {
            seed,
            rng: scenario_rng(seed),
        }
    }

    /// The scenario seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// A uniform draw from the closed interval `[low, high]`.
    pub fn uniform(&mut self, low: f32, high: f32) -> f32 {
        self.rng.random_range(low..=high)
    }

    /// The generator itself, for other distributions.
    pub fn rng(&mut self) -> &mut Xoshiro256PlusPlus {
        &mut self.rng
    }

    /// A stream of this scenario of its own, for one family of draws (`family` tells the streams
    /// apart): what a family draws does not depend on what the others draw, or whether they are
    /// on.
    pub fn family(&self, family: u64) -> Xoshiro256PlusPlus {
        scenario_rng(splitmix64(self.seed ^ splitmix64(family)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn training_seeds_never_collide_with_evaluation_seeds() {
        for episode in 0..1000 {
            let seed = training_scenario_seed(1, 3, episode);
            assert!(seed > MAX_EVAL_SEED);
        }
    }

    #[test]
    fn scenario_seeds_separate_instances_and_episodes() {
        let a = training_scenario_seed(1, 0, 0);
        assert_ne!(a, training_scenario_seed(1, 1, 0));
        assert_ne!(a, training_scenario_seed(1, 0, 1));
        assert_ne!(a, training_scenario_seed(2, 0, 0));
        assert_eq!(a, training_scenario_seed(1, 0, 0));
    }

    #[test]
    fn scenario_rng_is_a_function_of_the_seed() {
        let x: f32 = scenario_rng(42).random();
        let y: f32 = scenario_rng(42).random();
        let z: f32 = scenario_rng(43).random();
        assert_eq!(x, y);
        assert_ne!(x, z);
    }

    #[test]
    fn a_scenario_draws_what_its_rng_draws() {
        let mut scenario = Scenario::new(42);
        let mut rng = scenario_rng(42);
        for _ in 0..5 {
            assert_eq!(scenario.uniform(-0.1, 0.1), rng.random_range(-0.1..=0.1f32));
        }
        assert_eq!(scenario.seed(), 42);
    }

    #[test]
    fn family_streams_are_functions_of_the_seed_and_apart_from_the_main_one() {
        let scenario = Scenario::new(42);
        let a: u64 = scenario.family(1).random();
        assert_eq!(a, Scenario::new(42).family(1).random::<u64>());
        assert_ne!(a, scenario.family(2).random::<u64>());
        assert_ne!(a, Scenario::new(43).family(1).random::<u64>());
        assert_ne!(a, scenario_rng(42).random::<u64>());
    }
}
