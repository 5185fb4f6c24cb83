//! The two CoachNet predictors behind one interface.
//!
//! - **CoachNet-WSP** (with state predictor): a two-layer LSTM reads the first `l` steps of
//!   (state, phi); from then on it feeds its own predicted state back in (with phi held at its
//!   step-`l` value) and predicts the states up to the horizon `H`, every `stride`-th step
//!   (`stride = 1` predicts every step, as in the paper; a larger stride rolls out over longer
//!   horizons at the same cost). A feed-forward classifier reads phi, the `l` initial states and
//!   the predicted states and outputs the logit of p(fail). Loss
//!   `k1 * MSE(predicted states, actual states) + k2 * BCE(p, c)`.
//! - **CoachNet-MLP**: a feed-forward classifier on phi and the `l` initial states. Loss
//!   `k2 * BCE`.
//!
//! Shapes: states `[B, l, S]` (normalised; zero-padding stays zero), phi `[B, l]`, targets
//! `[B, P, S]` with `P` = [`CoachDims::predicted_steps`], labels `[B]`.
//!
//! The LSTM cell is written here rather than taken from `burn::nn::Lstm`: one fused gate matrix
//! per input instead of eight separate projections, the exp-based activations of
//! [`crate::rl::policy::tanh`], and initialisation from the run's own random generator (uniform in
//! +/- 1/sqrt(hidden), forget-gate bias 1), so runs are reproducible.

use burn::module::{Module, Param};
use burn::nn::Linear;
use burn::tensor::{Device, Tensor, TensorData};
use rand::Rng;
use rand::RngExt;

use crate::config::{Activation, CoachKind};
use crate::rl::policy::{LayerInit, Mlp, linear_orthogonal, tanh};

/// `sigmoid(x) = 1 / (1 + exp(-x))`, with `x` clamped to +/- 30 to keep `exp` finite.
pub fn sigmoid<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    x.clamp(-30.0, 30.0).neg().exp().add_scalar(1.0).recip()
}

/// A linear layer with weights and bias uniform in +/- `bound` (PyTorch's LSTM initialisation).
fn linear_uniform(
    d_input: usize,
    d_output: usize,
    bound: f32,
    bias: bool,
    rng: &mut impl Rng,
    device: &Device,
) -> Linear {
    let w: Vec<f32> = (0..d_input * d_output)
        .map(|_| rng.random_range(-bound..=bound))
        .collect();
    Linear {
        weight: Param::from_data(TensorData::new(w, [d_input, d_output]), device),
        bias: bias.then(|| {
            let b: Vec<f32> = (0..d_output)
                .map(|_| rng.random_range(-bound..=bound))
                .collect();
            Param::from_data(TensorData::new(b, [d_output]), device)
        }),
    }
}

/// One LSTM layer: gates `[i, f, g, o] = x W_x + h W_h + b`, `c' = f c + i g`, `h' = o tanh(c')`.
#[derive(Module, Debug)]
pub struct LstmLayer {
    /// `[in, 4h]` with the bias.
    pub input: Linear,
    /// `[h, 4h]`, no bias.
    pub recurrent: Linear,
    #[module(skip)]
    hidden: usize,
}

impl LstmLayer {
    /// A layer from `d_input` to `hidden` units.
    pub fn new(d_input: usize, hidden: usize, rng: &mut impl Rng, device: &Device) -> Self {
        let bound = 1.0 / (hidden as f32).sqrt();
        let mut input = linear_uniform(d_input, 4 * hidden, bound, true, rng, device);
        // Forget-gate bias 1: remember by default at the start of training.
        if let Some(bias) = input.bias.take() {
            let mut b: Vec<f32> = bias.val().into_data().try_into_vec().expect("f32 bias");
            b[hidden..2 * hidden].iter_mut().for_each(|v| *v += 1.0);
            input.bias = Some(Param::from_data(TensorData::new(b, [4 * hidden]), device));
        }
        LstmLayer {
            input,
            recurrent: linear_uniform(hidden, 4 * hidden, bound, false, rng, device),
            hidden,
        }
    }

    /// The factors `-[1, 1, 2, 1]` (one per gate block, `[1, 4h]`) that [`Self::step`] multiplies
    /// the gate pre-activations by. Built once per forward pass, on the pass's device.
    pub fn gate_scale(&self, device: &Device) -> Tensor<2> {
        let n = self.hidden;
        let scale: Vec<f32> = [-1.0, -1.0, -2.0, -1.0]
            .into_iter()
            .flat_map(|v| std::iter::repeat_n(v, n))
            .collect();
        Tensor::from_data(TensorData::new(scale, [1, 4 * n]), device)
    }

