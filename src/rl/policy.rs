//! The Gaussian MLP actor-critic.
//!
//! Actor and critic are separate MLPs of the same hidden shape (CleanRL's
//! `ppo_continuous_action.py`). The action distribution is a diagonal Gaussian whose mean is the
//! actor's output and whose standard deviation is either a learned, state-independent vector or,
//! with generalized state-dependent exploration (gSDE, Raffin et al. 2021, Stable-Baselines3's
//! `use_sde`), a function of the actor's last hidden layer: see [`gsde`](crate::rl::gsde). Weights are initialised orthogonally from
//! the run's own random generator (gain sqrt(2) for hidden layers, 0.01 for the actor head, 1 for
//! the critic head, zero biases), or with PyTorch's default uniform ranges where a preset follows
//! Stable-Baselines3's `ortho_init = False`, so initialisation is reproducible and independent of any global
//! backend seed.

use burn::module::{Module, Param};
use burn::nn::Linear;
use burn::tensor::{Device, Tensor, TensorData};
use rand::{Rng, RngExt};
use rand_distr::{Distribution, StandardNormal};

use crate::config::Activation;
use crate::rl::gsde::GSDE_VARIANCE_FLOOR;

impl Activation {
    fn apply<const D: usize>(self, x: Tensor<D>) -> Tensor<D> {
        match self {
            Activation::Tanh => tanh(x),
            Activation::Relu => burn::tensor::activation::relu(x),
        }
    }
}

/// `tanh(x) = 1 - 2 / (exp(2x) + 1)`, with `x` clamped to +/- 15 (where tanh is 1 to f32
/// precision, and where the clamp keeps `exp` and its gradient finite).
///
/// On the flex backend it is cheaper than `Tensor::tanh` (`cargo bench --bench learner` shows
/// the effect on a whole PPO step), and agrees with it to within 2e-7.
pub fn tanh<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    x.clamp(-15.0, 15.0)
        .mul_scalar(2.0)
        .exp()
        .add_scalar(1.0)
        .recip()
        .mul_scalar(-2.0)
        .add_scalar(1.0)
}

/// A multi-layer perceptron: hidden layers with an activation, then a linear head.
#[derive(Module, Debug)]
pub struct Mlp {
    /// Hidden layers followed by the output layer.
    pub layers: Vec<Linear>,
    #[module(skip)]
    activation: Activation,
}

impl Mlp {
    /// Builds `input -> hidden... -> output`, its layers initialised as `init` says.
    pub fn new(
        input: usize,
        hidden: &[usize],
        output: usize,
        activation: Activation,
        init: LayerInit,
        rng: &mut impl Rng,
        device: &Device,
    ) -> Self {
        let mut widths = vec![input];
        widths.extend_from_slice(hidden);
        widths.push(output);
        let n = widths.len() - 1;
        let layers = (0..n)
            .map(|i| match init {
                LayerInit::Orthogonal {
                    hidden_gain,
                    head_gain,
                } => {
                    let gain = if i + 1 == n { head_gain } else { hidden_gain };
                    linear_orthogonal(widths[i], widths[i + 1], gain, rng, device)
                }
                LayerInit::FanInUniform => {
                    linear_fan_in_uniform(widths[i], widths[i + 1], rng, device)
                }
            })
            .collect();
        Mlp { layers, activation }
    }

    /// An MLP of given layers, each `Linear` with weight `[d_in, d_out]`: the hidden layers
    /// (followed by `activation`), then the head. Used to load weights trained elsewhere.
    pub fn from_layers(layers: Vec<Linear>, activation: Activation) -> Self {
        Mlp { layers, activation }
    }

    /// `[B, input] -> [B, output]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        self.forward_with_latent(x).1
    }

    /// The last hidden layer's activations and the output: `[B, input] -> ([B, hidden_last],
    /// [B, output])`.
    pub fn forward_with_latent(&self, x: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let last = self.layers.len() - 1;
        let mut x = x;
        for layer in &self.layers[..last] {
            x = self.activation.apply(layer.forward(x));
        }
        let out = self.layers[last].forward(x.clone());
        (x, out)
    }
}

