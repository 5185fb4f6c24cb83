//! Prioritized Level Replay (Jiang et al. 2021) over scenario seeds, for an unbounded seed space
//! as in the level sampler of `facebookresearch/dcd` (`sample_full_distribution`).
//!
//! A draw either replays a buffered seed or takes a new one. A new seed is *staged* until its
//! first episode is scored; it then enters the buffer of the best-scored seeds (while there is
//! room, or in place of the seed with the least replay weight if it scores at least as high).
//! Replay happens with probability `min(fill, replay_prob)` once the buffer is `rho` full (dcd's
//! proportionate schedule), and picks a buffered seed from
//! `(1 - c) * P_rank + c * P_staleness`: `P_rank ∝ (1 / rank)^(1 / temperature)` of its score
//! (rank 1 the highest), `P_staleness ∝` the draws since it was last drawn.
//!
//! Scores come from the learner: after each update every instance's segment of each episode
//! in the batch is scored by its mean positive value loss, `mean(max(A_t, 0))` of its GAE
//! advantages, and that score replaces the seed's (dcd's `alpha = 1`). A segment that is only
//! part of an episode is scored as it is, since the next rollout is collected by a new policy
//! (dcd's `after_update` does the same).

use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

use crate::config::PlrConfig;
use crate::rl::rollout::Rollout;

/// The mean positive value loss of one segment of an episode in a batch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentScore {
    /// The episode's scenario seed.
    pub seed: u64,
    /// `mean(max(A_t, 0))` over the segment's transitions.
    pub score: f64,
    /// Transitions in the segment.
    pub steps: usize,
}

/// Splits a rollout into its episode segments (an instance's transitions up to an episode end
/// or a change of seed) and scores each from `advantages`, which are in the batch's order: the
/// instances' segments one after another.
pub fn segment_scores(rollout: &Rollout, advantages: &[f32]) -> Vec<SegmentScore> {
    let mut scores = Vec::new();
    let mut offset = 0;
    for segment in &rollout.segments {
        let mut start = 0;
        for t in 0..segment.len() {
            let last = t + 1 == segment.len()
                || segment[t].episode_end()
                || segment[t + 1].scenario_seed != segment[t].scenario_seed;
            if last {
                let adv = &advantages[offset + start..offset + t + 1];
                let positive: f64 = adv.iter().map(|&a| a.max(0.0) as f64).sum();
                scores.push(SegmentScore {
                    seed: segment[start].scenario_seed,
                    score: positive / adv.len() as f64,
                    steps: adv.len(),
                });
                start = t + 1;
            }
        }
        offset += segment.len();
    }
    scores
}

/// The rank weights `(1 / rank)^(1 / temperature)` of `scores` (rank 1 the highest; ties in
/// index order), normalised to sum to 1.
pub fn rank_weights(scores: &[f64], temperature: f64) -> Vec<f64> {
    let mut order: Vec<usize> = (0..scores.len()).collect();
    order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
    let mut weights = vec![0.0; scores.len()];
    for (rank, &i) in order.iter().enumerate() {
        weights[i] = (1.0 / (rank + 1) as f64).powf(1.0 / temperature);
    }
    normalised(weights)
}

/// The staleness weights: proportional to `staleness`, uniform when all are 0.
pub fn staleness_weights(staleness: &[f64]) -> Vec<f64> {
    if staleness.iter().sum::<f64>() <= 0.0 {
        return vec![1.0 / staleness.len() as f64; staleness.len()];
    }
    normalised(staleness.to_vec())
}

fn normalised(mut weights: Vec<f64>) -> Vec<f64> {
    let total: f64 = weights.iter().sum();
    if total > 0.0 {
        weights.iter_mut().for_each(|w| *w /= total);
    }
    weights
}

/// A seed in the buffer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Buffered {
    seed: u64,
    score: f64,
    /// The draw count when it was last drawn (or staged).
    last_drawn: u64,
}

/// The level sampler: the buffer, the staged seeds, and the draws.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LevelSampler {
    config: PlrConfig,
    buffer: Vec<Buffered>,
    index: HashMap<u64, usize>,
    /// Staged new seeds and the draw count when they were drawn.
    staged: HashMap<u64, u64>,
    draws: u64,
    replays: u64,
    rng: Xoshiro256PlusPlus,
}

impl LevelSampler {
    /// An empty sampler whose replay decisions and picks draw from `seed`.
    pub fn new(config: PlrConfig, seed: u64) -> Self {
        LevelSampler {
            config,
            buffer: Vec::new(),
            index: HashMap::new(),
            staged: HashMap::new(),
            draws: 0,
            replays: 0,
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
        }
    }

