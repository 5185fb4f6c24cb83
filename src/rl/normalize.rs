//! Running statistics for observation normalisation and reward scaling.
//!
//! These follow Stable-Baselines3's `RunningMeanStd` and `VecNormalize`: batch updates merged
//! with the parallel-variance formula, a tiny initial count so the first batch dominates, and
//! statistics that are frozen (not updated) in evaluation and saved with the agent.

use serde::{Deserialize, Serialize};

/// Per-dimension running mean and variance, merged batch by batch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    /// Mean per dimension.
    pub mean: Vec<f64>,
    /// Population variance per dimension.
    pub var: Vec<f64>,
    /// Number of samples seen (starts at 1e-4, as in Stable-Baselines3).
    pub count: f64,
}

impl RunningMeanStd {
    /// Statistics of `dim` dimensions with mean 0 and variance 1.
    pub fn new(dim: usize) -> Self {
        RunningMeanStd {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 1e-4,
        }
    }

    /// Number of dimensions.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Merges a batch of `rows` row-major samples of `dim()` values each.
    pub fn update(&mut self, batch: &[f32], rows: usize) {
        let dim = self.dim();
        if rows == 0 {
            return;
        }
        debug_assert_eq!(batch.len(), rows * dim);
        let n = rows as f64;
        for d in 0..dim {
            let mut mean = 0.0;
            for r in 0..rows {
                mean += batch[r * dim + d] as f64;
            }
            mean /= n;
            let mut var = 0.0;
            for r in 0..rows {
                let x = batch[r * dim + d] as f64 - mean;
                var += x * x;
            }
            var /= n;
            let delta = mean - self.mean[d];
            let total = self.count + n;
            let m_a = self.var[d] * self.count;
            let m_b = var * n;
            let m2 = m_a + m_b + delta * delta * self.count * n / total;
            self.mean[d] += delta * n / total;
            self.var[d] = m2 / total;
        }
        self.count += n;
    }

    /// `(x - mean) / sqrt(var + 1e-8)`, clipped to `[-clip, clip]`, in place.
    pub fn normalize(&self, x: &mut [f32], clip: f32) {
        let dim = self.dim();
        for (i, v) in x.iter_mut().enumerate() {
            let d = i % dim;
            let z = (*v as f64 - self.mean[d]) / (self.var[d] + 1e-8).sqrt();
            *v = (z as f32).clamp(-clip, clip);
        }
    }
}

/// Scales rewards by the running standard deviation of the discounted return, per instance
/// (Stable-Baselines3 `VecNormalize(norm_reward=True)`, CleanRL `NormalizeReward`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RewardScaler {
    /// Statistics of the discounted return.
    pub return_stats: RunningMeanStd,
    /// Discounted return so far, per instance.
    pub returns: Vec<f64>,
    /// Discount factor.
    pub gamma: f64,
}

impl RewardScaler {
    /// A scaler for `n_envs` instances.
    pub fn new(n_envs: usize, gamma: f32) -> Self {
        RewardScaler {
            return_stats: RunningMeanStd::new(1),
            returns: vec![0.0; n_envs],
            gamma: gamma as f64,
        }
    }

    /// Updates the return statistics with this step's rewards (one per instance, `NaN`-free) and
    /// resets the running return of instances whose episode ended.
    pub fn observe(&mut self, rewards: &[(usize, f32, bool)]) {
        let mut batch = Vec::with_capacity(rewards.len());
        for &(instance, reward, _) in rewards {
            self.returns[instance] = self.returns[instance] * self.gamma + reward as f64;
            batch.push(self.returns[instance] as f32);
        }
        self.return_stats.update(&batch, batch.len());
        for &(instance, _, ended) in rewards {
            if ended {
                self.returns[instance] = 0.0;
            }
        }
    }

    /// `reward / sqrt(var + 1e-8)`, clipped to `[-clip, clip]`.
    pub fn scale(&self, reward: f32, clip: f32) -> f32 {
        let scaled = reward as f64 / (self.return_stats.var[0] + 1e-8).sqrt();
        (scaled as f32).clamp(-clip, clip)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batch_merge_matches_the_whole_sample() {
        let samples: Vec<f32> = vec![1.0, 10.0, 2.0, 20.0, 3.0, 30.0, 4.0, 40.0, 5.0, 50.0];
        let mut split = RunningMeanStd::new(2);
        split.update(&samples[..4], 2);
        split.update(&samples[4..], 3);
        // Whole-sample mean and population variance of [1..5] and [10..50]; the 1e-4 prior
        // count shifts them by about 1e-4 relative.
        assert!((split.mean[0] - 3.0).abs() < 1e-3);
        assert!((split.mean[1] - 30.0).abs() < 1e-2);
        assert!((split.var[0] - 2.0).abs() < 1e-3);
        assert!((split.var[1] - 200.0).abs() < 1e-1);
        assert!((split.count - 5.0001).abs() < 1e-9);
    }

    #[test]
    fn normalize_centres_scales_and_clips() {
        let stats = RunningMeanStd {
            mean: vec![1.0, -2.0],
            var: vec![4.0, 0.25],
            count: 10.0,
        };
        let mut x = vec![3.0, -2.0, 1.0, 100.0];
        stats.normalize(&mut x, 5.0);
        assert!((x[0] - 1.0).abs() < 1e-6);
        assert!(x[1].abs() < 1e-6);
        assert!(x[2].abs() < 1e-6);
        assert_eq!(x[3], 5.0);
    }

    #[test]
    fn reward_scaler_resets_the_return_at_episode_end() {
        let mut scaler = RewardScaler::new(2, 0.5);
        scaler.observe(&[(0, 1.0, false), (1, 2.0, true)]);
        assert_eq!(scaler.returns, vec![1.0, 0.0]);
        scaler.observe(&[(0, 1.0, false), (1, 2.0, false)]);
        assert_eq!(scaler.returns, vec![1.5, 2.0]);
    }
}
