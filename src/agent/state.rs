//! The PPO agent as ECS state: [`Agent`] holds the networks, optimiser, normalisers, random
//! generators and the rollout; the systems in Act, Record and Learn work on it.
//!
//! Acting uses a `.valid()` snapshot of the model (no autodiff graph), refreshed after every
//! update. Transitions of an episode stay in a per-instance pending buffer until its verdict:
//! accepted prefixes are flushed to the rollout, rejected ones are dropped. Observation and
//! reward statistics are updated only from transitions that reach the rollout, so a rejected
//! prefix leaves no trace in the learner.

use bevy::platform::cell::SyncCell;
use bevy::prelude::*;
use burn::tensor::Device;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::config::{Config, PpoConfig};
use crate::env::EnvSpec;
use crate::error::{Error, Result};
use crate::rl::gsde::ExplorationMatrices;
use crate::rl::normalize::{RewardScaler, RunningMeanStd};
use crate::rl::policy::{ActorCritic, PolicyShape};
use crate::rl::ppo::learner::{PpoLearner, UpdateStats};
use crate::rl::rollout::{Rollout, Transition};
use crate::rl::time_feature::{policy_input, write_policy_input};
use crate::seed::splitmix64;

/// Whether the agent explores and learns, or acts deterministically with frozen statistics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AgentMode {
    /// Sample actions, record transitions, update with PPO.
    Train,
    /// Act with the mean action; normalisers frozen; nothing recorded.
    Evaluate,
    /// Sample actions as in training, but learn nothing (normalisers frozen): the episodes
    /// CoachNet is trained on and evaluated against.
    Explore,
}

/// A transition waiting for its episode's verdict, with the raw values that the normalisers
/// will see if it is accepted.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PendingTransition {
    /// Raw policy input (before normalisation).
    pub raw_obs: Vec<f32>,
    /// Raw reward (before scaling).
    pub raw_reward: f32,
    /// Raw policy input of the final observation on truncation.
    pub raw_final_obs: Option<Vec<f32>>,
    /// The transition, with the normalised observation the policy acted on.
    pub transition: Transition,
}

/// Everything the agent owns.
pub struct AgentState {
    /// Network shape.
    pub shape: PolicyShape,
    /// The step limit the time feature counts down to; `None` without the feature.
    pub time_limit: Option<u32>,
    /// Initial log std, kept for checkpoints.
    pub init_log_std: f32,
    /// PPO hyperparameters.
    pub ppo: PpoConfig,
    /// Train or evaluate.
    pub mode: AgentMode,
    /// The trainable model and optimiser; `None` in evaluation.
    pub learner: Option<PpoLearner>,
    /// Snapshot used for acting (plain device, no autodiff).
    pub acting: ActorCritic,
    /// The device of `acting`.
    pub acting_device: Device,
    /// Observation statistics (frozen in evaluation).
    pub obs_stats: RunningMeanStd,
    /// Reward scaling statistics.
    pub reward_scaler: RewardScaler,
    /// Action noise (and gSDE's exploration matrices).
    pub action_rng: Xoshiro256PlusPlus,
    /// gSDE's per-instance exploration matrices (unused without gSDE).
    pub exploration: ExplorationMatrices,
    /// Steps an instance holds its gSDE matrix (`policy.gsde_resample_every`).
    pub gsde_resample_every: usize,
    /// Minibatch shuffling.
    pub update_rng: Xoshiro256PlusPlus,
    /// Accepted transitions since the last update.
    pub rollout: Rollout,
    /// Per-instance transitions of episodes not yet judged.
    pub pending: Vec<Vec<PendingTransition>>,
    /// PPO updates done.
    pub updates: u64,
    /// The step budget, for learning-rate annealing.
    pub total_steps: u64,
    /// Transitions that reached the rollout in this App (accepted episodes only).
    pub committed: u64,
}

impl AgentState {
    /// A freshly initialised agent for `spec`, seeded from `config.seed`.
    pub fn new(config: &Config, spec: &EnvSpec, mode: AgentMode) -> Result<Self> {
        let shape = PolicyShape {
            observation_dim: spec.observation_dim,
            action_dim: spec.action_dim,
            hidden: config.policy.hidden.clone(),
            activation: config.policy.activation,
            gsde: config.policy.gsde,
            time_feature: config.policy.time_feature,
        };
        let train_device = Device::flex().autodiff();
        let mut init_rng = Xoshiro256PlusPlus::seed_from_u64(splitmix64(config.seed ^ 0x1417));
        let model = ActorCritic::new(
            &shape,
            config.policy.init_log_std,
            config.policy.orthogonal_init,
            &mut init_rng,
            &train_device,
        );
        let learner = PpoLearner::new(
            model,
            &config.ppo,
            train_device,
            shape.input_dim(),
            spec.action_dim,
        );
        let obs_stats = RunningMeanStd::new(shape.input_dim());
        Self::assemble(config, spec, mode, shape, learner, obs_stats, None)
    }