    /// One step: `x [B, in]`, state `(h, c)` each `[B, hidden]`, `gate_scale` from
    /// [`Self::gate_scale`].
    ///
    /// All four gates go through one sigmoid, with `tanh(z) = 2 sigmoid(2z) - 1` for `g`: the
    /// pre-activations are multiplied by `gate_scale` and then `1 / (1 + exp(.))` runs once over
    /// `[B, 4h]`: half the tensor operations of two sigmoids and a tanh, in each of the
    /// `l + P - 1` steps of each layer (`cargo bench --bench coach` measures a training step).
    pub fn step(
        &self,
        x: Tensor<2>,
        h: Tensor<2>,
        c: Tensor<2>,
        gate_scale: &Tensor<2>,
    ) -> (Tensor<2>, Tensor<2>) {
        let n = self.hidden;
        let gates = self.input.forward(x) + self.recurrent.forward(h);
        let activated = (gates * gate_scale.clone())
            .clamp(-30.0, 30.0)
            .exp()
            .add_scalar(1.0)
            .recip();
        let i = activated.clone().narrow(1, 0, n);
        let f = activated.clone().narrow(1, n, n);
        let g = activated
            .clone()
            .narrow(1, 2 * n, n)
            .mul_scalar(2.0)
            .sub_scalar(1.0);
        let o = activated.narrow(1, 3 * n, n);
        let c = f * c + i * g;
        let h = o * tanh(c.clone());
        (h, c)
    }

    /// Hidden size.
    pub fn hidden(&self) -> usize {
        self.hidden
    }
}

/// CoachNet-WSP.
#[derive(Module, Debug)]
pub struct WspNet {
    /// The stacked LSTM of the state predictor.
    pub layers: Vec<LstmLayer>,
    /// Hidden state of the last layer to the next state, `[h, S]`.
    pub state_head: Linear,
    /// phi, initial states and predicted states to the failure logit.
    pub classifier: Mlp,
    #[module(skip)]
    dims: CoachDims,
}

/// CoachNet-MLP.
#[derive(Module, Debug)]
pub struct MlpNet {
    /// phi and initial states to the failure logit.
    pub classifier: Mlp,
    #[module(skip)]
    dims: CoachDims,
}

/// Sizes shared by both predictors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CoachDims {
    /// State size `S`.
    pub state_dim: usize,
    /// Prefix length `l`.
    pub prefix_len: usize,
    /// Horizon `H`.
    pub horizon: usize,
    /// The state predictor predicts every `stride`-th step after the prefix.
    pub stride: usize,
}

impl CoachDims {
    /// Steps of the episode (0-based) whose states the predictor predicts:
    /// `l - 1 + stride, l - 1 + 2 stride, ...` below `H`.
    pub fn predicted_steps(&self) -> Vec<usize> {
        (1..)
            .map(|k| self.prefix_len - 1 + k * self.stride)
            .take_while(|&t| t < self.horizon)
            .collect()
    }
}

/// Both predictors behind one interface.
#[derive(Module, Debug)]
pub enum CoachModel {
    /// CoachNet-WSP.
    Wsp(WspNet),
    /// CoachNet-MLP.
    Mlp(MlpNet),
}

/// What a forward pass gives.
pub struct CoachOutput {
    /// Failure logits, `[B]`.
    pub logits: Tensor<1>,
    /// Predicted states at [`CoachDims::predicted_steps`], `[B, P, S]` (WSP only).
    pub predicted: Option<Tensor<3>>,
}

