//! The PPO update, as CleanRL's `ppo_continuous_action.py` runs it: several epochs of shuffled
//! minibatches, per-minibatch advantage normalisation, the clipped surrogate, a value loss
//! (optionally clipped around the old value), an entropy bonus, global gradient-norm clipping
//! and Adam. The losses are in [`crate::rl::ppo::loss`].

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use rand::Rng;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};
use std::sync::mpsc;

use crate::config::PpoConfig;
use crate::error::{Error, Result};
use crate::rl::policy::{ActorCritic, Mlp, tensor1, tensor2, to_vec1};
use crate::rl::ppo::loss::{
    clip_global_grad_norm, clipped_surrogate_loss, explained_variance, normalize_in_place,
    value_loss,
};
use crate::rl::rollout::Batch;

/// Figures from one PPO update, averaged over the minibatches that ran.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    /// Surrogate (policy) loss.
    pub policy_loss: f32,
    /// Value loss.
    pub value_loss: f32,
    /// Mean entropy of the action distribution.
    pub entropy: f32,
    /// Approximate KL divergence between old and new policy (CleanRL's `(r - 1) - log r`).
    pub approx_kl: f32,
    /// Fraction of samples whose ratio was clipped.
    pub clip_fraction: f32,
    /// Explained variance of the value function on this batch.
    pub explained_variance: f32,
    /// Gradient norm before clipping, averaged.
    pub grad_norm: f32,
    /// Minibatch steps taken.
    pub minibatch_steps: usize,
    /// Learning rate used.
    pub learning_rate: f64,
    /// The clipping coefficient used.
    pub clip_coef: f32,
}

/// The trainable actor-critic with its optimiser.
pub struct PpoLearner {
    /// The model on the autodiff device.
    pub model: ActorCritic,
    /// Adam state.
    pub optimizer: ModuleOptimizer,
    /// The autodiff device the model lives on.
    pub device: Device,
    /// Observation size.
    pub observation_dim: usize,
    /// Action size.
    pub action_dim: usize,
    /// The thread that runs the critic's passes when `learner_threads` is 2; started by the
    /// first such update.
    critic_worker: Option<CriticWorker>,
}

impl PpoLearner {
    /// Wraps a model (already on `device`) with a fresh Adam optimiser.
    pub fn new(
        model: ActorCritic,
        config: &PpoConfig,
        device: Device,
        observation_dim: usize,
        action_dim: usize,
    ) -> Self {
        let optimizer = AdamConfig::new().with_epsilon(config.adam_epsilon).init();
        PpoLearner {
            model,
            optimizer,
            device,
            observation_dim,
            action_dim,
            critic_worker: None,
        }
    }

    /// A snapshot for acting: no autodiff graph, so rollouts do not grow one.
    pub fn acting_model(&self) -> ActorCritic {
        self.model.valid()
    }

