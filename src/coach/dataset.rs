//! The CoachNet dataset: one record per finished episode, continuation approach.
//!
//! A record holds the episode's first `H` steps of (CoachNet state, phi), zero-padded after a
//! termination, and the label `c = 1` if the episode terminated within those `H` steps
//! (truncation is never a failure). Records from every agent version stay in a bounded store:
//! when it is full, the oldest record goes. Training batches are drawn with recency weighting
//! (a record's weight halves every `recency_half_life` records back from the newest) and with the
//! share of failures held within `[min_failure_share, max_failure_share]`.

use rand::Rng;
use rand::RngExt;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// One finished episode as CoachNet sees it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// States of the first `H` steps, `[H, state_dim]` row-major, zeros after a termination.
    pub states: Vec<f32>,
    /// phi (normalised agent age) at each of those steps, `[H]`, zeros after a termination.
    pub phi: Vec<f32>,
    /// Steps actually recorded (at most `H`).
    pub length: usize,
    /// `c`: the episode terminated within its first `H` steps.
    pub failed: bool,
    /// Insertion number, for recency.
    pub serial: u64,
    /// The episode's scenario seed.
    #[serde(default)]
    pub seed: u64,
}

/// Builds records from the states of an episode as it runs.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecorder {
    states: Vec<f32>,
    phi: Vec<f32>,
    length: usize,
}

impl EpisodeRecorder {
    /// Appends the state and phi of the next step; steps past the horizon are ignored.
    pub fn push(&mut self, state: &[f32], phi: f32, horizon: usize) {
        if self.length < horizon {
            self.states.extend_from_slice(state);
            self.phi.push(phi);
            self.length += 1;
        }
    }

    /// Steps recorded so far.
    pub fn len(&self) -> usize {
        self.length
    }

    /// Whether nothing is recorded.
    pub fn is_empty(&self) -> bool {
        self.length == 0
    }

    /// The first `prefix` states, `[prefix, state_dim]`, and phis, or `None` if fewer were
    /// recorded.
    pub fn prefix(&self, prefix: usize, state_dim: usize) -> Option<(&[f32], &[f32])> {
        (self.length >= prefix).then(|| (&self.states[..prefix * state_dim], &self.phi[..prefix]))
    }

    /// Finishes the record: zero-pads to `horizon` steps and labels it. `terminated` is whether
    /// the episode ended by termination at its last recorded step (`steps` steps in all).
    pub fn finish(
        self,
        terminated: bool,
        steps: usize,
        horizon: usize,
        state_dim: usize,
    ) -> EpisodeRecord {
        let mut states = self.states;
        let mut phi = self.phi;
        states.resize(horizon * state_dim, 0.0);
        phi.resize(horizon, 0.0);
        EpisodeRecord {
            states,
            phi,
            length: self.length,
            failed: terminated && steps <= horizon,
            serial: 0,
            seed: 0,
        }
    }

    /// Forgets everything (a new episode starts).
    pub fn clear(&mut self) {
        self.states.clear();
        self.phi.clear();
        self.length = 0;
    }
}

/// Sampling settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SamplingSettings {
    /// Records back from the newest at which the weight halves.
    pub recency_half_life: f64,
    /// Smallest share of failures in a batch.
    pub min_failure_share: f64,
    /// Largest share of failures in a batch.
    pub max_failure_share: f64,
    /// Runs of the store, in order of age, within each of which the failure share is held
    /// (1: over the whole batch).
    pub age_bins: usize,
}

/// The bounded store of records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoachDataset {
    /// Records, oldest first.
    pub records: VecDeque<EpisodeRecord>,
    /// Largest number of records kept.
    pub capacity: usize,
    /// `H`.
    pub horizon: usize,
    /// State size.
    pub state_dim: usize,
    /// Records inserted so far (the next serial).
    pub inserted: u64,
}

impl CoachDataset {
    /// An empty store.
    pub fn new(capacity: usize, horizon: usize, state_dim: usize) -> Self {
        CoachDataset {
            records: VecDeque::new(),
            capacity,
            horizon,
            state_dim,
            inserted: 0,
        }
    }

    /// Adds a record, dropping the oldest one when full.
    pub fn push(&mut self, mut record: EpisodeRecord) {
        record.serial = self.inserted;
        self.inserted += 1;
        if self.records.len() == self.capacity {
            self.records.pop_front();
        }
        self.records.push_back(record);
    }