    /// Builds the state around an existing learner (from a checkpoint or fresh).
    pub(crate) fn assemble(
        config: &Config,
        spec: &EnvSpec,
        mode: AgentMode,
        shape: PolicyShape,
        learner: PpoLearner,
        obs_stats: RunningMeanStd,
        reward_scaler: Option<RewardScaler>,
    ) -> Result<Self> {
        if obs_stats.dim() != shape.input_dim() {
            return Err(Error::Dimension {
                what: "observation normaliser".into(),
                expected: shape.input_dim(),
                got: obs_stats.dim(),
            });
        }
        let acting = learner.acting_model();
        let mut reward_scaler =
            reward_scaler.unwrap_or_else(|| RewardScaler::new(config.n_envs, config.ppo.gamma));
        // The per-instance running returns depend on the instance count of this App.
        reward_scaler.returns = vec![0.0; config.n_envs];
        Ok(AgentState {
            time_limit: shape.time_feature.then_some(spec.max_episode_steps),
            shape,
            init_log_std: config.policy.init_log_std,
            ppo: config.ppo.clone(),
            mode,
            learner: (mode == AgentMode::Train).then_some(learner),
            acting,
            acting_device: Device::flex(),
            obs_stats,
            reward_scaler,
            action_rng: Xoshiro256PlusPlus::seed_from_u64(splitmix64(config.seed ^ 0xac7)),
            exploration: ExplorationMatrices::new(config.n_envs),
            gsde_resample_every: config.policy.gsde_resample_every,
            update_rng: Xoshiro256PlusPlus::seed_from_u64(splitmix64(config.seed ^ 0x0dd)),
            rollout: Rollout::new(config.n_envs),
            pending: vec![Vec::new(); config.n_envs],
            updates: 0,
            total_steps: config.total_steps,
            committed: 0,
        })
    }

    /// Continues this agent (weights, optimiser state, normalisers, generators) under `config`'s
    /// hyperparameters and step budget (for annealing), as a run started from a checkpoint does.
    pub fn continue_under(&mut self, config: &Config) {
        self.ppo = config.ppo.clone();
        self.total_steps = config.total_steps;
        self.gsde_resample_every = config.policy.gsde_resample_every;
    }

    /// The policy's raw input for an observation made after `steps_taken` control steps of its
    /// episode: the observation, and the time feature if the policy has one.
    pub fn raw_input(&self, observation: &[f32], steps_taken: u32) -> Vec<f32> {
        policy_input(observation, steps_taken, self.time_limit)
    }

    /// [`raw_input`](Self::raw_input) into `input`, reusing its allocation (the Act stage's
    /// per-step path).
    pub fn write_raw_input(&self, observation: &[f32], steps_taken: u32, input: &mut Vec<f32>) {
        write_policy_input(observation, steps_taken, self.time_limit, input);
    }

    /// Normalises a raw policy input ([`raw_input`](Self::raw_input)) with the current (not
    /// updated) statistics.
    pub fn normalized(&self, raw: &[f32]) -> Vec<f32> {
        let mut x = raw.to_vec();
        if self.ppo.normalize_observations {
            self.obs_stats.normalize(&mut x, self.ppo.observation_clip);
        }
        x
    }

    /// Moves a judged-and-accepted transition into the rollout, updating the normalisers with
    /// it first (observation statistics, then the reward scale).
    pub fn commit(&mut self, instance: usize, pending: PendingTransition) {
        let PendingTransition {
            raw_obs,
            raw_reward,
            raw_final_obs,
            mut transition,
        } = pending;
        if self.ppo.normalize_observations {
            self.obs_stats.update(&raw_obs, 1);
        }
        transition.reward = if self.ppo.normalize_rewards {
            self.reward_scaler
                .observe(&[(instance, raw_reward, transition.episode_end())]);
            self.reward_scaler.scale(raw_reward, self.ppo.reward_clip)
        } else {
            raw_reward
        };
        transition.final_obs = raw_final_obs.map(|raw| self.normalized(&raw));
        self.rollout.extend(instance, [transition]);
        self.committed += 1;
    }