/// How an [`Mlp`]'s layers start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LayerInit {
    /// Orthogonal weights scaled by `hidden_gain` (hidden layers) or `head_gain` (the output
    /// layer), zero biases: CleanRL's and Stable-Baselines3's `ortho_init`.
    Orthogonal {
        /// Gain of the hidden layers.
        hidden_gain: f32,
        /// Gain of the output layer.
        head_gain: f32,
    },
    /// Weights and biases uniform in `+/- 1 / sqrt(fan_in)`: PyTorch's `nn.Linear` default,
    /// which Stable-Baselines3 keeps with `ortho_init = False`.
    FanInUniform,
}

/// A linear layer with weights and bias uniform in `+/- 1 / sqrt(d_input)` (PyTorch's default).
pub fn linear_fan_in_uniform(
    d_input: usize,
    d_output: usize,
    rng: &mut impl Rng,
    device: &Device,
) -> Linear {
    let bound = 1.0 / (d_input as f32).sqrt();
    let mut uniform =
        |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-bound..bound)).collect() };
    let weight = uniform(d_input * d_output);
    let bias = uniform(d_output);
    Linear {
        weight: Param::from_data(TensorData::new(weight, [d_input, d_output]), device),
        bias: Some(Param::from_data(TensorData::new(bias, [d_output]), device)),
    }
}

/// A linear layer with orthogonal weights (scaled by `gain`) and zero bias.
pub fn linear_orthogonal(
    d_input: usize,
    d_output: usize,
    gain: f32,
    rng: &mut impl Rng,
    device: &Device,
) -> Linear {
    let weight = orthogonal(d_input, d_output, gain, rng);
    Linear {
        weight: Param::from_data(TensorData::new(weight, [d_input, d_output]), device),
        bias: Some(Param::from_data(
            TensorData::new(vec![0.0f32; d_output], [d_output]),
            device,
        )),
    }
}

/// A `rows x cols` matrix (row-major) with orthonormal rows or columns, whichever are fewer,
/// scaled by `gain`: Gram-Schmidt on Gaussian vectors, as `torch.nn.init.orthogonal_` does
/// by QR.
pub fn orthogonal(rows: usize, cols: usize, gain: f32, rng: &mut impl Rng) -> Vec<f32> {
    // Orthonormalise the shorter dimension's vectors, of length equal to the longer one.
    let (count, len) = if rows <= cols {
        (rows, cols)
    } else {
        (cols, rows)
    };
    let mut basis: Vec<Vec<f64>> = Vec::with_capacity(count);
    while basis.len() < count {
        let mut v: Vec<f64> = (0..len)
            .map(|_| {
                let x: f64 = StandardNormal.sample(rng);
                x
            })
            .collect();
        for b in &basis {
            let dot: f64 = v.iter().zip(b).map(|(a, b)| a * b).sum();
            for (vi, bi) in v.iter_mut().zip(b) {
                *vi -= dot * bi;
            }
        }
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm < 1e-8 {
            continue;
        }
        v.iter_mut().for_each(|x| *x /= norm);
        basis.push(v);
    }
    let mut out = vec![0.0f32; rows * cols];
    for r in 0..rows {
        for c in 0..cols {
            let value = if rows <= cols {
                basis[r][c]
            } else {
                basis[c][r]
            };
            out[r * cols + c] = gain * value as f32;
        }
    }
    out
}

/// Gaussian actor-critic: `actor(obs) = mean`, `log_std` a free parameter, `critic(obs) = V`.
#[derive(Module, Debug)]
pub struct ActorCritic {
    /// Mean of the action distribution, `[B, obs] -> [B, act]`.
    pub actor: Mlp,
    /// Value function, `[B, obs] -> [B, 1]`.
    pub critic: Mlp,
    /// Log standard deviations: `[act]` for a state-independent Gaussian; with gSDE, those of
    /// the exploration matrix's entries, `[latent * act]` (row-major `[latent, act]`, where
    /// `latent` is the actor's last hidden width).
    pub log_std: Param<Tensor<1>>,
    #[module(skip)]
    gsde: bool,
}

/// Network shape, fixed when the agent is created and stored with checkpoints.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PolicyShape {
    /// Observation size.
    pub observation_dim: usize,
    /// Action size.
    pub action_dim: usize,
    /// Hidden widths.
    pub hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
    /// Generalized state-dependent exploration (see [`gsde`](crate::rl::gsde)).
    #[serde(default)]
    pub gsde: bool,
    /// The policy's input ends with the time feature (see
    /// [`time_feature`](crate::rl::time_feature)).
    #[serde(default)]
    pub time_feature: bool,
}