    /// Number of records.
    pub fn len(&self) -> usize {
        self.records.len()
    }

    /// Whether the store is empty.
    pub fn is_empty(&self) -> bool {
        self.records.is_empty()
    }

    /// Number of failed records.
    pub fn failures(&self) -> usize {
        self.records.iter().filter(|r| r.failed).count()
    }

    /// Recency weight of each record: `0.5^((newest - serial) / half_life)`.
    pub fn recency_weights(&self, half_life: f64) -> Vec<f64> {
        let newest = self.inserted.saturating_sub(1);
        self.records
            .iter()
            .map(|r| 0.5f64.powf((newest - r.serial) as f64 / half_life))
            .collect()
    }

    /// Draws `batch` record indices with replacement: recency-weighted within each class, and
    /// with the number of failures equal to the recency-weighted failure share of the store,
    /// clamped to `[min_failure_share, max_failure_share] * batch`. When one class is empty the
    /// batch holds the other only.
    ///
    /// With `age_bins = K > 1` the store (oldest first, so in order of the agent's age) is cut
    /// into `K` runs of equal length; each run gets a part of the batch in proportion to its
    /// recency weight, and the failure share is held within each run instead of over the whole
    /// batch. An early agent fails far more often than a late one, so over the whole store phi
    /// alone tells many failures apart; held within a run of similar ages, the label must be
    /// read from the prefix.
    pub fn sample(
        &self,
        batch: usize,
        settings: &SamplingSettings,
        rng: &mut impl Rng,
    ) -> Vec<usize> {
        let len = self.records.len();
        if len == 0 || batch == 0 {
            return Vec::new();
        }
        let weights = self.recency_weights(settings.recency_half_life);
        let bins = settings.age_bins.clamp(1, len);
        let runs: Vec<std::ops::Range<usize>> = (0..bins)
            .map(|k| k * len / bins..(k + 1) * len / bins)
            .collect();
        let sizes = if bins == 1 {
            vec![batch]
        } else {
            let run_weights: Vec<f64> = runs
                .iter()
                .map(|r| weights[r.clone()].iter().sum())
                .collect();
            largest_remainder(batch, &run_weights)
        };
        let mut out = Vec::with_capacity(batch);
        for (run, n) in runs.into_iter().zip(sizes) {
            self.draw_balanced(run, n, &weights, settings, rng, &mut out);
        }
        out
    }

    /// Draws `n` indices of the records in `run`, failures and successes in the clamped
    /// recency-weighted failure share of the run; none when the run weighs nothing.
    fn draw_balanced(
        &self,
        run: std::ops::Range<usize>,
        n: usize,
        weights: &[f64],
        settings: &SamplingSettings,
        rng: &mut impl Rng,
        out: &mut Vec<usize>,
    ) {
        let total: f64 = weights[run.clone()].iter().sum();
        let (mut fail, mut succeed) = (Vec::new(), Vec::new());
        for i in run {
            if self.records[i].failed {
                fail.push(i);
            } else {
                succeed.push(i);
            }
        }
        if total <= 0.0 || n == 0 {
            return;
        }
        let failure_weight: f64 = fail.iter().map(|&i| weights[i]).sum();
        let natural = failure_weight / total;
        let n_fail = if fail.is_empty() {
            0
        } else if succeed.is_empty() {
            n
        } else {
            let share = natural.clamp(settings.min_failure_share, settings.max_failure_share);
            let rounded = (share * n as f64).round() as usize;
            if n >= 2 {
                rounded.clamp(1, n - 1)
            } else {
                rounded.min(n)
            }
        };
        draw_weighted(&fail, weights, n_fail, rng, out);
        draw_weighted(&succeed, weights, n - n_fail, rng, out);
    }
}

