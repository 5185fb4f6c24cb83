//! The rollout: accepted transitions per instance, and GAE.
//!
//! Each instance owns a time-ordered segment. Transitions arrive there only once their episode
//! is accepted (see [`crate::sampler`]): a rejected episode's prefix never enters the rollout, so
//! segments are contiguous in time except across whole rejected episodes, which always start
//! right after an episode end. GAE therefore never bootstraps across a gap.

use serde::{Deserialize, Serialize};

/// One environment step as the learner sees it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    /// Normalised observation fed to the policy, `[obs_dim]`.
    pub obs: Vec<f32>,
    /// Sampled (unclipped) action, `[act_dim]`.
    pub action: Vec<f32>,
    /// Log-probability of `action` under the acting policy.
    pub log_prob: f32,
    /// Value estimate of `obs` under the acting critic.
    pub value: f32,
    /// Reward, after reward scaling.
    pub reward: f32,
    /// The episode failed at this step: no bootstrap.
    pub terminated: bool,
    /// The episode hit the step limit at this step: bootstrap from the final observation.
    pub truncated: bool,
    /// Normalised final observation, present exactly when `truncated`.
    pub final_obs: Option<Vec<f32>>,
    /// The episode's scenario seed (for scoring scenarios, as Prioritized Level Replay does).
    pub scenario_seed: u64,
}

impl Transition {
    /// The episode ended at this step (either way).
    pub fn episode_end(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// Accepted transitions of every instance since the last update.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Rollout {
    /// One time-ordered segment per instance.
    pub segments: Vec<Vec<Transition>>,
}

impl Rollout {
    /// An empty rollout for `n_envs` instances.
    pub fn new(n_envs: usize) -> Self {
        Rollout {
            segments: vec![Vec::new(); n_envs],
        }
    }

    /// Total number of transitions.
    pub fn len(&self) -> usize {
        self.segments.iter().map(Vec::len).sum()
    }

    /// Whether no transition is stored.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Appends transitions to an instance's segment.
    pub fn extend(&mut self, instance: usize, transitions: impl IntoIterator<Item = Transition>) {
        self.segments[instance].extend(transitions);
    }

    /// Empties every segment, keeping their allocations.
    pub fn clear(&mut self) {
        self.segments.iter_mut().for_each(Vec::clear);
    }
}

/// A flattened training batch: `n` samples.
#[derive(Debug, Clone, Default)]
pub struct Batch {
    /// Observations, `[n, obs_dim]` row-major.
    pub obs: Vec<f32>,
    /// Actions, `[n, act_dim]` row-major.
    pub actions: Vec<f32>,
    /// Log-probabilities under the acting policy, `[n]`.
    pub log_probs: Vec<f32>,
    /// Values under the acting critic, `[n]`.
    pub values: Vec<f32>,
    /// GAE advantages, `[n]`.
    pub advantages: Vec<f32>,
    /// Value targets, `[n]`.
    pub returns: Vec<f32>,
}

impl Batch {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.log_probs.len()
    }

    /// Whether the batch is empty.
    pub fn is_empty(&self) -> bool {
        self.log_probs.is_empty()
    }
}

/// An observation whose value the learner needs besides the transitions' own: the final
/// observation of a truncated step, or the current observation of an instance whose episode
/// runs on past the rollout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bootstrap {
    /// `segments[instance][t].final_obs`.
    Final {
        /// The instance.
        instance: usize,
        /// The truncated step.
        t: usize,
    },
    /// The instance's current observation.
    Tail {
        /// The instance.
        instance: usize,
    },
}

/// The bootstrap values a rollout needs, in the order [`batch_with_gae`] takes them: per
/// instance, its truncated steps in time order, then its tail if its last episode goes on.
pub fn bootstrap_requests(rollout: &Rollout) -> Vec<Bootstrap> {
    let mut requests = Vec::new();
    for (instance, segment) in rollout.segments.iter().enumerate() {
        for (t, tr) in segment.iter().enumerate() {
            if tr.final_obs.is_some() {
                requests.push(Bootstrap::Final { instance, t });
            }
        }
        if segment.last().is_some_and(|last| !last.episode_end()) {
            requests.push(Bootstrap::Tail { instance });
        }
    }
    requests
}

