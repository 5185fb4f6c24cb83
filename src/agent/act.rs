//! The Act stage: one batched policy forward for every running instance.

use bevy::prelude::*;
use rand_distr::{Distribution, StandardNormal};

use crate::agent::state::{Agent, AgentMode, PolicyStep};
use crate::env::{Action, EnvInstance, Observation, ResetRequest};
use crate::episode::{Episode, is_running};
use crate::rl::gsde::{gsde_log_std, gsde_noise};
use crate::rl::policy::{gaussian_log_prob, tensor2, to_vec, to_vec1};

/// `Startup`: gives every instance a [`PolicyStep`] slot.
pub fn attach_policy_steps(mut commands: Commands, instances: Query<Entity, With<EnvInstance>>) {
    for entity in &instances {
        commands.entity(entity).insert(PolicyStep::default());
    }
}

/// Reads the observations of all running instances as one `[K, obs_dim]` batch (instance index
/// order), normalises them, runs actor and critic once, and writes each instance's [`Action`]
/// (clipped to [-1, 1]) and [`PolicyStep`]. Training samples from the Gaussian (with gSDE,
/// through the instance's exploration matrix); evaluation takes its mean. Instances that are not running get a zero action.
pub fn act(
    mut agent: ResMut<Agent>,
    mut instances: Query<(
        &EnvInstance,
        &Episode,
        &ResetRequest,
        &Observation,
        &mut Action,
        &mut PolicyStep,
    )>,
) {
    let agent = agent.state();
    let input_dim = agent.shape.input_dim();
    let act_dim = agent.shape.action_dim;
    let mut rows: Vec<_> = instances.iter_mut().collect();
    rows.sort_by_key(|row| row.0.index);

    let mut batch = Vec::with_capacity(rows.len() * input_dim);
    let mut running = Vec::with_capacity(rows.len());
    for (i, (_, episode, reset, obs, action, step)) in rows.iter_mut().enumerate() {
        if is_running(episode, reset) {
            agent.write_raw_input(&obs.0, episode.step, &mut step.raw_input);
            batch.extend(agent.normalized(&step.raw_input));
            running.push(i);
        } else {
            action.0.iter_mut().for_each(|a| *a = 0.0);
        }
    }
    if running.is_empty() {
        return;
    }
    let k = running.len();
    let input = tensor2(batch.clone(), k, input_dim, &agent.acting_device);
    let gsde = agent.acting.is_gsde();
    let (latents, means) = if gsde {
        let (latent, mean) = agent.acting.latent_and_mean(input.clone());
        (to_vec(latent), to_vec(mean))
    } else {
        (Vec::new(), to_vec(agent.acting.mean(input.clone())))
    };
    let latent_dim = latents.len() / k;
    let values = to_vec1(agent.acting.value(input));
    let log_std = to_vec1(agent.acting.log_std.val());
    let stochastic = agent.mode != AgentMode::Evaluate;
    let resample_every = agent.gsde_resample_every;

    for (slot, &i) in running.iter().enumerate() {
        let (instance, _, _, obs, action, step) = &mut rows[i];
        let mean = &means[slot * act_dim..(slot + 1) * act_dim];
        // The sample and its log-probability under this state's deviations.
        let (sample, log_prob) = if gsde {
            let latent = &latents[slot * latent_dim..(slot + 1) * latent_dim];
            let sample: Vec<f32> = if stochastic {
                let matrix = agent.exploration.for_step(
                    instance.index,
                    &log_std,
                    resample_every,
                    &mut agent.action_rng,
                );
                let noise = gsde_noise(latent, matrix, act_dim);
                mean.iter().zip(noise).map(|(m, n)| m + n).collect()
            } else {
                mean.to_vec()
            };
            let row_log_std = gsde_log_std(latent, &log_std, act_dim);
            let log_prob = gaussian_log_prob(&sample, mean, &row_log_std);
            (sample, log_prob)
        } else {
            let sample: Vec<f32> = if stochastic {
                mean.iter()
                    .zip(&log_std)
                    .map(|(m, ls)| {
                        let eps: f32 = StandardNormal.sample(&mut agent.action_rng);
                        m + ls.exp() * eps
                    })
                    .collect()
            } else {
                mean.to_vec()
            };
            let log_prob = gaussian_log_prob(&sample, mean, &log_std);
            (sample, log_prob)
        };
        for (a, s) in action.0.iter_mut().zip(&sample) {
            *a = s.clamp(-1.0, 1.0);
        }
        step.log_prob = log_prob;
        step.value = values[slot];
        step.raw_obs.clone_from(&obs.0);
        step.obs.clear();
        step.obs
            .extend_from_slice(&batch[slot * input_dim..(slot + 1) * input_dim]);
        step.action = sample;
    }
}
