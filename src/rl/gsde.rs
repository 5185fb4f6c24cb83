//! Generalized state-dependent exploration (gSDE; Raffin, Kober and Stulp 2021, as in
//! Stable-Baselines3 with `full_std = True`, `use_expln = False`, `learn_features = False`).
//!
//! The action is `mean(s) + latent(s) @ E`, where `latent(s)` is the actor's last hidden layer
//! (`[latent]`) and `E` (`[latent, act]`, row-major) has independent entries
//! `E[i, j] ~ N(0, exp(log_std[i, j])^2)`. Holding `E` for several steps makes the noise a smooth
//! function of the state instead of white noise at every step, the kind of exploration a
//! robot's gait responds to. For a fixed state the action is Gaussian with per-dimension
//! standard deviation [`gsde_log_std`], which is what PPO's ratio needs; the matrix itself is
//! never stored with a transition.

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// The variance floor Stable-Baselines3's gSDE adds before the square root, so that a zero
/// latent vector still gives a proper distribution.
pub const GSDE_VARIANCE_FLOOR: f32 = 1e-6;

/// gSDE's per-dimension log standard deviation of the action at one state, computed on the CPU
/// when acting: `sigma_j = sqrt(sum_i latent_i^2 exp(2 log_std[i, j]) + floor)`, for `latent`
/// `[latent]` and `log_std` `[latent * act]` (row-major). The action's noise `latent @ E`, with
/// `E[i, j] ~ N(0, exp(log_std[i, j])^2)`, has this standard deviation, less the floor. Matches
/// [`ActorCritic::log_prob_and_entropy`](crate::rl::policy::ActorCritic::log_prob_and_entropy).
pub fn gsde_log_std(latent: &[f32], log_std: &[f32], act: usize) -> Vec<f32> {
    let mut variance = vec![GSDE_VARIANCE_FLOOR; act];
    for (i, z) in latent.iter().enumerate() {
        for (j, v) in variance.iter_mut().enumerate() {
            *v += z * z * (2.0 * log_std[i * act + j]).exp();
        }
    }
    variance.iter().map(|v| 0.5 * v.ln()).collect()
}

/// gSDE's exploration noise at one state: `latent @ matrix`, `[latent] x [latent * act] ->
/// [act]` (row-major).
pub fn gsde_noise(latent: &[f32], matrix: &[f32], act: usize) -> Vec<f32> {
    let mut noise = vec![0.0; act];
    for (i, z) in latent.iter().enumerate() {
        for (j, n) in noise.iter_mut().enumerate() {
            *n += z * matrix[i * act + j];
        }
    }
    noise
}

/// The exploration matrix of every instance and how long each has held it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ExplorationMatrices {
    /// Per instance, `[latent * act]` row-major; empty until drawn.
    pub matrices: Vec<Vec<f32>>,
    /// Per instance, the control steps it has acted with its current matrix.
    pub held_for: Vec<usize>,
}

impl ExplorationMatrices {
    /// No matrices yet, for `n_instances` instances.
    pub fn new(n_instances: usize) -> Self {
        ExplorationMatrices {
            matrices: vec![Vec::new(); n_instances],
            held_for: vec![0; n_instances],
        }
    }

    /// Forgets every matrix, so that each instance draws a new one at its next step (a new
    /// rollout, after an update changed the deviations).
    pub fn clear(&mut self) {
        self.matrices.iter_mut().for_each(Vec::clear);
        self.held_for.iter_mut().for_each(|n| *n = 0);
    }

