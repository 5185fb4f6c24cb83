//! Policies in and out: importing a policy trained elsewhere as a checkpoint, so that
//! `coachnet eval` and `replay` measure it on the same scenarios, with the same physics and
//! rules, as a policy trained here; and exporting a checkpoint's actor in the same format, so
//! that another simulator can run it (`benches/zoo/pybullet_eval.py` runs one in PyBullet).
//!
//! The policy file is JSON, with the actor in PyTorch's `nn.Linear` layout:
//!
//! ```json
//! {
//!   "env": "walker2d",
//!   "activation": "relu",
//!   "time_feature": true,
//!   "actor": [
//!     { "weight": [[0.1, -0.2], [0.0, 0.3]], "bias": [0.0, 0.1] },
//!     { "weight": [[0.5, 0.5]], "bias": [0.0] }
//!   ],
//!   "observation_normalization": { "mean": [0.0, 0.0], "var": [1.0, 1.0], "clip": 10.0 },
//!   "source": "rl-baselines3-zoo ppo/Walker2DBulletEnv-v0_1"
//! }
//! ```
//!
//! - `actor`: the layers from input to action mean, each `weight` `[d_out][d_in]` and `bias`
//!   `[d_out]`; `activation` (`relu` or `tanh`) follows every layer but the last. The first
//!   layer's input is the environment's observation, plus the time feature when `time_feature`
//!   is set (see [`time_feature`](crate::rl::time_feature)); the last layer's output is the action.
//! - `observation_normalization` (optional): `(x - mean) / sqrt(var + 1e-8)` clipped to
//!   `+/- clip`, per input dimension, time feature included: Stable-Baselines3's
//!   `VecNormalize.obs_rms` with its `clip_obs`. `count` (optional, default 1) is the number of
//!   samples behind the statistics, which matters only if the checkpoint is trained further.
//!
//! The action is the actor's output clipped to `[-1, 1]`, as evaluation here acts (the mean of
//! the Gaussian; with gSDE the mean too). The critic is not imported: it starts as a fresh
//! network, so evaluation is exact but further training starts with an untrained value function.

use serde::{Deserialize, Serialize};
use std::path::Path;

use burn::module::Param;
use burn::nn::Linear;
use burn::tensor::TensorData;

use crate::agent::state::{AgentMode, AgentState};
use crate::checkpoint::{self, Checkpoint};
use crate::config::{Activation, Config};
use crate::env::EnvSpec;
use crate::envs::factory::EnvFactory;
use crate::episode::StepCounters;
use crate::error::{Error, Result};
use crate::experiment::env_spec;
use crate::rl::normalize::RunningMeanStd;
use crate::rl::policy::{Mlp, to_vec, to_vec1};

/// One `nn.Linear`: `weight` `[d_out][d_in]`, `bias` `[d_out]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinearLayer {
    /// Rows of the weight matrix, one per output.
    pub weight: Vec<Vec<f32>>,
    /// One per output.
    pub bias: Vec<f32>,
}

/// Running observation statistics, as Stable-Baselines3's `VecNormalize` keeps them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationNormalization {
    /// Mean per input dimension.
    pub mean: Vec<f64>,
    /// Variance per input dimension.
    pub var: Vec<f64>,
    /// Normalised inputs are clipped to `+/- clip`.
    pub clip: f32,
    /// Samples behind the statistics.
    #[serde(default = "one")]
    pub count: f64,
}

fn one() -> f64 {
    1.0
}

/// A deterministic MLP policy trained elsewhere (the module documentation gives the format).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExternalPolicy {
    /// Environment name, as registered here.
    pub env: String,
    /// Hidden activation.
    pub activation: Activation,
    /// Whether the input ends with the time feature.
    #[serde(default)]
    pub time_feature: bool,
    /// Layers from the input to the action mean.
    pub actor: Vec<LinearLayer>,
    /// Observation normalisation, if the policy was trained with it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub observation_normalization: Option<ObservationNormalization>,
    /// Where the weights came from, for the record.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
}