/// Flattens the rollout into a batch (instance by instance, in time order) with GAE advantages
/// and returns. `bootstrap_values[k]` is V of the `k`-th of [`bootstrap_requests`]`(rollout)`.
pub fn batch_with_gae(
    rollout: &Rollout,
    bootstrap_values: &[f32],
    gamma: f32,
    lambda: f32,
) -> Batch {
    let requests = bootstrap_requests(rollout);
    assert_eq!(
        requests.len(),
        bootstrap_values.len(),
        "one bootstrap value per request"
    );
    let mut batch = Batch::default();
    let mut next_request = requests.iter().zip(bootstrap_values).peekable();
    for (instance, segment) in rollout.segments.iter().enumerate() {
        let n = segment.len();
        if n == 0 {
            continue;
        }
        let rewards: Vec<f32> = segment.iter().map(|t| t.reward).collect();
        let values: Vec<f32> = segment.iter().map(|t| t.value).collect();
        let terminated: Vec<bool> = segment.iter().map(|t| t.terminated).collect();
        let episode_end: Vec<bool> = segment.iter().map(|t| t.episode_end()).collect();
        // Inside an episode V(s_{t+1}) is the next transition's own value.
        let mut next_values: Vec<f32> = (0..n)
            .map(|t| if t + 1 < n { values[t + 1] } else { 0.0 })
            .collect();
        while let Some(&(request, &value)) = next_request.peek() {
            match *request {
                Bootstrap::Final { instance: i, t } if i == instance => next_values[t] = value,
                Bootstrap::Tail { instance: i } if i == instance => next_values[n - 1] = value,
                _ => break,
            }
            next_request.next();
        }
        let (advantages, returns) = gae(
            &rewards,
            &values,
            &next_values,
            &terminated,
            &episode_end,
            gamma,
            lambda,
        );
        for tr in segment {
            batch.obs.extend_from_slice(&tr.obs);
            batch.actions.extend_from_slice(&tr.action);
            batch.log_probs.push(tr.log_prob);
            batch.values.push(tr.value);
        }
        batch.advantages.extend(advantages);
        batch.returns.extend(returns);
    }
    batch
}

