//! The time feature: how much of the episode's step limit is left, appended to the policy's
//! input (sb3_contrib's `TimeFeatureWrapper`; Pardo et al. 2018, "Time Limits in Reinforcement
//! Learning").
//!
//! Without it, a state 10 steps before the limit and the same state at the start look alike to
//! the critic, though only one of them has 990 steps of reward ahead. The wrapper counts the
//! steps taken since the reset, so the first observation of an episode carries 1 and the final
//! observation at the limit carries 0.

/// `1 - steps_taken / step_limit`: 1 at the reset, 0 at the step limit. Shape: a scalar in
/// `[0, 1]` for `steps_taken <= step_limit`.
pub fn time_feature(steps_taken: u32, step_limit: u32) -> f32 {
    1.0 - steps_taken as f32 / step_limit.max(1) as f32
}

/// The policy's raw (unnormalised) input: the observation, `[obs]`, followed by the time feature
/// when `step_limit` is set, `[obs + 1]`.
pub fn policy_input(observation: &[f32], steps_taken: u32, step_limit: Option<u32>) -> Vec<f32> {
    let mut input = Vec::with_capacity(observation.len() + 1);
    write_policy_input(observation, steps_taken, step_limit, &mut input);
    input
}

/// [`policy_input`] into `input`, reusing its allocation.
pub fn write_policy_input(
    observation: &[f32],
    steps_taken: u32,
    step_limit: Option<u32>,
    input: &mut Vec<f32>,
) {
    input.clear();
    input.extend_from_slice(observation);
    if let Some(limit) = step_limit {
        input.push(time_feature(steps_taken, limit));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_feature_falls_from_one_at_the_reset_to_zero_at_the_limit() {
        assert_eq!(time_feature(0, 1000), 1.0);
        assert_eq!(time_feature(250, 1000), 0.75);
        assert!((time_feature(999, 1000) - 0.001).abs() < 1e-6);
        assert_eq!(time_feature(1000, 1000), 0.0);
    }

    #[test]
    fn the_input_is_the_observation_with_the_feature_only_when_asked() {
        assert_eq!(policy_input(&[0.5, -2.0], 100, None), vec![0.5, -2.0]);
        assert_eq!(
            policy_input(&[0.5, -2.0], 100, Some(400)),
            vec![0.5, -2.0, 0.75]
        );
        // Written into a buffer, what was there before is replaced.
        let mut buffer = vec![9.0; 5];
        write_policy_input(&[0.5, -2.0], 300, Some(400), &mut buffer);
        assert_eq!(buffer, vec![0.5, -2.0, 0.25]);
    }
}