    /// Ends the last recorded transition of `instance` as a truncation whose final observation
    /// is `raw_final_obs`. Used when the next step's physics turned non-finite: that step is
    /// dropped, and the episode is treated as cut short at the last finite state.
    pub fn truncate_last(&mut self, instance: usize, raw_final_obs: &[f32]) {
        if let Some(last) = self.pending[instance].last_mut() {
            last.transition.truncated = true;
            last.raw_final_obs = Some(raw_final_obs.to_vec());
        } else {
            let final_obs = self.normalized(raw_final_obs);
            if let Some(last) = self.rollout.segments[instance].last_mut()
                && !last.episode_end()
            {
                last.truncated = true;
                last.final_obs = Some(final_obs);
            }
        }
    }

    /// Applies a verdict to the pending prefix of `instance`: accepted moves it into the
    /// rollout in order (through [`commit`](Self::commit)), rejected drops it, and no verdict
    /// yet leaves it waiting.
    pub fn settle(&mut self, instance: usize, accepted: Option<bool>) {
        match accepted {
            Some(true) => {
                let prefix = std::mem::take(&mut self.pending[instance]);
                for pending in prefix {
                    self.commit(instance, pending);
                }
            }
            Some(false) => self.pending[instance].clear(),
            None => {}
        }
    }

    /// Replaces the acting snapshot after the learner changed; a new rollout begins, so gSDE's
    /// exploration matrices are drawn again from the new deviations.
    pub fn refresh_acting_model(&mut self) {
        if let Some(learner) = &self.learner {
            self.acting = learner.acting_model();
            self.exploration.clear();
        }
    }

    /// An evaluation copy of the acting policy for an App of `n_envs` instances: the same
    /// weights and frozen observation statistics, no learner, and generators of its own, so
    /// that running it changes nothing of this agent.
    pub fn evaluation_copy(&self, n_envs: usize) -> AgentState {
        AgentState {
            shape: self.shape.clone(),
            time_limit: self.time_limit,
            init_log_std: self.init_log_std,
            ppo: self.ppo.clone(),
            mode: AgentMode::Evaluate,
            learner: None,
            acting: self.acting.clone(),
            acting_device: self.acting_device.clone(),
            obs_stats: self.obs_stats.clone(),
            reward_scaler: RewardScaler::new(n_envs, self.ppo.gamma),
            action_rng: self.action_rng.clone(),
            exploration: ExplorationMatrices::new(n_envs),
            gsde_resample_every: self.gsde_resample_every,
            update_rng: self.update_rng.clone(),
            rollout: Rollout::new(n_envs),
            pending: vec![Vec::new(); n_envs],
            updates: self.updates,
            total_steps: self.total_steps,
            committed: 0,
        }
    }
}

/// The agent as a resource. Burn modules are `Send` but not `Sync`; the cell gives exclusive
/// access through `ResMut`, which is all the systems need.
#[derive(Resource)]
pub struct Agent(pub SyncCell<AgentState>);

impl Agent {
    /// Wraps an agent state.
    pub fn new(state: AgentState) -> Self {
        Agent(SyncCell::new(state))
    }

    /// Exclusive access to the state.
    pub fn state(&mut self) -> &mut AgentState {
        self.0.get()
    }
}

/// Per-instance output of the Act stage, read by Record.
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct PolicyStep {
    /// Raw observation the action was chosen on (the environment's, as CoachNet reads it).
    pub raw_obs: Vec<f32>,
    /// The policy's raw input: the observation, and the time feature if there is one.
    pub raw_input: Vec<f32>,
    /// The raw input normalised: what the policy acted on.
    pub obs: Vec<f32>,
    /// The sampled action before clipping to [-1, 1].
    pub action: Vec<f32>,
    /// Its log-probability.
    pub log_prob: f32,
    /// V(obs).
    pub value: f32,
}

/// One PPO update, as the driver writes it to `metrics.jsonl`.
#[derive(Debug, Clone, PartialEq)]
pub struct UpdateRecord {
    /// Update number, from 1.
    pub update: u64,
    /// Transitions in the batch.
    pub batch_size: usize,
    /// Losses and diagnostics.
    pub stats: UpdateStats,
    /// Seconds spent in the update (wall clock).
    pub seconds: f64,
}

/// Updates since the driver last drained them.
#[derive(Resource, Debug, Default)]
pub struct UpdateLog {
    /// In order.
    pub records: Vec<UpdateRecord>,
}

/// Error from the learner, kept for the driver to report (a NaN loss, say). Training stops at
/// the next step with the message; nothing already written is lost.
#[derive(Resource, Debug, Default)]
pub struct LearnerFault(pub Option<String>);

#[cfg(test)]
mod tests {
    use super::*;

    fn agent() -> AgentState {
        agent_with(false)
    }

