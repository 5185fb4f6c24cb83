//! The Gaussian MLP actor-critic.
//!
//! Actor and critic are separate MLPs of the same hidden shape (CleanRL's
//! `ppo_continuous_action.py`). The action distribution is a diagonal Gaussian with a
//! state-independent, learned log standard deviation. Weights are initialised orthogonally from
//! the run's own random generator (gain sqrt(2) for hidden layers, 0.01 for the actor head, 1 for
//! the critic head, zero biases), so initialisation is reproducible and independent of any global
//! backend seed.

use burn::module::{Module, Param};
use burn::nn::Linear;
use burn::tensor::{Device, Tensor, TensorData};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::config::Activation;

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
    /// Builds `input -> hidden... -> output` with orthogonal weights: gain `hidden_gain` for the
    /// hidden layers and `head_gain` for the output layer.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        input: usize,
        hidden: &[usize],
        output: usize,
        activation: Activation,
        hidden_gain: f32,
        head_gain: f32,
        rng: &mut impl Rng,
        device: &Device,
    ) -> Self {
        let mut widths = vec![input];
        widths.extend_from_slice(hidden);
        widths.push(output);
        let n = widths.len() - 1;
        let layers = (0..n)
            .map(|i| {
                let gain = if i + 1 == n { head_gain } else { hidden_gain };
                linear_orthogonal(widths[i], widths[i + 1], gain, rng, device)
            })
            .collect();
        Mlp { layers, activation }
    }

    /// `[B, input] -> [B, output]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let last = self.layers.len() - 1;
        let mut x = x;
        for (i, layer) in self.layers.iter().enumerate() {
            x = layer.forward(x);
            if i != last {
                x = self.activation.apply(x);
            }
        }
        x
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
    /// State-independent log standard deviation, `[act]`.
    pub log_std: Param<Tensor<1>>,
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
}

impl ActorCritic {
    /// A freshly initialised actor-critic.
    pub fn new(
        shape: &PolicyShape,
        init_log_std: f32,
        rng: &mut impl Rng,
        device: &Device,
    ) -> Self {
        let activation = shape.activation;
        let sqrt2 = std::f32::consts::SQRT_2;
        let actor = Mlp::new(
            shape.observation_dim,
            &shape.hidden,
            shape.action_dim,
            activation,
            sqrt2,
            0.01,
            rng,
            device,
        );
        let critic = Mlp::new(
            shape.observation_dim,
            &shape.hidden,
            1,
            activation,
            sqrt2,
            1.0,
            rng,
            device,
        );
        let log_std = Param::from_data(
            TensorData::new(vec![init_log_std; shape.action_dim], [shape.action_dim]),
            device,
        );
        ActorCritic {
            actor,
            critic,
            log_std,
        }
    }

    /// Action means, `[B, obs] -> [B, act]`.
    pub fn mean(&self, obs: Tensor<2>) -> Tensor<2> {
        self.actor.forward(obs)
    }

    /// State values, `[B, obs] -> [B]`.
    pub fn value(&self, obs: Tensor<2>) -> Tensor<1> {
        self.critic.forward(obs).squeeze_dim::<1>(1)
    }

    /// Log-probabilities of `actions` under the current policy and the (state-independent)
    /// entropy: `[B, obs], [B, act] -> ([B], [1])`.
    pub fn log_prob_and_entropy(
        &self,
        obs: Tensor<2>,
        actions: Tensor<2>,
    ) -> (Tensor<1>, Tensor<1>) {
        let mean = self.mean(obs);
        let log_std = self.log_std.val();
        let [batch, act] = mean.dims();
        let log_std_b = log_std.clone().unsqueeze_dim::<2>(0).expand([batch, act]);
        let z = (actions - mean) / log_std_b.clone().exp();
        let log_prob = (z.square().mul_scalar(-0.5) - log_std_b)
            .sum_dim(1)
            .squeeze_dim::<1>(1)
            .sub_scalar(0.5 * (2.0 * std::f32::consts::PI).ln() * act as f32);
        let entropy = log_std
            .add_scalar(0.5 + 0.5 * (2.0 * std::f32::consts::PI).ln())
            .sum();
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
        };
        let model = ActorCritic::new(&shape, -0.5, &mut rng, &device);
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
}