    /// Share of the buffer in use.
    pub fn fill(&self) -> f64 {
        self.buffer.len() as f64 / self.config.buffer_size as f64
    }

    /// Draws so far, and how many of them were replays.
    pub fn draws(&self) -> (u64, u64) {
        (self.draws, self.replays)
    }

    /// The replay distribution over the buffer, in buffer order.
    pub fn replay_weights(&self) -> Vec<f64> {
        let scores: Vec<f64> = self.buffer.iter().map(|b| b.score).collect();
        let staleness: Vec<f64> = self
            .buffer
            .iter()
            .map(|b| (self.draws - b.last_drawn) as f64)
            .collect();
        let c = self.config.staleness_coef;
        rank_weights(&scores, self.config.temperature)
            .into_iter()
            .zip(staleness_weights(&staleness))
            .map(|(rank, stale)| (1.0 - c) * rank + c * stale)
            .collect()
    }

    /// The scenario of the next episode: a replayed seed, or `fresh` (a seed not drawn before).
    pub fn draw(&mut self, fresh: u64) -> u64 {
        self.draws += 1;
        let fill = self.fill();
        let replay = !self.buffer.is_empty()
            && fill >= self.config.rho
            && self.rng.random::<f64>() < fill.min(self.config.replay_prob);
        if replay {
            let weights = self.replay_weights();
            let mut u = self.rng.random::<f64>();
            let mut pick = weights.len() - 1;
            for (i, w) in weights.iter().enumerate() {
                if u < *w {
                    pick = i;
                    break;
                }
                u -= w;
            }
            self.replays += 1;
            self.buffer[pick].last_drawn = self.draws;
            return self.buffer[pick].seed;
        }
        self.staged.entry(fresh).or_insert(self.draws);
        fresh
    }

