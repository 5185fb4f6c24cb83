//! Proximal Policy Optimisation: losses and the update.
//!
//! The update follows CleanRL's `ppo_continuous_action.py`: several epochs of shuffled
//! minibatches, per-minibatch advantage normalisation, the clipped surrogate, a value loss
//! (optionally clipped around the old value), an entropy bonus, global gradient-norm clipping
//! and Adam. The losses are pure tensor functions so they can be checked against
//! hand-computed values.

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};
use rand::Rng;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

use crate::config::PpoConfig;
use crate::error::{Error, Result};
use crate::policy::{ActorCritic, tensor1, tensor2, to_vec1};

/// The clipped surrogate objective, as a loss to minimise:
/// `mean(max(-A * r, -A * clip(r, 1 - eps, 1 + eps)))`. Shapes `[B], [B] -> [1]`.
pub fn clipped_surrogate_loss(
    ratio: Tensor<1>,
    advantages: Tensor<1>,
    clip_coef: f32,
) -> Tensor<1> {
    let unclipped = advantages.clone().neg() * ratio.clone();
    let clipped = advantages.neg() * ratio.clamp(1.0 - clip_coef, 1.0 + clip_coef);
    unclipped.max_pair(clipped).mean()
}

/// The value loss `0.5 * mean((V - R)^2)`, or with clipping
/// `0.5 * mean(max((V - R)^2, (V_old + clip(V - V_old, -eps, eps) - R)^2))`.
/// Shapes `[B], [B], [B] -> [1]`.
pub fn value_loss(
    new_values: Tensor<1>,
    old_values: Tensor<1>,
    returns: Tensor<1>,
    clip_coef: Option<f32>,
) -> Tensor<1> {
    let unclipped = (new_values.clone() - returns.clone()).square();
    match clip_coef {
        None => unclipped.mean().mul_scalar(0.5),
        Some(c) => {
            let clipped_values = old_values.clone() + (new_values - old_values).clamp(-c, c);
            let clipped = (clipped_values - returns).square();
            unclipped.max_pair(clipped).mean().mul_scalar(0.5)
        }
    }
}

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
        }
    }

    /// A snapshot for acting: no autodiff graph, so rollouts do not grow one.
    pub fn acting_model(&self) -> ActorCritic {
        self.model.valid()
    }

    /// Runs `config.n_epochs` epochs of minibatch updates on `batch` at learning rate `lr`.
    pub fn update(
        &mut self,
        batch: &Batch,
        config: &PpoConfig,
        lr: f64,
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
            ..UpdateStats::default()
        };
        let mut mb_obs = Vec::with_capacity(mb_size * obs_dim);
        let mut mb_act = Vec::with_capacity(mb_size * act_dim);
        'epochs: for _ in 0..config.n_epochs {
            indices.shuffle(rng);
            for chunk in indices.chunks_exact(mb_size).take(n_minibatches) {
                mb_obs.clear();
                mb_act.clear();
                let mut old_logp = Vec::with_capacity(mb_size);
                let mut old_values = Vec::with_capacity(mb_size);
                let mut adv = Vec::with_capacity(mb_size);
                let mut ret = Vec::with_capacity(mb_size);
                for &i in chunk {
                    mb_obs.extend_from_slice(&batch.obs[i * obs_dim..(i + 1) * obs_dim]);
                    mb_act.extend_from_slice(&batch.actions[i * act_dim..(i + 1) * act_dim]);
                    old_logp.push(batch.log_probs[i]);
                    old_values.push(batch.values[i]);
                    adv.push(batch.advantages[i]);
                    ret.push(batch.returns[i]);
                }
                if config.normalize_advantages && adv.len() > 1 {
                    normalize_in_place(&mut adv);
                }
                let d = &self.device;
                let obs_t = tensor2(mb_obs.clone(), chunk.len(), obs_dim, d);
                let act_t = tensor2(mb_act.clone(), chunk.len(), act_dim, d);
                let old_logp_t = tensor1(old_logp, d);
                let (new_logp, entropy) = self.model.log_prob_and_entropy(obs_t.clone(), act_t);
                let new_values = self.model.value(obs_t);
                let log_ratio = new_logp - old_logp_t;
                let ratio = log_ratio.clone().exp();

                let pg_loss =
                    clipped_surrogate_loss(ratio.clone(), tensor1(adv, d), config.clip_coef);
                let v_loss = value_loss(
                    new_values,
                    tensor1(old_values, d),
                    tensor1(ret, d),
                    config.clip_value_loss.then_some(config.clip_coef),
                );
                let loss = pg_loss.clone() - entropy.clone().mul_scalar(config.ent_coef)
                    + v_loss.clone().mul_scalar(config.vf_coef);

                let loss_value: f32 = loss.clone().into_scalar();
                if !loss_value.is_finite() {
                    return Err(Error::NonFinite(format!(
                        "PPO loss (policy {:?}, value {:?})",
                        pg_loss.into_scalar::<f32>(),
                        v_loss.into_scalar::<f32>()
                    )));
                }
                let ratio_values = to_vec1(ratio.detach());
                let log_ratio_values = to_vec1(log_ratio.detach());
                let mut kl = 0.0f32;
                let mut clipped = 0usize;
                for (r, lr_) in ratio_values.iter().zip(&log_ratio_values) {
                    kl += (r - 1.0) - lr_;
                    if (r - 1.0).abs() > config.clip_coef {
                        clipped += 1;
                    }
                }
                let mb = ratio_values.len() as f32;

                let grads = loss.backward();
                let mut grads = GradientsParams::from_grads(grads, &self.model);
                let norm = clip_global_grad_norm(&self.model, &mut grads, config.max_grad_norm);
                if !norm.is_finite() {
                    return Err(Error::NonFinite("PPO gradient norm".into()));
                }
                self.model = self.optimizer.step(lr, self.model.clone(), grads);

                stats.policy_loss += pg_loss.into_scalar::<f32>();
                stats.value_loss += v_loss.into_scalar::<f32>();
                stats.entropy += entropy.into_scalar::<f32>();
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

/// `1 - Var(returns - values) / Var(returns)`; NaN-free (0 when the returns are constant).
pub fn explained_variance(values: &[f32], returns: &[f32]) -> f32 {
    let n = values.len() as f64;
    if n < 2.0 {
        return 0.0;
    }
    let mean = |x: &mut dyn Iterator<Item = f64>| x.sum::<f64>() / n;
    let mr = mean(&mut returns.iter().map(|&r| r as f64));
    let var_r = mean(&mut returns.iter().map(|&r| (r as f64 - mr).powi(2)));
    let md = mean(&mut returns.iter().zip(values).map(|(&r, &v)| (r - v) as f64));
    let var_d = mean(
        &mut returns
            .iter()
            .zip(values)
            .map(|(&r, &v)| ((r - v) as f64 - md).powi(2)),
    );
    if var_r <= 1e-12 {
        0.0
    } else {
        (1.0 - var_d / var_r) as f32
    }
}

/// Normalises to zero mean and unit (sample) standard deviation, as CleanRL does per minibatch.
pub fn normalize_in_place(x: &mut [f32]) {
    let n = x.len() as f64;
    let mean = x.iter().map(|&v| v as f64).sum::<f64>() / n;
    let var = x.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    let std = var.sqrt() + 1e-8;
    for v in x.iter_mut() {
        *v = ((*v as f64 - mean) / std) as f32;
    }
}

/// Scales all gradients of `model` so that their global L2 norm is at most `max_norm`
/// (PyTorch's `clip_grad_norm_`). Returns the norm before clipping.
pub fn clip_global_grad_norm<M: Module>(
    model: &M,
    grads: &mut GradientsParams,
    max_norm: f32,
) -> f32 {
    struct SquaredNorm<'a> {
        grads: &'a GradientsParams,
        total: f64,
    }
    impl ModuleVisitor for SquaredNorm<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            if let Some(g) = self.grads.get::<D>(param.id) {
                self.total += g.square().sum().into_scalar::<f32>() as f64;
            }
        }
    }
    struct Scale<'a> {
        grads: &'a mut GradientsParams,
        factor: f32,
    }
    impl ModuleVisitor for Scale<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            if let Some(g) = self.grads.remove::<D>(param.id) {
                self.grads.register(param.id, g.mul_scalar(self.factor));
            }
        }
    }
    let mut norm = SquaredNorm { grads, total: 0.0 };
    model.visit(&mut norm);
    let total = norm.total.sqrt() as f32;
    if total > max_norm {
        let mut scale = Scale {
            grads,
            factor: max_norm / (total + 1e-6),
        };
        model.visit(&mut scale);
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(v: &[f32]) -> Tensor<1> {
        tensor1(v.to_vec(), &Device::flex())
    }

    #[test]
    fn clipped_surrogate_by_hand() {
        // eps = 0.2. Per sample, loss = max(-A r, -A clip(r)):
        //  r=1.5, A= 2: max(-3.0, -2.4) = -2.4   (gain capped at 1.2)
        //  r=0.5, A= 2: max(-1.0, -1.6) = -1.0   (no benefit from clipping a bad ratio)
        //  r=0.5, A=-1: max( 0.5,  0.8) =  0.8   (penalty floor at 0.8)
        //  r=1.5, A=-1: max( 1.5,  1.2) =  1.5   (full penalty when ratio grows)
        //  r=1.0, A= 3: max(-3.0, -3.0) = -3.0
        // mean = (-2.4 - 1.0 + 0.8 + 1.5 - 3.0) / 5 = -0.82
        let loss = clipped_surrogate_loss(
            t(&[1.5, 0.5, 0.5, 1.5, 1.0]),
            t(&[2.0, 2.0, -1.0, -1.0, 3.0]),
            0.2,
        );
        let value: f32 = loss.into_scalar();
        assert!((value - (-0.82)).abs() < 1e-6, "{value}");
    }

    #[test]
    fn value_loss_by_hand() {
        // V = [1, 3], V_old = [0, 0], R = [2, 2], eps = 0.5.
        // unclipped squared errors: [1, 1]; clipped values [0.5, 0.5] -> errors [2.25, 2.25].
        let clipped = value_loss(t(&[1.0, 3.0]), t(&[0.0, 0.0]), t(&[2.0, 2.0]), Some(0.5));
        assert!((clipped.into_scalar::<f32>() - 0.5 * 2.25).abs() < 1e-6);
        let plain = value_loss(t(&[1.0, 3.0]), t(&[0.0, 0.0]), t(&[2.0, 2.0]), None);
        assert!((plain.into_scalar::<f32>() - 0.5).abs() < 1e-6);
    }

    #[test]
    fn explained_variance_of_perfect_and_useless_critics() {
        let returns = [1.0, 2.0, 3.0];
        assert!((explained_variance(&returns, &returns) - 1.0).abs() < 1e-6);
        assert!(explained_variance(&[2.0, 2.0, 2.0], &returns).abs() < 1e-6);
    }

    #[test]
    fn advantage_normalisation_gives_zero_mean_unit_std() {
        let mut x = [1.0, 2.0, 3.0, 4.0];
        normalize_in_place(&mut x);
        let mean: f32 = x.iter().sum::<f32>() / 4.0;
        let var: f32 = x.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / 3.0;
        assert!(mean.abs() < 1e-6 && (var - 1.0).abs() < 1e-4);
    }
}