    /// Runs `config.n_epochs` epochs of minibatch updates on `batch` at learning rate `lr`, with
    /// the surrogate (and, if clipped, the value loss) clipped at `clip` (`config.clip_coef`,
    /// or its annealed value).
    pub fn update(
        &mut self,
        batch: &Batch,
        config: &PpoConfig,
        lr: f64,
        clip: f32,
        rng: &mut impl Rng,
    ) -> Result<UpdateStats> {
        let n = batch.len();
        let obs_dim = self.observation_dim;
        let act_dim = self.action_dim;
        let n_minibatches = config.n_minibatches.min(n).max(1);
        let mb_size = n / n_minibatches;
        let mut indices: Vec<usize> = (0..n).collect();
        let mut stats = UpdateStats {
            learning_rate: lr,
            clip_coef: clip,
            ..UpdateStats::default()
        };
        'epochs: for _ in 0..config.n_epochs {
            indices.shuffle(rng);
            for chunk in indices.chunks_exact(mb_size).take(n_minibatches) {
                let rows = chunk.len();
                let mut obs = Vec::with_capacity(rows * obs_dim);
                let mut actions = Vec::with_capacity(rows * act_dim);
                let mut old_log_probs = Vec::with_capacity(rows);
                let mut old_values = Vec::with_capacity(rows);
                let mut advantages = Vec::with_capacity(rows);
                let mut returns = Vec::with_capacity(rows);
                for &i in chunk {
                    obs.extend_from_slice(&batch.obs[i * obs_dim..(i + 1) * obs_dim]);
                    actions.extend_from_slice(&batch.actions[i * act_dim..(i + 1) * act_dim]);
                    old_log_probs.push(batch.log_probs[i]);
                    old_values.push(batch.values[i]);
                    advantages.push(batch.advantages[i]);
                    returns.push(batch.returns[i]);
                }
                if config.normalize_advantages && advantages.len() > 1 {
                    normalize_in_place(&mut advantages);
                }
                let critic_pass = CriticPass {
                    critic: self.model.critic.clone(),
                    obs: obs.clone(),
                    old_values,
                    returns,
                    rows,
                    observation_dim: obs_dim,
                    clip_coef: config.clip_value_loss.then_some(clip),
                    vf_coef: config.vf_coef,
                    device: self.device.clone(),
                };
                let actor_pass = ActorPass {
                    model: self.model.clone(),
                    obs,
                    actions,
                    old_log_probs,
                    advantages,
                    rows,
                    observation_dim: obs_dim,
                    action_dim: act_dim,
                    clip_coef: clip,
                    ent_coef: config.ent_coef,
                    device: self.device.clone(),
                };
                // Actor and critic share no parameter, so their losses and gradients are
                // independent: on two threads they run side by side, each on its own autodiff
                // graph.
                let (actor, critic) = if config.learner_threads >= 2 {
                    let worker = self.critic_worker.get_or_insert_with(CriticWorker::spawn);
                    worker.submit(critic_pass)?;
                    let actor = actor_pass.run();
                    (actor, worker.collect()?)
                } else {
                    (actor_pass.run(), critic_pass.run())
                };
                if !actor.policy_loss.is_finite() || !critic.value_loss.is_finite() {
                    return Err(Error::NonFinite(format!(
                        "PPO loss (policy {:?}, value {:?})",
                        actor.policy_loss, critic.value_loss
                    )));
                }
                let mut kl = 0.0f32;
                let mut clipped = 0usize;
                for (r, lr_) in actor.ratios.iter().zip(&actor.log_ratios) {
                    kl += (r - 1.0) - lr_;
                    if (r - 1.0).abs() > clip {
                        clipped += 1;
                    }
                }
                let mb = actor.ratios.len() as f32;

                let mut grads = actor.grads;
                merge_gradients(&self.model.critic, critic.grads, &mut grads);
                let norm = clip_global_grad_norm(&self.model, &mut grads, config.max_grad_norm);
                if !norm.is_finite() {
                    return Err(Error::NonFinite("PPO gradient norm".into()));
                }
                self.model = self.optimizer.step(lr, self.model.clone(), grads);

                stats.policy_loss += actor.policy_loss;
                stats.value_loss += critic.value_loss;
                stats.entropy += actor.entropy;
                stats.approx_kl += kl / mb;
                stats.clip_fraction += clipped as f32 / mb;
                stats.grad_norm += norm;
                stats.minibatch_steps += 1;
                if config.target_kl > 0.0 && kl / mb > config.target_kl {
                    break 'epochs;
                }
            }
        }
        let k = stats.minibatch_steps.max(1) as f32;
        stats.policy_loss /= k;
        stats.value_loss /= k;
        stats.entropy /= k;
        stats.approx_kl /= k;
        stats.clip_fraction /= k;
        stats.grad_norm /= k;
        stats.explained_variance = explained_variance(&batch.values, &batch.returns);
        Ok(stats)
    }
}

/// The actor's share of a minibatch step: the clipped surrogate minus the entropy bonus, and its
/// gradients (actor weights and `log_std`). Owns everything it reads, so it can run on another
/// thread than the critic's share.
struct ActorPass {
    /// A handle on the model's parameters (cloning shares them; the gradients are keyed by
    /// parameter id).
    model: ActorCritic,
    /// `[rows, observation_dim]`, row-major.
    obs: Vec<f32>,
    /// `[rows, action_dim]`, row-major.
    actions: Vec<f32>,
    /// `[rows]`.
    old_log_probs: Vec<f32>,
    /// `[rows]`, already normalised if the config asks for it.
    advantages: Vec<f32>,
    rows: usize,
    observation_dim: usize,
    action_dim: usize,
    clip_coef: f32,
    ent_coef: f32,
    device: Device,
}