/// Generalised advantage estimation over one time-ordered segment.
///
/// - `values[t]`: V(s_t) under the acting critic.
/// - `next_values[t]`: V(s_{t+1}): the next step's value inside an episode, V(final observation)
///   on truncation, V(current observation) for the segment's last step if its episode goes on.
///   Ignored where `terminated[t]`.
/// - `terminated[t]`: failure at step t, so the future is worth 0.
/// - `episode_end[t]`: terminated or truncated at step t; stops the advantage recursion.
///
/// `delta_t = r_t + gamma * next_value_t * (1 - terminated_t) - V_t` and
/// `A_t = delta_t + gamma * lambda * (1 - episode_end_t) * A_{t+1}`. Returns `(advantages,
/// returns)` with `returns = advantages + values`.
pub fn gae(
    rewards: &[f32],
    values: &[f32],
    next_values: &[f32],
    terminated: &[bool],
    episode_end: &[bool],
    gamma: f32,
    lambda: f32,
) -> (Vec<f32>, Vec<f32>) {
    let n = rewards.len();
    assert!(
        values.len() == n
            && next_values.len() == n
            && terminated.len() == n
            && episode_end.len() == n,
        "gae: all inputs must have the same length"
    );
    let mut advantages = vec![0.0f32; n];
    let mut next_advantage = 0.0f32;
    for t in (0..n).rev() {
        let bootstrap = if terminated[t] { 0.0 } else { next_values[t] };
        let delta = rewards[t] + gamma * bootstrap - values[t];
        let carry = if episode_end[t] { 0.0 } else { next_advantage };
        advantages[t] = delta + gamma * lambda * carry;
        next_advantage = advantages[t];
    }
    let returns = advantages.iter().zip(values).map(|(a, v)| a + v).collect();
    (advantages, returns)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(reward: f32, value: f32, terminated: bool, final_obs: Option<f32>) -> Transition {
        Transition {
            obs: vec![value],
            action: vec![0.0],
            log_prob: 0.0,
            value,
            reward,
            terminated,
            truncated: final_obs.is_some(),
            final_obs: final_obs.map(|v| vec![v]),
            scenario_seed: 0,
        }
    }

    /// Instance 0: a step, a truncation (V(final) = 2.0), then a step whose episode runs past
    /// the rollout (V(current) = 0.5). Instance 1: a step, then a failure. Instance 2: nothing.
    #[test]
    fn the_batch_bootstraps_at_truncation_and_at_the_rollouts_tail_by_hand() {
        let mut rollout = Rollout::new(3);
        rollout.extend(
            0,
            [
                step(1.0, 0.2, false, None),
                step(1.0, 0.4, false, Some(9.0)),
                step(3.0, 0.6, false, None),
            ],
        );
        rollout.extend(1, [step(2.0, 0.1, false, None), step(1.0, 0.3, true, None)]);
        let requests = bootstrap_requests(&rollout);
        assert_eq!(
            requests,
            vec![
                Bootstrap::Final { instance: 0, t: 1 },
                Bootstrap::Tail { instance: 0 }
            ]
        );
        let batch = batch_with_gae(&rollout, &[2.0, 0.5], 0.9, 0.8);
        // Instance 0, backwards:
        //   t=2: delta = 3 + 0.9 * 0.5 - 0.6 = 2.85;                A = 2.85
        //   t=1: delta = 1 + 0.9 * 2.0 - 0.4 = 2.4; episode ends;   A = 2.4
        //   t=0: delta = 1 + 0.9 * 0.4 - 0.2 = 1.16;                A = 1.16 + 0.72 * 2.4 = 2.888
        // Instance 1:
        //   t=1: delta = 1 - 0.3 = 0.7 (terminated: no bootstrap);  A = 0.7
        //   t=0: delta = 2 + 0.9 * 0.3 - 0.1 = 2.17;                A = 2.17 + 0.72 * 0.7 = 2.674
        let expected = [2.888, 2.4, 2.85, 2.674, 0.7];
        assert_eq!(batch.len(), 5);
        for (a, e) in batch.advantages.iter().zip(expected) {
            assert!(
                (a - e).abs() < 1e-5,
                "{:?} vs {expected:?}",
                batch.advantages
            );
        }
        for (k, e) in expected.iter().enumerate() {
            let r = batch.returns[k] - batch.values[k];
            assert!((r - e).abs() < 1e-5, "returns = advantages + values");
        }
        assert_eq!(
            batch.obs,
            vec![0.2, 0.4, 0.6, 0.1, 0.3],
            "instance by instance"
        );
    }

    /// Five steps: an episode that terminates at t=1, then one truncated at t=3, then one still
    /// running at t=4 (bootstrapped from the current observation's value 0.5).
    #[test]
    fn gae_handles_termination_and_truncation_by_hand() {
        let gamma = 0.9f32;
        let lambda = 0.8f32;
        let rewards = [1.0, 2.0, 0.5, 1.0, 3.0];
        let values = [0.2, 0.4, 0.1, 0.3, 0.6];
        // t=0 -> V(s1)=0.4; t=1 terminated (ignored, put junk there); t=2 -> V(s3)=0.3;
        // t=3 truncated -> V(final)=2.0; t=4 tail -> V(current)=0.5.
        let next_values = [0.4, 99.0, 0.3, 2.0, 0.5];
        let terminated = [false, true, false, false, false];
        let episode_end = [false, true, false, true, false];
        let (adv, ret) = gae(
            &rewards,
            &values,
            &next_values,
            &terminated,
            &episode_end,
            gamma,
            lambda,
        );
        // Hand computation:
        // t=4: delta = 3 + 0.9*0.5 - 0.6 = 2.85;              A4 = 2.85
        // t=3: delta = 1 + 0.9*2.0 - 0.3 = 2.5; end -> no carry; A3 = 2.5
        // t=2: delta = 0.5 + 0.9*0.3 - 0.1 = 0.67;            A2 = 0.67 + 0.72*2.5 = 2.47
        // t=1: delta = 2 + 0 - 0.4 = 1.6; end -> no carry;    A1 = 1.6
        // t=0: delta = 1 + 0.9*0.4 - 0.2 = 1.16;              A0 = 1.16 + 0.72*1.6 = 2.312
        let expected = [2.312, 1.6, 2.47, 2.5, 2.85];
        for (a, e) in adv.iter().zip(expected) {
            assert!((a - e).abs() < 1e-5, "{adv:?} vs {expected:?}");
        }
        for t in 0..5 {
            assert!((ret[t] - (expected[t] + values[t])).abs() < 1e-5);
        }
    }

    #[test]
    fn gae_with_lambda_one_is_the_discounted_return_minus_value() {
        let rewards = [1.0, 1.0, 1.0];
        let values = [0.0, 0.0, 0.0];
        let next_values = [0.0, 0.0, 0.0];
        let terminated = [false, false, true];
        let episode_end = [false, false, true];
        let (adv, _) = gae(
            &rewards,
            &values,
            &next_values,
            &terminated,
            &episode_end,
            0.5,
            1.0,
        );
        assert_eq!(adv, vec![1.75, 1.5, 1.0]);
    }
}
