//! The Learn stage: a PPO update once the rollout holds a full batch of accepted transitions.

use bevy::prelude::*;
use std::time::Instant;

use crate::agent::{Agent, AgentState, UpdateLog, UpdateRecord};
use crate::env::{EnvInstance, Observation};
use crate::error::Result;
use crate::pipeline::StepCounters;
use crate::policy::{tensor2, to_vec1};
use crate::ppo::Batch;
use crate::rollout::gae;

/// Error from the learner, kept for the driver to report (a NaN loss, say). Training stops at
/// the next step with the message; nothing already written is lost.
#[derive(Resource, Debug, Default)]
pub struct LearnerFault(pub Option<String>);

/// Runs a PPO update when the rollout holds `n_steps * n_envs` accepted transitions.
pub fn learn(
    mut agent: ResMut<Agent>,
    counters: Res<StepCounters>,
    mut log: ResMut<UpdateLog>,
    mut fault: ResMut<LearnerFault>,
    instances: Query<(&EnvInstance, &Observation)>,
) {
    let agent = agent.state();
    let batch_target = agent.ppo.n_steps * agent.pending.len();
    if fault.0.is_some() || agent.rollout.len() < batch_target {
        return;
    }
    let mut current_obs = vec![Vec::new(); agent.pending.len()];
    for (instance, obs) in &instances {
        current_obs[instance.index] = obs.0.clone();
    }
    let started = Instant::now();
    match update(agent, &counters, &current_obs) {
        Ok(record) => log.records.push(UpdateRecord {
            seconds: started.elapsed().as_secs_f64(),
            ..record
        }),
        Err(error) => fault.0 = Some(error.to_string()),
    }
}

/// The learning rate after `env_steps` of a run with a budget of `budget` steps: `base`, falling
/// linearly to 0 at the budget when `anneal` is set (CleanRL's schedule). A run that continues a
/// checkpoint counts its own steps against its own budget.
pub fn annealed_learning_rate(base: f64, anneal: bool, env_steps: u64, budget: u64) -> f64 {
    if !anneal {
        return base;
    }
    base * (1.0 - env_steps as f64 / budget.max(1) as f64).max(0.0)
}

/// GAE over the rollout, then the PPO epochs; clears the rollout and refreshes the acting model.
fn update(
    agent: &mut AgentState,
    counters: &StepCounters,
    current_obs: &[Vec<f32>],
) -> Result<UpdateRecord> {
    let batch = build_batch(agent, current_obs);
    let lr = annealed_learning_rate(
        agent.ppo.learning_rate,
        agent.ppo.anneal_lr,
        counters.env_steps_total,
        agent.total_steps,
    );
    let learner = agent
        .learner
        .as_mut()
        .expect("learn runs only in training mode");
    let stats = learner.update(&batch, &agent.ppo, lr, &mut agent.update_rng)?;
    agent.rollout.clear();
    agent.refresh_acting_model();
    agent.updates += 1;
    Ok(UpdateRecord {
        update: agent.updates,
        batch_size: batch.len(),
        stats,
        seconds: 0.0,
    })
}

/// Flattens the rollout into a batch with GAE advantages. Values needed for bootstrapping (final
/// observations of truncated episodes, and the current observation of instances whose episode
/// continues past the rollout) are computed in one critic forward.
pub fn build_batch(agent: &AgentState, current_obs: &[Vec<f32>]) -> Batch {
    let obs_dim = agent.shape.observation_dim;
    // Collect every observation that needs a bootstrap value.
    let mut boot_obs: Vec<f32> = Vec::new();
    let mut boot_count = 0usize;
    let mut tail_slot = vec![None; agent.rollout.segments.len()];
    let mut final_slots = Vec::new();
    for (instance, segment) in agent.rollout.segments.iter().enumerate() {
        for (t, tr) in segment.iter().enumerate() {
            if let Some(final_obs) = &tr.final_obs {
                boot_obs.extend_from_slice(final_obs);
                final_slots.push((instance, t, boot_count));
                boot_count += 1;
            }
        }
        if let Some(last) = segment.last()
            && !last.episode_end()
        {
            boot_obs.extend(agent.normalized(&current_obs[instance]));
            tail_slot[instance] = Some(boot_count);
            boot_count += 1;
        }
    }
    let boot_values = if boot_count > 0 {
        to_vec1(
            agent
                .acting
                .value(tensor2(boot_obs, boot_count, obs_dim, &agent.acting_device)),
        )
    } else {
        Vec::new()
    };

    let mut batch = Batch::default();
    let mut final_iter = final_slots.into_iter().peekable();
    for (instance, segment) in agent.rollout.segments.iter().enumerate() {
        let n = segment.len();
        if n == 0 {
            continue;
        }
        let rewards: Vec<f32> = segment.iter().map(|t| t.reward).collect();
        let values: Vec<f32> = segment.iter().map(|t| t.value).collect();
        let terminated: Vec<bool> = segment.iter().map(|t| t.terminated).collect();
        let episode_end: Vec<bool> = segment.iter().map(|t| t.episode_end()).collect();
        let mut next_values = vec![0.0f32; n];
        for t in 0..n {
            next_values[t] = if t + 1 < n { values[t + 1] } else { 0.0 };
        }
        while let Some(&(i, t, slot)) = final_iter.peek() {
            if i != instance {
                break;
            }
            next_values[t] = boot_values[slot];
            final_iter.next();
        }
        if let Some(slot) = tail_slot[instance] {
            next_values[n - 1] = boot_values[slot];
        }
        let (advantages, returns) = gae(
            &rewards,
            &values,
            &next_values,
            &terminated,
            &episode_end,
            agent.ppo.gamma,
            agent.ppo.gae_lambda,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_learning_rate_falls_linearly_to_zero_at_the_budget() {
        assert_eq!(annealed_learning_rate(3e-4, true, 0, 1000), 3e-4);
        assert!((annealed_learning_rate(3e-4, true, 250, 1000) - 2.25e-4).abs() < 1e-15);
        assert_eq!(annealed_learning_rate(3e-4, true, 1000, 1000), 0.0);
        // Past the budget (steps come in jumps of n_envs) it stays at 0.
        assert_eq!(annealed_learning_rate(3e-4, true, 1200, 1000), 0.0);
        assert_eq!(annealed_learning_rate(3e-4, false, 900, 1000), 3e-4);
    }
}