impl ExternalPolicy {
    /// Reads a policy file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        serde_json::from_str(&text).map_err(|e| Error::PolicyImport {
            path: path.to_path_buf(),
            reason: format!("not a policy file ({e}); the format is in `coachnet import --help`"),
        })
    }

    /// Hidden widths: every layer's output but the last.
    pub fn hidden(&self) -> Vec<usize> {
        let n = self.actor.len().saturating_sub(1);
        self.actor[..n].iter().map(|l| l.bias.len()).collect()
    }

    /// Checks that the layers chain from `input_dim` to `action_dim`, that every row has its
    /// layer's width, that the statistics have one entry per input, and that every number is
    /// finite (variances non-negative). Returns what is wrong, in words.
    pub fn check(&self, input_dim: usize, action_dim: usize) -> std::result::Result<(), String> {
        if self.actor.len() < 2 {
            return Err(format!(
                "the actor has {} layer(s); it needs at least one hidden layer and a head",
                self.actor.len()
            ));
        }
        let mut width = input_dim;
        for (i, layer) in self.actor.iter().enumerate() {
            let out = layer.bias.len();
            if layer.weight.len() != out {
                return Err(format!(
                    "actor layer {i}: {} weight rows but {out} biases (weight is [d_out][d_in])",
                    layer.weight.len()
                ));
            }
            if let Some((r, row)) = layer
                .weight
                .iter()
                .enumerate()
                .find(|(_, r)| r.len() != width)
            {
                return Err(format!(
                    "actor layer {i}, weight row {r}: {} inputs, expected {width} (the \
                     observation{} or the previous layer's width)",
                    row.len(),
                    if self.time_feature {
                        " plus the time feature"
                    } else {
                        ""
                    }
                ));
            }
            let finite = layer
                .bias
                .iter()
                .chain(layer.weight.iter().flatten())
                .all(|x| x.is_finite());
            if !finite {
                return Err(format!("actor layer {i} holds a NaN or an infinity"));
            }
            width = out;
        }
        if width != action_dim {
            return Err(format!(
                "the actor outputs {width} values, but `{}` takes {action_dim} actions",
                self.env
            ));
        }
        if let Some(norm) = &self.observation_normalization {
            for (what, values) in [("mean", &norm.mean), ("var", &norm.var)] {
                if values.len() != input_dim {
                    return Err(format!(
                        "observation_normalization.{what} has {} entries, expected {input_dim}",
                        values.len()
                    ));
                }
                if !values.iter().all(|x| x.is_finite()) {
                    return Err(format!(
                        "observation_normalization.{what} holds a NaN or an infinity"
                    ));
                }
            }
            if norm.var.iter().any(|v| *v < 0.0) {
                return Err("observation_normalization.var holds a negative variance".into());
            }
            let positive = |x: f64| x.is_finite() && x > 0.0;
            if !(positive(f64::from(norm.clip)) && positive(norm.count)) {
                return Err("observation_normalization needs clip > 0 and count > 0".into());
            }
        }
        Ok(())
    }
}

/// A burn `Linear` (weight `[d_in, d_out]`) from a PyTorch-layout layer (`[d_out][d_in]`).
pub fn transposed_linear(layer: &LinearLayer, device: &burn::tensor::Device) -> Linear {
    let (d_out, d_in) = (layer.bias.len(), layer.weight.first().map_or(0, Vec::len));
    let mut weight = vec![0.0f32; d_in * d_out];
    for (o, row) in layer.weight.iter().enumerate() {
        for (i, w) in row.iter().enumerate() {
            weight[i * d_out + o] = *w;
        }
    }
    Linear {
        weight: Param::from_data(TensorData::new(weight, [d_in, d_out]), device),
        bias: Some(Param::from_data(
            TensorData::new(layer.bias.clone(), [d_out]),
            device,
        )),
    }
}

/// A PyTorch-layout layer (`[d_out][d_in]`) from a burn `Linear` (weight `[d_in, d_out]`).
pub fn pytorch_layer(linear: &Linear) -> LinearLayer {
    let [d_in, d_out] = linear.weight.val().dims();
    let weight = to_vec(linear.weight.val());
    let bias = linear
        .bias
        .as_ref()
        .map_or_else(|| vec![0.0; d_out], |b| to_vec1(b.val()));
    LinearLayer {
        weight: (0..d_out)
            .map(|o| (0..d_in).map(|i| weight[i * d_out + o]).collect())
            .collect(),
        bias,
    }
}

/// The actor of `checkpoint` as a policy file: its layers, time feature and observation
/// normalisation, and the checkpoint's path as the source.
pub fn export_policy(checkpoint: &Checkpoint, spec: &EnvSpec) -> Result<ExternalPolicy> {
    let agent = checkpoint.to_agent(spec, 1, AgentMode::Evaluate)?;
    let normalize = agent.ppo.normalize_observations;
    Ok(ExternalPolicy {
        env: spec.name.clone(),
        activation: agent.shape.activation,
        time_feature: agent.shape.time_feature,
        actor: agent
            .acting
            .actor
            .layers
            .iter()
            .map(pytorch_layer)
            .collect(),
        observation_normalization: normalize.then(|| ObservationNormalization {
            mean: agent.obs_stats.mean.clone(),
            var: agent.obs_stats.var.clone(),
            clip: agent.ppo.observation_clip,
            count: agent.obs_stats.count,
        }),
        source: Some(format!("coachnet checkpoint {}", checkpoint.dir.display())),
    })
}