/// What [`ActorPass::run`] returns.
struct ActorResult {
    grads: GradientsParams,
    policy_loss: f32,
    entropy: f32,
    /// Probability ratios new/old, `[rows]`.
    ratios: Vec<f32>,
    /// Their logarithms, `[rows]`.
    log_ratios: Vec<f32>,
}

impl ActorPass {
    fn run(self) -> ActorResult {
        let d = &self.device;
        let obs = tensor2(self.obs, self.rows, self.observation_dim, d);
        let actions = tensor2(self.actions, self.rows, self.action_dim, d);
        let (new_log_probs, entropy) = self.model.log_prob_and_entropy(obs, actions);
        let log_ratio = new_log_probs - tensor1(self.old_log_probs, d);
        let ratio = log_ratio.clone().exp();
        let policy_loss =
            clipped_surrogate_loss(ratio.clone(), tensor1(self.advantages, d), self.clip_coef);
        let loss = policy_loss.clone() - entropy.clone().mul_scalar(self.ent_coef);
        let ratios = to_vec1(ratio.detach());
        let log_ratios = to_vec1(log_ratio.detach());
        let policy_loss: f32 = policy_loss.into_scalar();
        let entropy: f32 = entropy.into_scalar();
        let grads = GradientsParams::from_grads(loss.backward(), &self.model);
        ActorResult {
            grads,
            policy_loss,
            entropy,
            ratios,
            log_ratios,
        }
    }
}

/// The critic's share of a minibatch step: `vf_coef` times the value loss, and its gradients.
struct CriticPass {
    critic: Mlp,
    /// `[rows, observation_dim]`, row-major.
    obs: Vec<f32>,
    /// `[rows]`.
    old_values: Vec<f32>,
    /// `[rows]`.
    returns: Vec<f32>,
    rows: usize,
    observation_dim: usize,
    clip_coef: Option<f32>,
    vf_coef: f32,
    device: Device,
}

/// What [`CriticPass::run`] returns.
struct CriticResult {
    grads: GradientsParams,
    value_loss: f32,
}

impl CriticPass {
    fn run(self) -> CriticResult {
        let d = &self.device;
        let obs = tensor2(self.obs, self.rows, self.observation_dim, d);
        let new_values = self.critic.forward(obs).squeeze_dim::<1>(1);
        let loss = value_loss(
            new_values,
            tensor1(self.old_values, d),
            tensor1(self.returns, d),
            self.clip_coef,
        );
        let value_loss_value: f32 = loss.clone().into_scalar();
        let grads =
            GradientsParams::from_grads(loss.mul_scalar(self.vf_coef).backward(), &self.critic);
        CriticResult {
            grads,
            value_loss: value_loss_value,
        }
    }
}