impl CoachModel {
    /// A freshly initialised predictor. `lstm` are the WSP LSTM widths, `classifier` the hidden
    /// widths of the feed-forward part.
    pub fn new(
        kind: CoachKind,
        dims: CoachDims,
        lstm: &[usize],
        classifier: &[usize],
        rng: &mut impl Rng,
        device: &Device,
    ) -> Self {
        let sqrt2 = std::f32::consts::SQRT_2;
        // phi and the states in, one logit of p(fail) out.
        let classifier_net = |input: usize, rng: &mut _| {
            Mlp::new(
                input,
                classifier,
                1,
                Activation::Relu,
                LayerInit::Orthogonal {
                    hidden_gain: sqrt2,
                    head_gain: 1.0,
                },
                rng,
                device,
            )
        };
        match kind {
            CoachKind::Wsp => {
                let mut layers = Vec::new();
                let mut d_in = dims.state_dim + 1;
                for &h in lstm {
                    layers.push(LstmLayer::new(d_in, h, rng, device));
                    d_in = h;
                }
                let state_head = linear_orthogonal(d_in, dims.state_dim, 1.0, rng, device);
                let input = 1 + (dims.prefix_len + dims.predicted_steps().len()) * dims.state_dim;
                let classifier = classifier_net(input, rng);
                CoachModel::Wsp(WspNet {
                    layers,
                    state_head,
                    classifier,
                    dims,
                })
            }
            CoachKind::Mlp => {
                let classifier = classifier_net(1 + dims.prefix_len * dims.state_dim, rng);
                CoachModel::Mlp(MlpNet { classifier, dims })
            }
        }
    }

    /// Which predictor this is.
    pub fn kind(&self) -> CoachKind {
        match self {
            CoachModel::Wsp(_) => CoachKind::Wsp,
            CoachModel::Mlp(_) => CoachKind::Mlp,
        }
    }

    /// The sizes.
    pub fn dims(&self) -> CoachDims {
        match self {
            CoachModel::Wsp(m) => m.dims,
            CoachModel::Mlp(m) => m.dims,
        }
    }

    /// Forward pass: `states [B, l, S]`, `phi [B, l]`.
    pub fn forward(&self, states: Tensor<3>, phi: Tensor<2>) -> CoachOutput {
        let [batch, l, s] = states.dims();
        let phi_l = phi.clone().narrow(1, l - 1, 1);
        match self {
            CoachModel::Mlp(m) => {
                let input = Tensor::cat(vec![phi_l, states.reshape([batch, l * s])], 1);
                CoachOutput {
                    logits: m.classifier.forward(input).squeeze_dim::<1>(1),
                    predicted: None,
                }
            }
            CoachModel::Wsp(m) => {
                let device = states.device();
                let mut h: Vec<Tensor<2>> = m
                    .layers
                    .iter()
                    .map(|layer| Tensor::zeros([batch, layer.hidden()], &device))
                    .collect();
                let mut c = h.clone();
                let scales: Vec<Tensor<2>> = m
                    .layers
                    .iter()
                    .map(|layer| layer.gate_scale(&device))
                    .collect();
                let run =
                    |x: Tensor<2>, h: &mut Vec<Tensor<2>>, c: &mut Vec<Tensor<2>>| -> Tensor<2> {
                        let mut input = x;
                        for (k, layer) in m.layers.iter().enumerate() {
                            let (hk, ck) =
                                layer.step(input, h[k].clone(), c[k].clone(), &scales[k]);
                            h[k] = hk.clone();
                            c[k] = ck;
                            input = hk;
                        }
                        m.state_head.forward(input)
                    };
                let mut next = None;
                for t in 0..l {
                    let s_t = states.clone().narrow(1, t, 1).reshape([batch, s]);
                    let p_t = phi.clone().narrow(1, t, 1);
                    next = Some(run(Tensor::cat(vec![s_t, p_t], 1), &mut h, &mut c));
                }
                let count = m.dims.predicted_steps().len();
                let mut predicted = Vec::with_capacity(count);
                let mut current = next.expect("prefix of at least one step");
                for k in 0..count {
                    predicted.push(current.clone());
                    if k + 1 < count {
                        let x = Tensor::cat(vec![current, phi_l.clone()], 1);
                        current = run(x, &mut h, &mut c);
                    }
                }
                let predicted: Tensor<3> = Tensor::stack(predicted, 1);
                let input = Tensor::cat(
                    vec![
                        phi_l,
                        states.reshape([batch, l * s]),
                        predicted.clone().reshape([batch, count * s]),
                    ],
                    1,
                );
                CoachOutput {
                    logits: m.classifier.forward(input).squeeze_dim::<1>(1),
                    predicted: Some(predicted),
                }
            }
        }
    }
}

/// Binary cross-entropy from logits, averaged: `mean(max(z, 0) - z y + log(1 + exp(-|z|)))`.
pub fn bce_with_logits(logits: Tensor<1>, labels: Tensor<1>) -> Tensor<1> {
    let relu = logits.clone().clamp_min(0.0);
    let soft = logits.clone().abs().neg().exp().add_scalar(1.0).log();
    (relu - logits * labels + soft).mean()
}