    /// The matrix instance `instance` acts with at this step, drawn from `log_std`
    /// (`[latent * act]`) with `rng` when it has none or has held its current one for
    /// `resample_every` steps (never, for 0).
    pub fn for_step(
        &mut self,
        instance: usize,
        log_std: &[f32],
        resample_every: usize,
        rng: &mut impl Rng,
    ) -> &[f32] {
        let matrix = &mut self.matrices[instance];
        let held = &mut self.held_for[instance];
        if matrix.is_empty() || (resample_every > 0 && *held >= resample_every) {
            matrix.clear();
            matrix.extend(log_std.iter().map(|ls| {
                let eps: f32 = StandardNormal.sample(rng);
                ls.exp() * eps
            }));
            *held = 0;
        }
        *held += 1;
        matrix
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::Xoshiro256PlusPlus;

    #[test]
    fn the_log_std_of_a_hand_computed_state() {
        // latent (1, 2), act 2; log std rows (ln 1, ln 2) and (ln 0.5, ln 1):
        // var_0 = 1 * 1 + 4 * 0.25 = 2, var_1 = 1 * 4 + 4 * 1 = 8 (plus the floor).
        let log_std = [0.0, 2f32.ln(), 0.5f32.ln(), 0.0];
        let got = gsde_log_std(&[1.0, 2.0], &log_std, 2);
        let expected = [0.5 * (2.0f32 + 1e-6).ln(), 0.5 * (8.0f32 + 1e-6).ln()];
        for (g, e) in got.iter().zip(expected) {
            assert!((g - e).abs() < 1e-6, "{got:?}");
        }
        // A zero latent vector leaves only the floor.
        let floor = gsde_log_std(&[0.0, 0.0], &log_std, 2);
        assert!((floor[0] - 0.5 * 1e-6f32.ln()).abs() < 1e-4);
    }

    #[test]
    fn the_noise_is_the_latent_vector_times_the_matrix() {
        // (1, -2) @ [[1, 2], [3, 4]] = (1 - 6, 2 - 8).
        assert_eq!(
            gsde_noise(&[1.0, -2.0], &[1.0, 2.0, 3.0, 4.0], 2),
            vec![-5.0, -6.0]
        );
    }

    #[test]
    fn a_matrix_is_held_for_its_steps_and_redrawn_after_them_or_a_clear() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let log_std = vec![-1.0; 6];
        let mut m = ExplorationMatrices::new(2);
        let first = m.for_step(0, &log_std, 3, &mut rng).to_vec();
        assert_eq!(first.len(), 6);
        assert_eq!(m.for_step(0, &log_std, 3, &mut rng), first.as_slice());
        assert_eq!(m.for_step(0, &log_std, 3, &mut rng), first.as_slice());
        let fourth = m.for_step(0, &log_std, 3, &mut rng).to_vec();
        assert_ne!(fourth, first, "redrawn after 3 steps");
        assert!(m.matrices[1].is_empty(), "instances draw their own");
        m.clear();
        assert_ne!(m.for_step(0, &log_std, 0, &mut rng), fourth.as_slice());
        let held = m.for_step(0, &log_std, 0, &mut rng).to_vec();
        for _ in 0..100 {
            assert_eq!(m.for_step(0, &log_std, 0, &mut rng), held.as_slice());
        }
    }

    #[test]
    fn the_noise_has_the_standard_deviation_the_log_prob_uses() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
        let latent = [0.5, -1.0, 2.0];
        let log_std: Vec<f32> = vec![-1.0, 0.0, -0.5, -2.0, 0.3, -1.5];
        let expected: Vec<f32> = gsde_log_std(&latent, &log_std, 2)
            .iter()
            .map(|l| l.exp())
            .collect();
        let n = 20_000;
        let mut sums = [0.0f64; 2];
        let mut m = ExplorationMatrices::new(1);
        for _ in 0..n {
            let noise = gsde_noise(&latent, m.for_step(0, &log_std, 1, &mut rng), 2);
            for j in 0..2 {
                sums[j] += (noise[j] as f64).powi(2);
            }
        }
        for j in 0..2 {
            let std = (sums[j] / n as f64).sqrt() as f32;
            // Standard error of a standard deviation from 20,000 draws: about 0.5 %.
            assert!(
                (std / expected[j] - 1.0).abs() < 0.03,
                "{j}: {std} vs {}",
                expected[j]
            );
        }
    }
}