/// Writes `policy` as a checkpoint directory `out` (which must not exist) for `env`, with
/// `base`'s hyperparameters and the policy's shape, time feature and normalisation.
pub fn import_policy(
    policy: &ExternalPolicy,
    policy_path: &Path,
    base: &Config,
    env: &EnvFactory,
    out: &Path,
) -> Result<()> {
    let refuse = |reason: String| Error::PolicyImport {
        path: policy_path.to_path_buf(),
        reason,
    };
    if base.env.name != policy.env {
        return Err(refuse(format!(
            "is for `{}`, but the config is for `{}`; pass a config for `{}` with --config",
            policy.env, base.env.name, policy.env
        )));
    }
    let spec = env_spec(env)?;
    let input_dim = spec.observation_dim + usize::from(policy.time_feature);
    policy.check(input_dim, spec.action_dim).map_err(refuse)?;

    let mut config = base.clone();
    config.policy.hidden = policy.hidden();
    config.policy.activation = policy.activation;
    config.policy.time_feature = policy.time_feature;
    config.policy.gsde = false;
    config.ppo.normalize_observations = policy.observation_normalization.is_some();
    if let Some(norm) = &policy.observation_normalization {
        config.ppo.observation_clip = norm.clip;
    }
    config.validate()?;

    let mut agent = AgentState::new(&config, &spec, AgentMode::Train)?;
    let learner = agent
        .learner
        .as_mut()
        .expect("a training agent has a learner");
    let device = learner.model.log_std.val().device();
    let layers = policy
        .actor
        .iter()
        .map(|layer| transposed_linear(layer, &device))
        .collect();
    learner.model.actor = Mlp::from_layers(layers, policy.activation);
    if let Some(norm) = &policy.observation_normalization {
        agent.obs_stats = RunningMeanStd {
            mean: norm.mean.clone(),
            var: norm.var.clone(),
            count: norm.count,
        };
    }
    agent.refresh_acting_model();
    checkpoint::save(
        out,
        &agent,
        None,
        &spec,
        StepCounters::default(),
        0,
        &config,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::policy::tensor2;
    use burn::tensor::Device;

    fn policy(json: &str) -> ExternalPolicy {
        serde_json::from_str(json).expect("a policy file")
    }

    const TWO_LAYERS: &str = r#"{
        "env": "cartpole", "activation": "relu",
        "actor": [
            { "weight": [[1.0, -1.0], [0.5, 2.0]], "bias": [0.0, -1.0] },
            { "weight": [[2.0, -3.0]], "bias": [0.25] }
        ]
    }"#;

    #[test]
    fn pytorch_layers_become_the_same_function() {
        let p = policy(TWO_LAYERS);
        assert_eq!(p.hidden(), vec![2]);
        assert_eq!(p.check(2, 1), Ok(()));
        let device = Device::flex();
        let layers = p
            .actor
            .iter()
            .map(|l| transposed_linear(l, &device))
            .collect();
        let mlp = Mlp::from_layers(layers, Activation::Relu);
        // x = (1, 0.5): hidden = relu(1 - 0.5, 0.5 + 1 - 1) = (0.5, 0.5);
        // out = 2 * 0.5 - 3 * 0.5 + 0.25 = -0.25.
        // x = (-1, 1): hidden = relu(-2, -0.5 + 2 - 1) = (0, 0.5); out = -1.5 + 0.25 = -1.25.
        let out = to_vec(mlp.forward(tensor2(vec![1.0, 0.5, -1.0, 1.0], 2, 2, &device)));
        assert_eq!(out, vec![-0.25, -1.25]);
    }

    #[test]
    fn a_layer_goes_back_to_the_pytorch_layout_unchanged() {
        let p = policy(TWO_LAYERS);
        let device = Device::flex();
        for layer in &p.actor {
            assert_eq!(&pytorch_layer(&transposed_linear(layer, &device)), layer);
        }
    }

    #[test]
    fn shapes_that_do_not_chain_are_named() {
        let p = policy(TWO_LAYERS);
        let err = p.check(3, 1).unwrap_err();
        assert!(
            err.contains("layer 0, weight row 0: 2 inputs, expected 3"),
            "{err}"
        );
        let err = p.check(2, 2).unwrap_err();
        assert!(
            err.contains("outputs 1 values") && err.contains("takes 2 actions"),
            "{err}"
        );
        let mut ragged = p.clone();
        ragged.actor[1].bias.push(0.0);
        let err = ragged.check(2, 1).unwrap_err();
        assert!(err.contains("1 weight rows but 2 biases"), "{err}");
        let mut head_only = p.clone();
        head_only.actor.remove(0);
        assert!(
            head_only
                .check(2, 1)
                .unwrap_err()
                .contains("at least one hidden layer")
        );
        let mut nan = p.clone();
        nan.actor[0].weight[1][0] = f32::NAN;
        assert!(nan.check(2, 1).unwrap_err().contains("NaN"));
    }

    #[test]
    fn statistics_need_one_entry_per_input_and_sane_values() {
        let mut p = policy(TWO_LAYERS);
        p.observation_normalization = Some(ObservationNormalization {
            mean: vec![0.0, 1.0],
            var: vec![1.0, 4.0],
            clip: 10.0,
            count: 1.0,
        });
        assert_eq!(p.check(2, 1), Ok(()));
        let norm = p.observation_normalization.as_mut().unwrap();
        norm.var = vec![1.0, -4.0];
        assert!(p.check(2, 1).unwrap_err().contains("negative variance"));
        let norm = p.observation_normalization.as_mut().unwrap();
        norm.var = vec![1.0];
        let err = p.check(2, 1).unwrap_err();
        assert!(err.contains("var has 1 entries, expected 2"), "{err}");
    }
}