impl PolicyShape {
    /// Width of the networks' input: the observation, and the time feature where there is one.
    pub fn input_dim(&self) -> usize {
        self.observation_dim + usize::from(self.time_feature)
    }

    /// Width of the actor's last hidden layer, the features gSDE's noise is a function of.
    pub fn latent_dim(&self) -> usize {
        *self.hidden.last().expect("a policy has a hidden layer")
    }

    /// Length of the `log_std` parameter.
    pub fn log_std_len(&self) -> usize {
        if self.gsde {
            self.latent_dim() * self.action_dim
        } else {
            self.action_dim
        }
    }
}

impl ActorCritic {
    /// A freshly initialised actor-critic: orthogonal layers (gain sqrt(2) for hidden layers,
    /// 0.01 for the actor head, 1 for the critic head) when `orthogonal`, otherwise PyTorch's
    /// default [`LayerInit::FanInUniform`].
    pub fn new(
        shape: &PolicyShape,
        init_log_std: f32,
        orthogonal: bool,
        rng: &mut impl Rng,
        device: &Device,
    ) -> Self {
        let activation = shape.activation;
        let init = |head_gain: f32| {
            if orthogonal {
                LayerInit::Orthogonal {
                    hidden_gain: std::f32::consts::SQRT_2,
                    head_gain,
                }
            } else {
                LayerInit::FanInUniform
            }
        };
        let actor = Mlp::new(
            shape.input_dim(),
            &shape.hidden,
            shape.action_dim,
            activation,
            init(0.01),
            rng,
            device,
        );
        let critic = Mlp::new(
            shape.input_dim(),
            &shape.hidden,
            1,
            activation,
            init(1.0),
            rng,
            device,
        );
        let n = shape.log_std_len();
        let log_std = Param::from_data(TensorData::new(vec![init_log_std; n], [n]), device);
        ActorCritic {
            actor,
            critic,
            log_std,
            gsde: shape.gsde,
        }
    }

    /// Whether the standard deviation is gSDE's, a function of the actor's latent features.
    pub fn is_gsde(&self) -> bool {
        self.gsde
    }

    /// Action means, `[B, obs] -> [B, act]`.
    pub fn mean(&self, obs: Tensor<2>) -> Tensor<2> {
        self.actor.forward(obs)
    }

    /// The actor's last hidden activations and the action means, `[B, obs] -> ([B, latent],
    /// [B, act])`.
    pub fn latent_and_mean(&self, obs: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        self.actor.forward_with_latent(obs)
    }

    /// Per-row log standard deviations, `[B, act]`: the state-independent vector broadcast,
    /// or gSDE's `0.5 ln(latent^2 @ exp(log_std)^2 + floor)` with the latent features detached
    /// (Stable-Baselines3's default `learn_features = False`: the noise does not shape them).
    fn row_log_std(&self, latent: Tensor<2>, batch: usize, act: usize) -> Tensor<2> {
        let log_std = self.log_std.val();
        if self.gsde {
            let latent_dim = latent.dims()[1];
            let variance_weights = log_std.mul_scalar(2.0).exp().reshape([latent_dim, act]);
            latent
                .detach()
                .square()
                .matmul(variance_weights)
                .add_scalar(GSDE_VARIANCE_FLOOR)
                .log()
                .mul_scalar(0.5)
        } else {
            log_std.unsqueeze_dim::<2>(0).expand([batch, act])
        }
    }

    /// State values, `[B, obs] -> [B]`.
    pub fn value(&self, obs: Tensor<2>) -> Tensor<1> {
        self.critic.forward(obs).squeeze_dim::<1>(1)
    }

    /// Log-probabilities of `actions` under the current policy and the entropy, averaged over
    /// the batch (constant across it without gSDE): `[B, obs], [B, act] -> ([B], [1])`.
    pub fn log_prob_and_entropy(
        &self,
        obs: Tensor<2>,
        actions: Tensor<2>,
    ) -> (Tensor<1>, Tensor<1>) {
        let (latent, mean) = self.latent_and_mean(obs);
        let [batch, act] = mean.dims();
        let log_std = self.row_log_std(latent, batch, act);
        let z = (actions - mean) / log_std.clone().exp();
        let half_log_2pi = 0.5 * (2.0 * std::f32::consts::PI).ln();
        let log_prob = (z.square().mul_scalar(-0.5) - log_std.clone())
            .sum_dim(1)
            .squeeze_dim::<1>(1)
            .sub_scalar(half_log_2pi * act as f32);
        let entropy = if self.gsde {
            log_std
                .add_scalar(0.5 + half_log_2pi)
                .sum()
                .div_scalar(batch as f32)
        } else {
            self.log_std.val().add_scalar(0.5 + half_log_2pi).sum()
        };
        (log_prob, entropy)
    }
}

