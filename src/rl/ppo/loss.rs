//! PPO's losses and the maths around the update, as pure functions: checked against
//! hand-computed values.

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::tensor::Tensor;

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
    use crate::rl::policy::tensor1;
    use burn::tensor::Device;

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

    /// Every parameter of `model`, flattened in visiting order.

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

    /// A 2-in, 1-out linear layer with gradients weight = (3, 0), bias = 4: global norm 5.
    #[test]
    fn global_gradient_norm_clipping_by_hand() {
        use burn::nn::LinearConfig;
        let device = Device::flex();
        let layer = LinearConfig::new(2, 1).init(&device);
        let grads_of = |layer: &burn::nn::Linear| {
            let mut grads = GradientsParams::new();
            grads.register(
                layer.weight.id,
                Tensor::<2>::from_floats([[3.0], [0.0]], &device),
            );
            let bias = layer.bias.as_ref().expect("a bias");
            grads.register(bias.id, Tensor::<1>::from_floats([4.0], &device));
            grads
        };
        let bias = layer.bias.as_ref().expect("a bias").id;
        let values = |grads: &GradientsParams| -> (Vec<f32>, Vec<f32>) {
            let weight = grads.get::<2>(layer.weight.id).unwrap().into_data();
            let bias = grads.get::<1>(bias).unwrap().into_data();
            (
                weight.try_to_vec::<f32>().unwrap(),
                bias.try_to_vec::<f32>().unwrap(),
            )
        };
        // Under the limit: untouched, and the norm is reported.
        let mut grads = grads_of(&layer);
        assert!((clip_global_grad_norm(&layer, &mut grads, 10.0) - 5.0).abs() < 1e-6);
        assert_eq!(values(&grads), (vec![3.0, 0.0], vec![4.0]));
        // Over it: every gradient scaled by 1 / 5, so the new norm is 1.
        let mut grads = grads_of(&layer);
        assert!((clip_global_grad_norm(&layer, &mut grads, 1.0) - 5.0).abs() < 1e-6);
        let (w, b) = values(&grads);
        assert!((w[0] - 0.6).abs() < 1e-6 && w[1] == 0.0, "{w:?}");
        assert!((b[0] - 0.8).abs() < 1e-6, "{b:?}");
    }
}