    fn agent_with(time_feature: bool) -> AgentState {
        let mut config = Config {
            n_envs: 2,
            ..Config::default()
        };
        config.policy.hidden = vec![4];
        config.policy.time_feature = time_feature;
        let spec = EnvSpec {
            name: "test".into(),
            observation_dim: 2,
            action_dim: 1,
            control_dt: 0.02,
            substeps: 1,
            max_episode_steps: 10,
            gravity: [0.0, 0.0, -9.8],
            solver_iterations: 4,
        };
        AgentState::new(&config, &spec, AgentMode::Train).unwrap()
    }

    fn pending(obs: f32, reward: f32) -> PendingTransition {
        PendingTransition {
            raw_obs: vec![obs, -obs],
            raw_reward: reward,
            raw_final_obs: None,
            transition: Transition {
                obs: vec![obs, -obs],
                action: vec![0.0],
                log_prob: 0.0,
                value: 0.0,
                reward,
                terminated: false,
                truncated: false,
                final_obs: None,
                scenario_seed: 0,
            },
        }
    }

    #[test]
    fn the_time_feature_widens_the_input_and_counts_down_to_the_step_limit() {
        let plain = agent_with(false);
        assert_eq!(plain.shape.input_dim(), 2);
        assert_eq!(plain.raw_input(&[0.5, 1.5], 3), vec![0.5, 1.5]);
        let timed = agent_with(true);
        // Step limit 10: after 3 steps 0.7 is left, at the limit 0.
        assert_eq!(timed.shape.input_dim(), 3);
        assert_eq!(timed.obs_stats.dim(), 3);
        assert_eq!(timed.acting.actor.layers[0].weight.val().dims(), [3, 4]);
        assert_eq!(timed.acting.critic.layers[0].weight.val().dims(), [3, 4]);
        assert_eq!(timed.raw_input(&[0.5, 1.5], 0), vec![0.5, 1.5, 1.0]);
        assert!((timed.raw_input(&[0.5, 1.5], 3)[2] - 0.7).abs() < 1e-6);
        assert_eq!(timed.raw_input(&[0.5, 1.5], 10), vec![0.5, 1.5, 0.0]);
    }

    #[test]
    fn an_accepted_prefix_enters_the_rollout_in_order_and_a_rejected_one_leaves_no_trace() {
        let mut agent = agent();
        agent.ppo.normalize_rewards = false;
        agent.pending[0] = vec![pending(1.0, 0.5), pending(2.0, 0.25)];
        agent.pending[1] = vec![pending(7.0, 9.0)];
        agent.settle(0, None);
        assert_eq!(agent.rollout.len(), 0, "no verdict: still pending");
        agent.settle(1, Some(false));
        assert!(agent.pending[1].is_empty());
        assert_eq!(agent.rollout.len(), 0);
        // The statistics start at a count of 1e-4 (as Stable-Baselines3's).
        assert!(
            agent.obs_stats.count < 1e-3,
            "the rejected prefix is not seen"
        );
        agent.settle(0, Some(true));
        assert!(agent.pending[0].is_empty());
        let rewards: Vec<f32> = agent.rollout.segments[0].iter().map(|t| t.reward).collect();
        assert_eq!(rewards, vec![0.5, 0.25]);
        assert_eq!(agent.committed, 2);
        // The normaliser saw exactly the two accepted observations: mean (1.5, -1.5).
        assert!((agent.obs_stats.count - 2.0).abs() < 1e-3);
        assert!((agent.obs_stats.mean[0] - 1.5).abs() < 1e-3);
        assert!((agent.obs_stats.mean[1] + 1.5).abs() < 1e-3);
    }

    #[test]
    fn a_non_finite_step_truncates_the_last_transition_pending_or_committed() {
        let mut agent = agent();
        agent.ppo.normalize_observations = false;
        // Pending: the last pending transition becomes a truncation at the given observation.
        agent.pending[0] = vec![pending(1.0, 1.0), pending(2.0, 1.0)];
        agent.truncate_last(0, &[3.0, 4.0]);
        agent.settle(0, Some(true));
        let last = agent.rollout.segments[0].last().unwrap();
        assert!(last.truncated && !last.terminated);
        assert_eq!(last.final_obs, Some(vec![3.0, 4.0]));
        assert!(!agent.rollout.segments[0][0].truncated);
        // Already committed (the episode was accepted earlier): the rollout's last one.
        agent.rollout.extend(1, [pending(5.0, 1.0).transition]);
        agent.truncate_last(1, &[6.0, 7.0]);
        let last = agent.rollout.segments[1].last().unwrap();
        assert!(last.truncated);
        assert_eq!(last.final_obs, Some(vec![6.0, 7.0]));
    }
}