/// The CoachNet loss: `k1 * MSE(predicted, target) + k2 * BCE(logits, labels)`. Returns
/// `(total, mse, bce)`; MSE is 0 without a state predictor.
pub fn coach_loss(
    output: CoachOutput,
    targets: Option<Tensor<3>>,
    labels: Tensor<1>,
    k1: f32,
    k2: f32,
) -> (Tensor<1>, Tensor<1>, Tensor<1>) {
    let bce = bce_with_logits(output.logits, labels.clone());
    let mse = match (output.predicted, targets) {
        (Some(p), Some(t)) => (p - t).square().mean(),
        _ => Tensor::zeros([1], &labels.device()),
    };
    let total = mse.clone().mul_scalar(k1) + bce.clone().mul_scalar(k2);
    (total, mse, bce)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::policy::{tensor1, to_vec1};

    #[test]
    fn bce_with_logits_by_hand() {
        let device = Device::flex();
        // z = 0: log 2 whatever the label; z = 2, y = 1: log(1 + e^-2); z = -3, y = 1: 3 + log(1 + e^-3).
        let loss = bce_with_logits(
            tensor1(vec![0.0, 2.0, -3.0], &device),
            tensor1(vec![1.0, 1.0, 1.0], &device),
        );
        let expected =
            (2f32.ln() + (1.0 + (-2f32).exp()).ln() + 3.0 + (1.0 + (-3f32).exp()).ln()) / 3.0;
        assert!((to_vec1(loss)[0] - expected).abs() < 1e-6);
    }

    #[test]
    fn sigmoid_matches_the_definition() {
        let device = Device::flex();
        let xs = vec![-40.0, -2.0, 0.0, 1.5, 40.0];
        let ys = to_vec1(sigmoid(tensor1(xs.clone(), &device)));
        for (x, y) in xs.iter().zip(ys) {
            assert!((1.0 / (1.0 + (-x).exp()) - y).abs() < 1e-6);
        }
    }

    /// The one-sigmoid step against the textbook cell, computed in f64 from the same weights:
    /// `i, f, o = sigmoid(z)`, `g = tanh(z)`, `c' = f c + i g`, `h' = o tanh(c')`.
    #[test]
    fn lstm_step_matches_the_textbook_cell() {
        use rand::SeedableRng;
        let device = Device::flex();
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(3);
        let (d_in, n, batch) = (3, 2, 2);
        let layer = LstmLayer::new(d_in, n, &mut rng, &device);
        let values = |t: Tensor<2>| -> Vec<f64> {
            let v: Vec<f32> = t.into_data().try_into_vec().unwrap();
            v.into_iter().map(f64::from).collect()
        };
        let w_x = values(layer.input.weight.val());
        let b: Vec<f64> = values(layer.input.bias.as_ref().unwrap().val().unsqueeze_dim(0));
        let w_h = values(layer.recurrent.weight.val());
        let x = vec![0.5, -1.0, 2.0, 3.0, 0.1, -0.7];
        let h = vec![0.3, -0.2, -0.9, 0.4];
        let c = vec![1.5, -2.5, 0.2, 4.0];
        let to_tensor = |v: &[f64], cols: usize| {
            let v: Vec<f32> = v.iter().map(|&x| x as f32).collect();
            Tensor::<2>::from_data(TensorData::new(v, [batch, cols]), &device)
        };
        let (h_new, c_new) = layer.step(
            to_tensor(&x, d_in),
            to_tensor(&h, n),
            to_tensor(&c, n),
            &layer.gate_scale(&device),
        );
        let (h_new, c_new) = (values(h_new), values(c_new));
        let sig = |z: f64| 1.0 / (1.0 + (-z).exp());
        for r in 0..batch {
            let z = |col: usize| {
                b[col]
                    + (0..d_in)
                        .map(|k| x[r * d_in + k] * w_x[k * 4 * n + col])
                        .sum::<f64>()
                    + (0..n)
                        .map(|k| h[r * n + k] * w_h[k * 4 * n + col])
                        .sum::<f64>()
            };
            for j in 0..n {
                let (i, f, g, o) = (
                    sig(z(j)),
                    sig(z(n + j)),
                    z(2 * n + j).tanh(),
                    sig(z(3 * n + j)),
                );
                let c_expected = f * c[r * n + j] + i * g;
                let h_expected = o * c_expected.tanh();
                assert!((c_new[r * n + j] - c_expected).abs() < 1e-5, "c {r} {j}");
                assert!((h_new[r * n + j] - h_expected).abs() < 1e-5, "h {r} {j}");
            }
        }
    }
}
