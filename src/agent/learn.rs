//! The Learn stage: a PPO update once the rollout holds a full batch of accepted transitions.

use bevy::prelude::*;
use std::time::Instant;

use crate::agent::state::{Agent, AgentState, LearnerFault, UpdateLog, UpdateRecord};
use crate::env::{EnvInstance, Observation};
use crate::episode::{Episode, ScenarioSource, StepCounters};
use crate::error::Result;
use crate::level_replay::{LevelSampler, segment_scores};
use crate::rl::policy::{tensor2, to_vec1};
use crate::rl::rollout::{Batch, Bootstrap, batch_with_gae, bootstrap_requests};

/// Learn stage: one PPO iteration of CleanRL's `ppo_continuous_action.py` loop, spread over the
/// stages. The collection phase is the App's own loop: every `app.update()` runs Act (the
/// policy samples actions for all instances in one batch) through Record (accepted
/// transitions enter the rollout), so this system finds the rollout growing by up to `n_envs`
/// transitions per step. Once it holds `n_steps * n_envs`, one update bootstraps, computes GAE
/// and runs the epochs of minibatches.
pub fn learn(
    mut agent: ResMut<Agent>,
    counters: Res<StepCounters>,
    mut log: ResMut<UpdateLog>,
    mut fault: ResMut<LearnerFault>,
    mut scenarios: ResMut<ScenarioSource>,
    instances: Query<(&EnvInstance, &Observation, &Episode)>,
) {
    let agent = agent.state();
    let batch_target = agent.ppo.n_steps * agent.pending.len();
    if fault.0.is_some() || agent.rollout.len() < batch_target {
        return;
    }
    let mut current_inputs = vec![Vec::new(); agent.pending.len()];
    for (instance, obs, episode) in &instances {
        current_inputs[instance.index] = agent.raw_input(&obs.0, episode.step);
    }
    let started = Instant::now();
    match update(agent, &counters, &current_inputs, scenarios.level_sampler()) {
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
    annealed(base, anneal, env_steps, budget)
}

/// The PPO clipping coefficient after `env_steps` of a `budget`: `base` throughout, or (with
/// `anneal`) falling linearly from `base` to 0 at the budget, as the learning rate does.
pub fn annealed_clip(base: f32, anneal: bool, env_steps: u64, budget: u64) -> f32 {
    annealed(base as f64, anneal, env_steps, budget) as f32
}

fn annealed(base: f64, anneal: bool, env_steps: u64, budget: u64) -> f64 {
    if !anneal {
        return base;
    }
    base * (1.0 - env_steps as f64 / budget.max(1) as f64).max(0.0)
}

/// One PPO update on the full rollout: bootstrap and GAE, then the epochs of minibatches; clears
/// the rollout and refreshes the acting model. With Prioritized Level Replay the scenarios of
/// the batch are scored from its advantages first.
fn update(
    agent: &mut AgentState,
    counters: &StepCounters,
    current_inputs: &[Vec<f32>],
    level_sampler: Option<&mut LevelSampler>,
) -> Result<UpdateRecord> {
    // Bootstrap values and GAE: advantages and returns for every accepted transition.
    let batch = build_batch(agent, current_inputs);
    if let Some(levels) = level_sampler {
        for segment in segment_scores(&agent.rollout, &batch.advantages) {
            levels.update(&segment);
        }
    }
    // Learning-rate annealing over the run's step budget (rejected prefixes included).
    let lr = annealed_learning_rate(
        agent.ppo.learning_rate,
        agent.ppo.anneal_lr,
        counters.env_steps_total,
        agent.total_steps,
    );
    // Optimise: `n_epochs` epochs of shuffled minibatches (clipped surrogate, value loss,
    // entropy bonus, gradient clipping, Adam), stopped early by `target_kl`.
    let clip = annealed_clip(
        agent.ppo.clip_coef,
        agent.ppo.anneal_clip,
        counters.env_steps_total,
        agent.total_steps,
    );
    let learner = agent
        .learner
        .as_mut()
        .expect("learn runs only in training mode");
    let stats = learner.update(&batch, &agent.ppo, lr, clip, &mut agent.update_rng)?;
    // The next rollout is collected by the updated policy.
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

/// Flattens the rollout into a batch with GAE advantages. The values needed for bootstrapping
/// (final observations of truncated episodes, and the current raw policy input of instances
/// whose episode continues past the rollout, `current_inputs[instance]`) come from one critic
/// forward over all of them.
pub fn build_batch(agent: &AgentState, current_inputs: &[Vec<f32>]) -> Batch {
    let obs_dim = agent.shape.input_dim();
    let requests = bootstrap_requests(&agent.rollout);
    let mut boot_obs: Vec<f32> = Vec::with_capacity(requests.len() * obs_dim);
    for request in &requests {
        match *request {
            Bootstrap::Final { instance, t } => boot_obs.extend_from_slice(
                agent.rollout.segments[instance][t]
                    .final_obs
                    .as_ref()
                    .expect("a final request has a final observation"),
            ),
            Bootstrap::Tail { instance } => {
                boot_obs.extend(agent.normalized(&current_inputs[instance]))
            }
        }
    }
    let boot_values = if requests.is_empty() {
        Vec::new()
    } else {
        to_vec1(agent.acting.value(tensor2(
            boot_obs,
            requests.len(),
            obs_dim,
            &agent.acting_device,
        )))
    };
    batch_with_gae(
        &agent.rollout,
        &boot_values,
        agent.ppo.gamma,
        agent.ppo.gae_lambda,
    )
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

    #[test]
    fn the_clip_coefficient_falls_linearly_to_zero_only_when_annealed() {
        // rl-baselines3-zoo's `lin_0.4`: 0.4 * (1 - progress).
        assert_eq!(annealed_clip(0.4, true, 0, 2000), 0.4);
        assert_eq!(annealed_clip(0.4, true, 500, 2000), 0.3);
        assert_eq!(annealed_clip(0.4, true, 1500, 2000), 0.1);
        assert_eq!(annealed_clip(0.4, true, 2500, 2000), 0.0);
        assert_eq!(annealed_clip(0.2, false, 1500, 2000), 0.2);
    }
}