/// A long-lived thread for the critic's passes, so that they overlap the actor's. Spawning a
/// thread per minibatch step costs more than a channel round trip, and a pool's sleeping
/// workers do not pick a job of this size up in time to overlap it.
struct CriticWorker {
    jobs: Option<mpsc::Sender<CriticPass>>,
    results: mpsc::Receiver<CriticResult>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl CriticWorker {
    fn spawn() -> Self {
        let (jobs, inbox) = mpsc::channel::<CriticPass>();
        let (outbox, results) = mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("ppo-critic".into())
            .spawn(move || {
                while let Some(job) = spin_then_recv(&inbox) {
                    if outbox.send(job.run()).is_err() {
                        break;
                    }
                }
            })
            .expect("the OS can start one more thread");
        CriticWorker {
            jobs: Some(jobs),
            results,
            thread: Some(thread),
        }
    }

    fn submit(&self, pass: CriticPass) -> Result<()> {
        self.jobs
            .as_ref()
            .and_then(|jobs| jobs.send(pass).ok())
            .ok_or_else(Self::stopped)
    }

    fn collect(&self) -> Result<CriticResult> {
        spin_then_recv(&self.results).ok_or_else(Self::stopped)
    }

    fn stopped() -> Error {
        Error::Learner("the PPO critic thread has stopped".into())
    }
}

/// Waits for the next message, busy for up to [`SPIN_SECONDS`] before blocking; `None` once the
/// sender is gone. Blocking between minibatch steps let the scheduler wake the worker on the
/// core of the thread that woke it, where it waited for that thread's time slice instead of
/// running beside it (`cargo bench --bench learner` compares one and two threads). Between
/// updates the wait blocks, so physics gets both cores.
fn spin_then_recv<T>(channel: &mpsc::Receiver<T>) -> Option<T> {
    let started = std::time::Instant::now();
    loop {
        for _ in 0..64 {
            match channel.try_recv() {
                Ok(message) => return Some(message),
                Err(mpsc::TryRecvError::Disconnected) => return None,
                Err(mpsc::TryRecvError::Empty) => std::hint::spin_loop(),
            }
        }
        if started.elapsed().as_secs_f64() > SPIN_SECONDS {
            return channel.recv().ok();
        }
    }
}

/// How long a learner thread busy-waits for its counterpart: a few minibatch steps.
const SPIN_SECONDS: f64 = 0.001;

impl Drop for CriticWorker {
    fn drop(&mut self) {
        // Closing the job channel ends the thread's loop.
        self.jobs = None;
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// Moves every gradient of `module`'s parameters from `from` into `into`.
fn merge_gradients<M: Module>(module: &M, mut from: GradientsParams, into: &mut GradientsParams) {
    struct Move<'a> {
        from: &'a mut GradientsParams,
        into: &'a mut GradientsParams,
    }
    impl ModuleVisitor for Move<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            if let Some(g) = self.from.remove::<D>(param.id) {
                self.into.register(param.id, g);
            }
        }
    }
    module.visit(&mut Move {
        from: &mut from,
        into,
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parameters(model: &ActorCritic) -> Vec<f32> {
        struct Collect(Vec<f32>);
        impl ModuleVisitor for Collect {
            fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
                let data = param.val().into_data();
                self.0.extend(data.iter::<f32>());
            }
        }
        let mut collect = Collect(Vec::new());
        model.visit(&mut collect);
        collect.0
    }

    #[test]
    fn two_learner_threads_give_the_same_update_bit_for_bit() {
        use crate::rl::policy::PolicyShape;
        use rand::rngs::Xoshiro256PlusPlus;
        use rand::{RngExt, SeedableRng};
        let shape = PolicyShape {
            observation_dim: 4,
            action_dim: 2,
            hidden: vec![8, 8],
            activation: crate::config::Activation::Tanh,
            gsde: false,
            time_feature: false,
        };
        let mut data_rng = Xoshiro256PlusPlus::seed_from_u64(7);
        let n = 32;
        let mut uniform =
            |k: usize| -> Vec<f32> { (0..k).map(|_| data_rng.random_range(-1.0..1.0)).collect() };
        let batch = Batch {
            obs: uniform(n * 4),
            actions: uniform(n * 2),
            log_probs: uniform(n).iter().map(|x| x - 2.0).collect(),
            values: uniform(n),
            advantages: uniform(n),
            returns: uniform(n),
        };
        let mut config = crate::config::Config::default().ppo;
        config.n_epochs = 3;
        config.n_minibatches = 4;
        let run = |threads: usize| {
            let device = Device::flex().autodiff();
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(0);
            let model = ActorCritic::new(&shape, -0.5, true, &mut rng, &device);
            let before = parameters(&model);
            let mut learner = PpoLearner::new(model, &config, device, 4, 2);
            let mut config = config.clone();
            config.learner_threads = threads;
            let stats = learner
                .update(&batch, &config, 1e-2, config.clip_coef, &mut rng)
                .expect("update");
            (before, parameters(&learner.model), stats)
        };
        let (before, one, one_stats) = run(1);
        let (_, two, two_stats) = run(2);
        assert_eq!(one_stats.minibatch_steps, 12);
        assert!(
            before.iter().zip(&one).filter(|(a, b)| a != b).count() > before.len() / 2,
            "the update barely changed the parameters"
        );
        let one_bits: Vec<u32> = one.iter().map(|x| x.to_bits()).collect();
        let two_bits: Vec<u32> = two.iter().map(|x| x.to_bits()).collect();
        assert_eq!(one_bits, two_bits);
        assert_eq!(one_stats, two_stats);
    }
}
