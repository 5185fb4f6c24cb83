//! The rollout: accepted transitions per instance, and GAE.
//!
//! Each instance owns a time-ordered segment. Transitions arrive there only once their episode
//! is accepted (see [`crate::sampler`]): a rejected episode's prefix never enters the rollout, so
//! segments are contiguous in time except across whole rejected episodes, which always start
//! right after an episode end. GAE therefore never bootstraps across a gap.

/// One environment step as the learner sees it.
#[derive(Debug, Clone, PartialEq)]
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
}

impl Transition {
    /// The episode ended at this step (either way).
    pub fn episode_end(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// Accepted transitions of every instance since the last update.
#[derive(Debug, Clone, Default)]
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