    /// Takes a scored segment: a buffered seed's score is replaced; a staged seed enters the
    /// buffer if there is room or it scores at least as high as the seed it would replace (the
    /// one with the least replay weight). Seeds neither staged nor buffered are ignored.
    pub fn update(&mut self, segment: &SegmentScore) {
        if let Some(&i) = self.index.get(&segment.seed) {
            self.buffer[i].score = segment.score;
            return;
        }
        let Some(drawn_at) = self.staged.remove(&segment.seed) else {
            return;
        };
        let entry = Buffered {
            seed: segment.seed,
            score: segment.score,
            last_drawn: drawn_at,
        };
        if self.buffer.len() < self.config.buffer_size {
            self.index.insert(entry.seed, self.buffer.len());
            self.buffer.push(entry);
            return;
        }
        let weights = self.replay_weights();
        let weakest = (0..weights.len())
            .min_by(|&a, &b| weights[a].total_cmp(&weights[b]))
            .expect("a full buffer is not empty");
        if self.buffer[weakest].score <= entry.score {
            self.index.remove(&self.buffer[weakest].seed);
            self.index.insert(entry.seed, weakest);
            self.buffer[weakest] = entry;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::rollout::Transition;

    fn config(buffer_size: usize, replay_prob: f64, rho: f64) -> PlrConfig {
        PlrConfig {
            replay_prob,
            rho,
            buffer_size,
            temperature: 0.1,
            staleness_coef: 0.1,
        }
    }

    fn step(seed: u64, end: bool) -> Transition {
        Transition {
            obs: vec![0.0],
            action: vec![0.0],
            log_prob: 0.0,
            value: 0.0,
            reward: 0.0,
            terminated: end,
            truncated: false,
            final_obs: None,
            scenario_seed: seed,
        }
    }

    #[test]
    fn segments_split_at_episode_ends_and_are_scored_by_positive_advantage() {
        // Instance 0: an episode of seed 7 ending after 2 steps, then seed 7 again (a replay)
        // for 1 step; instance 1: seed 9 for 3 steps, continuing past the rollout.
        let rollout = Rollout {
            segments: vec![
                vec![step(7, false), step(7, true), step(7, false)],
                vec![step(9, false), step(9, false), step(9, false)],
            ],
        };
        let advantages = [1.0, -3.0, 0.5, 2.0, 4.0, -6.0];
        let scores = segment_scores(&rollout, &advantages);
        let expected = [(7, 0.5, 2), (7, 0.5, 1), (9, 2.0, 3)];
        assert_eq!(scores.len(), 3);
        for (s, (seed, score, steps)) in scores.iter().zip(expected) {
            assert_eq!((s.seed, s.steps), (seed, steps));
            assert!((s.score - score).abs() < 1e-12, "{s:?}");
        }
    }

    #[test]
    fn rank_weights_by_hand() {
        // Scores 0.2, 0.9, 0.5: ranks 3, 1, 2. Temperature 1: weights 1/3, 1, 1/2, over 11/6.
        let w = rank_weights(&[0.2, 0.9, 0.5], 1.0);
        let expected = [2.0 / 11.0, 6.0 / 11.0, 3.0 / 11.0];
        for (a, b) in w.iter().zip(expected) {
            assert!((a - b).abs() < 1e-12);
        }
        // Temperature 0.5: (1/rank)^2 = 1/9, 1, 1/4 over 49/36.
        let w = rank_weights(&[0.2, 0.9, 0.5], 0.5);
        assert!((w[1] - 36.0 / 49.0).abs() < 1e-12);
        assert!((w[0] - 4.0 / 49.0).abs() < 1e-12);
        assert_eq!(staleness_weights(&[0.0, 0.0]), vec![0.5, 0.5]);
        assert_eq!(staleness_weights(&[1.0, 3.0]), vec![0.25, 0.75]);
    }

    #[test]
    fn staged_seeds_enter_the_buffer_and_the_best_scored_stay() {
        let mut plr = LevelSampler::new(config(2, 0.0, 1.0), 1);
        assert_eq!(plr.draw(10), 10, "an empty buffer: a new seed");
        assert_eq!(plr.draw(11), 11);
        assert_eq!(plr.draw(12), 12);
        let score = |seed, score| SegmentScore {
            seed,
            score,
            steps: 4,
        };
        plr.update(&score(10, 0.3));
        plr.update(&score(11, 0.1));
        assert_eq!(plr.fill(), 1.0);
        // Full: 12 replaces the weaker (11) only if it scores at least as high.
        plr.update(&score(12, 0.05));
        let seeds: Vec<u64> = plr.buffer.iter().map(|b| b.seed).collect();
        assert_eq!(seeds, vec![10, 11]);
        assert_eq!(plr.draw(13), 13);
        plr.update(&score(13, 0.2));
        let seeds: Vec<u64> = plr.buffer.iter().map(|b| b.seed).collect();
        assert_eq!(seeds, vec![10, 13]);
        // A buffered seed's score is replaced; an unknown one is ignored.
        plr.update(&score(10, 0.01));
        assert_eq!(plr.buffer[0].score, 0.01);
        plr.update(&score(99, 5.0));
        assert_eq!(plr.buffer.len(), 2);
    }

    #[test]
    fn replays_start_at_rho_and_follow_rank_and_staleness() {
        let mut plr = LevelSampler::new(config(4, 1.0, 0.5), 3);
        plr.draw(1);
        plr.update(&SegmentScore {
            seed: 1,
            score: 1.0,
            steps: 1,
        });
        assert_eq!(plr.draw(2), 2, "a quarter full, below rho: no replay");
        plr.update(&SegmentScore {
            seed: 2,
            score: 0.0,
            steps: 1,
        });
        // Half full: replay with probability min(0.5, 1.0). Weights: rank (temperature 0.1)
        // 1 : 2^-10 for seeds 1, 2; staleness (draws since last drawn: 2 - 1 and 2 - 2).
        let w = plr.replay_weights();
        let rank1 = 1.0 / (1.0 + 2f64.powi(-10));
        assert!((w[0] - (0.9 * rank1 + 0.1 * 1.0)).abs() < 1e-12, "{w:?}");
        assert!((w[1] - (0.9 * (1.0 - rank1) + 0.1 * 0.0)).abs() < 1e-12);
        let mut replayed = 0;
        let mut of_seed_1 = 0;
        for fresh in 100..2100 {
            let drawn = plr.draw(fresh);
            if drawn != fresh {
                replayed += 1;
                of_seed_1 += (drawn == 1) as usize;
            }
        }
        assert!(
            (800..1200).contains(&replayed),
            "about half replayed: {replayed}"
        );
        assert!(
            of_seed_1 as f64 > 0.85 * replayed as f64,
            "{of_seed_1} of {replayed}"
        );
        assert_eq!(plr.draws(), (2002, replayed as u64));
    }

    #[test]
    fn the_same_seed_gives_the_same_draws() {
        let run = || {
            let mut plr = LevelSampler::new(config(3, 0.9, 0.0), 42);
            (0..50)
                .map(|i| {
                    let s = plr.draw(1000 + i);
                    plr.update(&SegmentScore {
                        seed: s,
                        score: (s % 7) as f64,
                        steps: 1,
                    });
                    s
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(run(), run());
    }
}