/// Log-density of a diagonal Gaussian, computed on the CPU when acting. Matches
/// [`ActorCritic::log_prob_and_entropy`].
pub fn gaussian_log_prob(action: &[f32], mean: &[f32], log_std: &[f32]) -> f32 {
    let half_log_2pi = 0.5 * (2.0 * std::f32::consts::PI).ln();
    action
        .iter()
        .zip(mean)
        .zip(log_std)
        .map(|((a, m), ls)| {
            let z = (a - m) / ls.exp();
            -0.5 * z * z - ls - half_log_2pi
        })
        .sum()
}

/// Copies a `[rows, cols]` float tensor to a row-major vector.
pub fn to_vec(t: Tensor<2>) -> Vec<f32> {
    t.into_data()
        .try_into_vec::<f32>()
        .expect("float tensors hold f32 data")
}

/// Copies a `[n]` float tensor to a vector.
pub fn to_vec1(t: Tensor<1>) -> Vec<f32> {
    t.into_data()
        .try_into_vec::<f32>()
        .expect("float tensors hold f32 data")
}

/// A `[rows, cols]` tensor from row-major data.
pub fn tensor2(data: Vec<f32>, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(data, [rows, cols]), device)
}

/// A `[n]` tensor from data.
pub fn tensor1(data: Vec<f32>, device: &Device) -> Tensor<1> {
    let n = data.len();
    Tensor::from_data(TensorData::new(data, [n]), device)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::Xoshiro256PlusPlus;

    #[test]
    fn orthogonal_has_orthonormal_columns_when_tall() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(0);
        let (rows, cols) = (6, 3);
        let w = orthogonal(rows, cols, 2.0, &mut rng);
        for a in 0..cols {
            for b in 0..cols {
                let dot: f32 = (0..rows).map(|r| w[r * cols + a] * w[r * cols + b]).sum();
                let expected = if a == b { 4.0 } else { 0.0 };
                assert!((dot - expected).abs() < 1e-4, "({a},{b}) = {dot}");
            }
        }
    }

    #[test]
    fn orthogonal_has_orthonormal_rows_when_wide() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let (rows, cols) = (2, 5);
        let w = orthogonal(rows, cols, 1.0, &mut rng);
        for a in 0..rows {
            for b in 0..rows {
                let dot: f32 = (0..cols).map(|c| w[a * cols + c] * w[b * cols + c]).sum();
                let expected = if a == b { 1.0 } else { 0.0 };
                assert!((dot - expected).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn fan_in_uniform_layers_stay_in_pytorchs_range() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(6);
        let layer = linear_fan_in_uniform(16, 200, &mut rng, &Device::flex());
        let weights = to_vec(layer.weight.val());
        let bias = to_vec1(layer.bias.unwrap().val());
        // Bound 1 / sqrt(16) = 0.25; a uniform's variance is bound^2 / 3.
        for w in weights.iter().chain(&bias) {
            assert!(w.abs() < 0.25, "{w}");
        }
        let variance = weights.iter().map(|w| w * w).sum::<f32>() / weights.len() as f32;
        assert!((variance / (0.0625 / 3.0) - 1.0).abs() < 0.05, "{variance}");
        assert!(bias.iter().any(|b| *b != 0.0), "biases are drawn too");
    }

    #[test]
    fn fast_tanh_matches_tanh() {
        let device = Device::flex();
        let xs: Vec<f32> = (-400..=400).map(|i| i as f32 * 0.05).collect();
        let fast = to_vec1(tanh(tensor1(xs.clone(), &device)));
        for (x, y) in xs.iter().zip(fast) {
            assert!(
                (x.tanh() - y).abs() < 2e-7,
                "tanh({x}) = {} vs {y}",
                x.tanh()
            );
        }
        // Gradients stay finite far outside the clamp.
        let ad = Device::flex().autodiff();
        let x = tensor1(vec![-100.0, -3.0, 0.0, 0.5, 100.0], &ad).require_grad();
        let grads = tanh(x.clone()).sum().backward();
        let g = to_vec1(x.grad(&grads).unwrap());
        let expected = [
            0.0,
            1.0 - 3f32.tanh().powi(2),
            1.0,
            1.0 - 0.5f32.tanh().powi(2),
            0.0,
        ];
        for (a, b) in g.iter().zip(expected) {
            assert!(a.is_finite() && (a - b).abs() < 1e-5, "{g:?}");
        }
    }

    #[test]
    fn tensor_log_prob_matches_the_cpu_formula() {
        let device = Device::flex();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
        let shape = PolicyShape {
            observation_dim: 3,
            action_dim: 2,
            hidden: vec![8],
            activation: crate::config::Activation::Tanh,
            gsde: false,
            time_feature: false,
        };
        let model = ActorCritic::new(&shape, -0.5, true, &mut rng, &device);
        let obs = vec![0.1, -0.2, 0.3, 1.0, 0.5, -1.0];
        let actions = vec![0.3, -0.1, -0.7, 0.9];
        let mean = to_vec(model.mean(tensor2(obs.clone(), 2, 3, &device)));
        let (lp, entropy) = model.log_prob_and_entropy(
            tensor2(obs, 2, 3, &device),
            tensor2(actions.clone(), 2, 2, &device),
        );
        let lp = to_vec1(lp);
        for b in 0..2 {
            let cpu = gaussian_log_prob(
                &actions[b * 2..b * 2 + 2],
                &mean[b * 2..b * 2 + 2],
                &[-0.5, -0.5],
            );
            assert!((cpu - lp[b]).abs() < 1e-5, "{cpu} vs {}", lp[b]);
        }
        // Entropy of a 2-D Gaussian with log std -0.5: 2 * (0.5 + 0.5 ln 2pi - 0.5).
        let expected = 2.0 * (0.5 * (2.0 * std::f32::consts::PI).ln());
        assert!((to_vec1(entropy)[0] - expected).abs() < 1e-5);
    }

    #[test]
    fn gsde_log_prob_and_entropy_match_the_cpu_formula_and_train_the_deviations() {
        use crate::rl::gsde::gsde_log_std;
        let device = Device::flex();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let shape = PolicyShape {
            observation_dim: 3,
            action_dim: 2,
            hidden: vec![8, 4],
            activation: crate::config::Activation::Relu,
            gsde: true,
            time_feature: false,
        };
        assert_eq!(shape.log_std_len(), 8);
        let model = ActorCritic::new(&shape, -1.0, true, &mut rng, &device);
        assert!(model.is_gsde());
        assert_eq!(model.log_std.val().dims(), [8]);
        let obs = vec![0.1, -0.2, 0.3, 1.0, 0.5, -1.0];
        let actions = vec![0.3, -0.1, -0.7, 0.9];
        let (latent, mean) = model.latent_and_mean(tensor2(obs.clone(), 2, 3, &device));
        let (latent, mean) = (to_vec(latent), to_vec(mean));
        let (lp, entropy) = model.log_prob_and_entropy(
            tensor2(obs.clone(), 2, 3, &device),
            tensor2(actions.clone(), 2, 2, &device),
        );
        let lp = to_vec1(lp);
        let log_std = vec![-1.0; 8];
        let half_log_2pi = 0.5 * (2.0 * std::f32::consts::PI).ln();
        let mut entropy_sum = 0.0;
        for b in 0..2 {
            let row = gsde_log_std(&latent[b * 4..b * 4 + 4], &log_std, 2);
            entropy_sum += row.iter().map(|l| 0.5 + half_log_2pi + l).sum::<f32>();
            let cpu = gaussian_log_prob(&actions[b * 2..b * 2 + 2], &mean[b * 2..b * 2 + 2], &row);
            assert!((cpu - lp[b]).abs() < 1e-4, "{cpu} vs {}", lp[b]);
        }
        assert!((to_vec1(entropy)[0] - entropy_sum / 2.0).abs() < 1e-4);
        // The exploration deviations get a finite, non-zero gradient.
        let ad = Device::flex().autodiff();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let model = ActorCritic::new(&shape, -1.0, true, &mut rng, &ad);
        let (lp, _) =
            model.log_prob_and_entropy(tensor2(obs, 2, 3, &ad), tensor2(actions, 2, 2, &ad));
        let grads = lp.sum().backward();
        let g = to_vec1(model.log_std.grad(&grads).unwrap());
        assert!(
            g.iter().all(|v| v.is_finite()) && g.iter().any(|v| *v != 0.0),
            "{g:?}"
        );
    }
}