/// `total` split in proportion to `weights` into whole parts that sum to `total`: each part's
/// floor, then one more for the largest remainders (ties to the earlier part).
pub fn largest_remainder(total: usize, weights: &[f64]) -> Vec<usize> {
    let sum: f64 = weights.iter().sum();
    if sum <= 0.0 || weights.is_empty() {
        let mut parts = vec![0; weights.len()];
        if let Some(first) = parts.first_mut() {
            *first = total;
        }
        return parts;
    }
    let exact: Vec<f64> = weights.iter().map(|w| total as f64 * w / sum).collect();
    let mut parts: Vec<usize> = exact.iter().map(|e| e.floor() as usize).collect();
    let mut order: Vec<usize> = (0..weights.len()).collect();
    order.sort_by(|&a, &b| {
        let (ra, rb) = (exact[a] - parts[a] as f64, exact[b] - parts[b] as f64);
        rb.total_cmp(&ra).then(a.cmp(&b))
    });
    let short = total.saturating_sub(parts.iter().sum());
    for &k in order.iter().take(short) {
        parts[k] += 1;
    }
    parts
}

/// Draws `n` of `pool` with replacement, in proportion to `weights[pool[k]]`.
fn draw_weighted(
    pool: &[usize],
    weights: &[f64],
    n: usize,
    rng: &mut impl Rng,
    out: &mut Vec<usize>,
) {
    if pool.is_empty() || n == 0 {
        return;
    }
    let mut cumulative = Vec::with_capacity(pool.len());
    let mut sum = 0.0;
    for &i in pool {
        sum += weights[i];
        cumulative.push(sum);
    }
    for _ in 0..n {
        let u = rng.random::<f64>() * sum;
        let k = cumulative.partition_point(|&c| c <= u).min(pool.len() - 1);
        out.push(pool[k]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::Xoshiro256PlusPlus;

    fn record(failed: bool) -> EpisodeRecord {
        let mut r = EpisodeRecorder::default();
        r.push(&[1.0, 2.0], 0.5, 4);
        r.finish(failed, 1, 4, 2)
    }

    #[test]
    fn records_are_zero_padded_after_termination_and_labelled() {
        let mut recorder = EpisodeRecorder::default();
        for t in 0..3 {
            recorder.push(
                &[t as f32 + 1.0, -(t as f32) - 1.0],
                0.1 * (t + 1) as f32,
                5,
            );
        }
        let r = recorder.finish(true, 3, 5, 2);
        assert_eq!(
            r.states,
            vec![1.0, -1.0, 2.0, -2.0, 3.0, -3.0, 0.0, 0.0, 0.0, 0.0]
        );
        assert_eq!(r.phi, vec![0.1, 0.2, 0.3, 0.0, 0.0]);
        assert_eq!(r.length, 3);
        assert!(r.failed, "terminated at step 3 <= H = 5");
    }

    #[test]
    fn labels_follow_the_horizon_and_truncation_is_never_a_failure() {
        let mut recorder = EpisodeRecorder::default();
        for _ in 0..8 {
            recorder.push(&[1.0], 0.0, 5);
        }
        assert_eq!(recorder.len(), 5, "steps past H are not stored");
        let late = recorder.clone().finish(true, 8, 5, 1);
        assert!(
            !late.failed,
            "terminated at step 8 > H = 5: a success within the horizon"
        );
        assert_eq!(late.states, vec![1.0; 5]);
        let truncated = recorder.finish(false, 5, 5, 1);
        assert!(!truncated.failed, "truncation is not a failure");
    }

    #[test]
    fn the_store_is_bounded_and_keeps_the_newest() {
        let mut store = CoachDataset::new(3, 4, 2);
        for k in 0..5 {
            store.push(record(k % 2 == 0));
        }
        assert_eq!(store.len(), 3);
        let serials: Vec<u64> = store.records.iter().map(|r| r.serial).collect();
        assert_eq!(serials, vec![2, 3, 4]);
    }

    #[test]
    fn recency_weights_halve_every_half_life() {
        let mut store = CoachDataset::new(10, 4, 2);
        for _ in 0..5 {
            store.push(record(false));
        }
        let w = store.recency_weights(2.0);
        let expected = [0.25, 0.5f64.powf(1.5), 0.5, 0.5f64.sqrt(), 1.0];
        for (a, b) in w.iter().zip(expected) {
            assert!((a - b).abs() < 1e-12, "{w:?}");
        }
    }

    /// 7 / 3 by weight 0.7 / 0.3; 10 over 1, 1, 1 is 3.33 each, the one left over to the
    /// first; 10 over 1, 2, 2 is 2, 4, 4; zero weights put everything in the first part.
    #[test]
    fn largest_remainder_splits_by_hand() {
        assert_eq!(largest_remainder(10, &[0.7, 0.3]), vec![7, 3]);
        assert_eq!(largest_remainder(10, &[1.0, 1.0, 1.0]), vec![4, 3, 3]);
        assert_eq!(largest_remainder(10, &[1.0, 2.0, 2.0]), vec![2, 4, 4]);
        // 0.7, 4.2 and 2.1: floors 0, 4, 2, and the one left to the largest remainder, 0.7.
        assert_eq!(largest_remainder(7, &[0.1, 0.6, 0.3]), vec![1, 4, 2]);
        assert_eq!(largest_remainder(4, &[0.0, 0.0]), vec![4, 0]);
    }

    /// The oldest 10 records fail but for 2, the newest 10 succeed but for 2 (equal weights):
    /// over the whole store the failure share is 0.5, and most failures in a batch are old.
    /// With two age bins each half gets 10 of a batch of 20, and the share is held in each:
    /// 0.8 clamped to 0.7 in the old half (7 failures, 3 successes), 0.2 raised to 0.3 in the
    /// new (3 and 7).
    #[test]
    fn age_bins_hold_the_failure_share_within_each_run_of_ages() {
        let mut store = CoachDataset::new(1000, 4, 2);
        for k in 0..20 {
            let failed = if k < 10 { k >= 2 } else { k >= 18 };
            store.push(record(failed));
        }
        let settings = |age_bins| SamplingSettings {
            recency_half_life: 1e12,
            min_failure_share: 0.3,
            max_failure_share: 0.7,
            age_bins,
        };
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let count = |batch: &[usize], old: bool, failed: bool| {
            batch
                .iter()
                .filter(|&&i| (i < 10) == old && store.records[i].failed == failed)
                .count()
        };
        for _ in 0..20 {
            let batch = store.sample(20, &settings(2), &mut rng);
            assert_eq!(batch.len(), 20);
            assert_eq!(count(&batch, true, true), 7);
            assert_eq!(count(&batch, true, false), 3);
            assert_eq!(count(&batch, false, true), 3);
            assert_eq!(count(&batch, false, false), 7);
        }
        // One bin: 10 failures in all, 8 of the 10 failing records old.
        let mut old_failures = 0;
        for _ in 0..200 {
            let batch = store.sample(20, &settings(1), &mut rng);
            assert_eq!(count(&batch, true, true) + count(&batch, false, true), 10);
            old_failures += count(&batch, true, true);
        }
        let share = old_failures as f64 / 2000.0;
        assert!((share - 0.8).abs() < 0.05, "{share}");
        // More bins than records: one record per bin, every draw still made.
        let batch = store.sample(30, &settings(50), &mut rng);
        assert_eq!(batch.len(), 30);
    }

    /// 100 successes and 5 failures: the batch holds 30% failures (the floor), recency-weighted:
    /// with a half-life of 10 records, the oldest successes are drawn rarely.
    #[test]
    fn batches_hold_the_failure_share_and_favour_recent_records() {
        let mut store = CoachDataset::new(1000, 4, 2);
        for k in 0..105 {
            store.push(record(k % 21 == 20));
        }
        assert_eq!(store.failures(), 5);
        let settings = SamplingSettings {
            recency_half_life: 10.0,
            min_failure_share: 0.3,
            max_failure_share: 0.7,
            age_bins: 1,
        };
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
        let batch = store.sample(1000, &settings, &mut rng);
        assert_eq!(batch.len(), 1000);
        let fails = batch.iter().filter(|&&i| store.records[i].failed).count();
        assert_eq!(fails, 300);
        let old = batch
            .iter()
            .filter(|&&i| i < 50 && !store.records[i].failed)
            .count();
        let new = batch
            .iter()
            .filter(|&&i| i >= 55 && !store.records[i].failed)
            .count();
        assert!(new > 20 * old.max(1), "recent {new} vs old {old}");
        // Mostly failures: the share is capped at 70%.
        let mut store = CoachDataset::new(1000, 4, 2);
        for k in 0..20 {
            store.push(record(k != 3));
        }
        let batch = store.sample(100, &settings, &mut rng);
        assert_eq!(
            batch.iter().filter(|&&i| store.records[i].failed).count(),
            70
        );
    }
}
