//! Run configuration: one TOML document, every default written out.
//!
//! A config is resolved in three layers: [`Config::default`], then a preset or file, then
//! `--set key=value` overrides (dotted paths for nested keys). Unknown keys are rejected with the
//! full dotted path and the keys that do exist at that level; values are range-checked by
//! [`Config::validate`] before anything is written to disk.

use serde::{Deserialize, Serialize};
use std::path::Path;

use crate::error::{Error, Result};

/// Presets compiled into the binary, by name. The files live in `assets/experiments/`.
pub const PRESETS: &[(&str, &str)] = &[
    (
        "cartpole",
        include_str!("../assets/experiments/cartpole.toml"),
    ),
    ("smoke", include_str!("../assets/experiments/smoke.toml")),
    ("hopper", include_str!("../assets/experiments/hopper.toml")),
    (
        "walker2d",
        include_str!("../assets/experiments/walker2d.toml"),
    ),
    (
        "halfcheetah",
        include_str!("../assets/experiments/halfcheetah.toml"),
    ),
    (
        "experiment",
        include_str!("../assets/experiments/experiment.toml"),
    ),
];

/// The training preset of `coachnet train` without `--config`.
pub const DEFAULT_PRESET: &str = "cartpole";

/// The experiment that `coachnet` runs when it is given no arguments.
pub const DEFAULT_EXPERIMENT: &str = "experiment";

/// A whole run: environment, learner, sampler, evaluation and checkpoints.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Master seed. Scenario seeds, action noise, weight initialisation and minibatch order all
    /// derive from it, so one seed gives one run.
    pub seed: u64,
    /// Number of environment instances stepped in lock-step.
    pub n_envs: usize,
    /// Environment-step budget, counting every step taken (rejected prefixes included).
    pub total_steps: u64,
    /// Which environment to train on.
    pub env: EnvConfig,
    /// Actor-critic network shape.
    pub policy: PolicyConfig,
    /// PPO hyperparameters.
    pub ppo: PpoConfig,
    /// Episode acceptance rule.
    pub sampler: SamplerConfig,
    /// Held-out evaluation at the end of training.
    pub eval: EvalConfig,
    /// Checkpoint cadence.
    pub checkpoint: CheckpointConfig,
    /// Physics world layout.
    pub physics: PhysicsConfig,
    /// The failure predictor.
    pub coach: CoachConfig,
    /// The VMC-versus-ADV experiment.
    pub experiment: ExperimentConfig,
    /// Rerun logging (when a `--rerun` sink is given).
    pub telemetry: crate::telemetry::TelemetryConfig,
}

/// CoachNet: data, architectures and training.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CoachConfig {
    /// Predictor that adversarial sampling uses: `wsp` or `mlp` (both are trained in stage 1).
    pub model: String,
    /// Horizon `H`: an episode fails if it terminates within its first `H` steps.
    pub horizon: usize,
    /// WSP predicts the state every `predict_stride` steps from the prefix up to `H` (1: every
    /// step, as in the paper).
    pub predict_stride: usize,
    /// Largest number of episodes kept.
    pub capacity: usize,
    /// Stage 1 collects data once the mean training return (last 100 episodes) reaches this.
    pub collect_after_return: f64,
    /// Episodes to collect in stage 1 before training CoachNet.
    pub stage1_episodes: usize,
    /// phi = agent age in environment steps / `phi_scale`.
    pub phi_scale: f64,
    /// WSP: LSTM widths (paper: [1024, 512]).
    pub wsp_lstm: Vec<usize>,
    /// WSP: classifier hidden widths (paper: [1024, 512]).
    pub wsp_classifier: Vec<usize>,
    /// MLP: hidden widths (paper: [1024, 512, 256, 128]).
    pub mlp_hidden: Vec<usize>,
    /// Weight of the state-prediction MSE.
    pub k1: f32,
    /// Weight of the classification BCE.
    pub k2: f32,
    /// Adam learning rate.
    pub learning_rate: f64,
    /// Episodes per minibatch.
    pub batch_size: usize,
    /// Minibatch steps of the initial training (each predictor).
    pub train_steps: usize,
    /// Fine-tune every this many environment steps in stage 2 (`M`); a pass due at the run's
    /// last step is skipped.
    pub finetune_every: u64,
    /// Minibatch steps per fine-tuning.
    pub finetune_steps: usize,
    /// Recency weighting: a record's weight halves this many records back from the newest.
    pub recency_half_life: f64,
    /// Smallest failure share in a batch.
    pub min_failure_share: f64,
    /// Largest failure share in a batch.
    pub max_failure_share: f64,
}

/// The experiment: stage 1 to the threshold, then VMC and ADV with equal step budgets.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    /// Stage-1 step budget (the run stops earlier once the data is collected).
    pub stage1_max_steps: u64,
    /// Stage-2 step budget of each of VMC and ADV (rejected prefixes included).
    pub stage2_steps: u64,
    /// PPO's learning rate in stage 2 (both VMC and ADV), annealed to 0 over `stage2_steps`
    /// when `ppo.anneal_lr` is set. Stage 1 ends with its rate annealed to about 0 and a
    /// low-entropy policy; starting stage 2 at stage 1's peak rate makes the KL limit stop each
    /// update after a few minibatches.
    pub stage2_learning_rate: f64,
    /// Checkpoint (and evaluate) every this many stage-2 steps.
    pub checkpoint_every: u64,
    /// Held-out evaluation episodes per checkpoint.
    pub eval_episodes: usize,
    /// Held-out seeds for CoachNet's predictor-quality table.
    pub coach_eval_episodes: usize,
}

/// How the physics of the instances is laid out and stepped.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PhysicsConfig {
    /// `separate` (one rapier world per instance, stepped in parallel) or `shared` (one world,
    /// robots isolated by collision groups).
    pub worlds: String,
    /// Threads stepping separate worlds.
    pub threads: usize,
}

/// Which environment to build.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EnvConfig {
    /// Registered environment name, e.g. `cartpole`.
    pub name: String,
}

/// Gaussian MLP actor-critic. Actor and critic are separate networks of the same shape.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PolicyConfig {
    /// Hidden layer widths, e.g. `[64, 64]`.
    pub hidden: Vec<usize>,
    /// Hidden activation: `tanh` or `relu`.
    pub activation: String,
    /// Initial log standard deviation of the action distribution (state-independent).
    pub init_log_std: f32,
}

/// PPO hyperparameters, named as in CleanRL's `ppo_continuous_action.py`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PpoConfig {
    /// Accepted transitions per environment instance per rollout; the batch is `n_steps * n_envs`.
    pub n_steps: usize,
    /// Adam learning rate.
    pub learning_rate: f64,
    /// Anneal the learning rate linearly to zero over `total_steps`.
    pub anneal_lr: bool,
    /// Discount factor.
    pub gamma: f32,
    /// GAE lambda.
    pub gae_lambda: f32,
    /// Passes over each rollout.
    pub n_epochs: usize,
    /// Minibatches per epoch.
    pub n_minibatches: usize,
    /// Surrogate clipping coefficient (epsilon).
    pub clip_coef: f32,
    /// Clip the value loss around the old value estimate, with the same coefficient.
    pub clip_value_loss: bool,
    /// Entropy bonus coefficient.
    pub ent_coef: f32,
    /// Value loss coefficient.
    pub vf_coef: f32,
    /// Global gradient-norm clipping threshold.
    pub max_grad_norm: f32,
    /// Stop the epoch loop early once the approximate KL exceeds this; 0 disables it.
    pub target_kl: f32,
    /// Normalise advantages per minibatch.
    pub normalize_advantages: bool,
    /// Normalise observations with running mean and variance (frozen in evaluation).
    pub normalize_observations: bool,
    /// Scale rewards by the running standard deviation of the discounted return.
    pub normalize_rewards: bool,
    /// Clip normalised observations to +/- this value.
    pub observation_clip: f32,
    /// Clip scaled rewards to +/- this value.
    pub reward_clip: f32,
    /// Adam epsilon.
    pub adam_epsilon: f32,
    /// Threads for the PPO update: with 2, the actor's and the critic's losses and gradients
    /// (which share no parameter) are computed side by side; with 1, one after the other. Both
    /// give the same update bit for bit. Collection and update never overlap, so the update's
    /// second thread is the core that stepped physics a moment before.
    pub learner_threads: usize,
}

/// How episodes are accepted after their prefix.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SamplerConfig {
    /// `vmc` (vanilla Monte Carlo: accept every episode) or `coachnet` (adversarial sampling).
    pub rule: String,
    /// Prefix length `l`: the verdict is given after this many steps of an episode.
    pub prefix_len: usize,
    /// Exponent on the predicted failure probability: `p = min(f^alpha + mu, 1)`.
    pub alpha: f32,
    /// Initial `mu`.
    pub mu0: f32,
    /// `constant` or `linear` (from `mu0` to 1 over `mu_ramp_steps`).
    pub mu_schedule: String,
    /// Steps of the linear ramp; 0 means the whole run (`total_steps`).
    pub mu_ramp_steps: u64,
}

/// Held-out evaluation.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EvalConfig {
    /// Number of evaluation episodes, with seeds `seed_start .. seed_start + episodes`.
    pub episodes: usize,
    /// First evaluation scenario seed. Training scenario seeds never fall in this range.
    pub seed_start: u64,
    /// Instances stepped in parallel during evaluation.
    pub n_envs: usize,
}

/// Checkpoint cadence.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CheckpointConfig {
    /// Save a checkpoint every this many environment steps; 0 keeps only the final one.
    pub every_steps: u64,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            seed: 1,
            n_envs: 8,
            total_steps: 100_000,
            env: EnvConfig {
                name: "cartpole".into(),
            },
            policy: PolicyConfig {
                hidden: vec![64, 64],
                activation: "tanh".into(),
                init_log_std: 0.0,
            },
            ppo: PpoConfig {
                n_steps: 256,
                learning_rate: 3e-4,
                anneal_lr: true,
                gamma: 0.99,
                gae_lambda: 0.95,
                n_epochs: 10,
                n_minibatches: 32,
                clip_coef: 0.2,
                clip_value_loss: true,
                ent_coef: 0.0,
                vf_coef: 0.5,
                max_grad_norm: 0.5,
                target_kl: 0.0,
                normalize_advantages: true,
                normalize_observations: true,
                normalize_rewards: true,
                observation_clip: 10.0,
                reward_clip: 10.0,
                adam_epsilon: 1e-5,
                learner_threads: 2,
            },
            sampler: SamplerConfig {
                rule: "vmc".into(),
                prefix_len: 5,
                alpha: 1.0,
                mu0: 0.1,
                mu_schedule: "linear".into(),
                mu_ramp_steps: 0,
            },
            eval: EvalConfig {
                episodes: 50,
                seed_start: 1_000_000,
                n_envs: 10,
            },
            checkpoint: CheckpointConfig { every_steps: 0 },
            physics: PhysicsConfig {
                worlds: "separate".into(),
                threads: 2,
            },
            coach: CoachConfig {
                model: "wsp".into(),
                horizon: 50,
                predict_stride: 1,
                capacity: 20_000,
                collect_after_return: 500.0,
                stage1_episodes: 1000,
                phi_scale: 1e6,
                wsp_lstm: vec![64, 64],
                wsp_classifier: vec![128, 64],
                mlp_hidden: vec![128, 64, 32, 16],
                k1: 1.0,
                k2: 1.0,
                learning_rate: 1e-3,
                batch_size: 64,
                train_steps: 1000,
                finetune_every: 100_000,
                finetune_steps: 100,
                recency_half_life: 2000.0,
                min_failure_share: 0.3,
                max_failure_share: 0.7,
            },
            experiment: ExperimentConfig {
                stage1_max_steps: 1_000_000,
                stage2_steps: 500_000,
                stage2_learning_rate: 3e-4,
                checkpoint_every: 50_000,
                eval_episodes: 50,
                coach_eval_episodes: 100,
            },
            telemetry: crate::telemetry::TelemetryConfig::default(),
        }
    }
}

impl Config {
    /// Resolves `--config` (a preset name or a TOML file) and the `--set` overrides into a
    /// validated config.
    pub fn resolve(source: &str, overrides: &[String]) -> Result<Config> {
        let text = preset_or_file(source)?;
        Config::from_layers(&text, overrides)
    }

    /// Parses a TOML document over the defaults, applies `key=value` overrides and validates.
    pub fn from_layers(text: &str, overrides: &[String]) -> Result<Config> {
        let mut tree = toml::Value::try_from(Config::default())
            .map_err(|e| Error::InvalidConfig(e.to_string()))?;
        let layer: toml::Table =
            toml::from_str(text).map_err(|e| Error::InvalidConfig(e.to_string()))?;
        merge_checked(&mut tree, toml::Value::Table(layer), "")?;
        for item in overrides {
            apply_override(&mut tree, item)?;
        }
        let resolved = toml::to_string(&tree).map_err(|e| Error::InvalidConfig(e.to_string()))?;
        let config: Config =
            toml::from_str(&resolved).map_err(|e| Error::InvalidConfig(e.to_string()))?;
        config.validate()?;
        Ok(config)
    }

    /// Reads a resolved config file (as written into a run directory).
    pub fn load(path: &Path) -> Result<Config> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Config::from_layers(&text, &[])
    }

    /// The config as TOML, every key written out.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a Config always serialises to TOML")
    }

    /// The PPO batch size: accepted transitions per update.
    pub fn batch_size(&self) -> usize {
        self.ppo.n_steps * self.n_envs
    }

    /// The physics settings of an App for this config.
    pub fn physics_settings(&self) -> crate::physics::PhysicsSettings {
        crate::physics::PhysicsSettings {
            layout: crate::physics::WorldLayout::parse(&self.physics.worlds)
                .unwrap_or(crate::physics::WorldLayout::Separate),
            threads: self.physics.threads,
            counters: false,
        }
    }

    /// The minibatch size: the batch split into `ppo.n_minibatches` parts.
    pub fn minibatch_size(&self) -> usize {
        self.batch_size() / self.ppo.n_minibatches
    }

    /// Checks every value against its allowed range, naming the key on failure.
    pub fn validate(&self) -> Result<()> {
        int_range("n_envs", self.n_envs as u64, 1, 4096)?;
        int_range("total_steps", self.total_steps, 1, 1_000_000_000_000)?;
        if self.env.name.trim().is_empty() {
            return Err(out_of_range(
                "env.name",
                "\"\"",
                "a registered environment name",
            ));
        }
        if self.policy.hidden.is_empty() || self.policy.hidden.iter().any(|&w| w == 0 || w > 8192) {
            return Err(out_of_range(
                "policy.hidden",
                &format!("{:?}", self.policy.hidden),
                "one or more layer widths in 1..=8192",
            ));
        }
        one_of(
            "policy.activation",
            &self.policy.activation,
            &["tanh", "relu"],
        )?;
        float_range(
            "policy.init_log_std",
            self.policy.init_log_std as f64,
            -5.0,
            2.0,
        )?;
        let p = &self.ppo;
        int_range("ppo.n_steps", p.n_steps as u64, 1, 1_000_000)?;
        float_range_open_low("ppo.learning_rate", p.learning_rate, 0.0, 1.0)?;
        float_range("ppo.gamma", p.gamma as f64, 0.0, 1.0)?;
        float_range("ppo.gae_lambda", p.gae_lambda as f64, 0.0, 1.0)?;
        int_range("ppo.n_epochs", p.n_epochs as u64, 1, 1000)?;
        int_range(
            "ppo.n_minibatches",
            p.n_minibatches as u64,
            1,
            self.batch_size() as u64,
        )?;
        float_range("ppo.clip_coef", p.clip_coef as f64, 0.0, 1.0)?;
        float_range("ppo.ent_coef", p.ent_coef as f64, 0.0, 1.0)?;
        float_range("ppo.vf_coef", p.vf_coef as f64, 0.0, 100.0)?;
        float_range_open_low("ppo.max_grad_norm", p.max_grad_norm as f64, 0.0, 1e6)?;
        float_range("ppo.target_kl", p.target_kl as f64, 0.0, 10.0)?;
        float_range_open_low("ppo.observation_clip", p.observation_clip as f64, 0.0, 1e6)?;
        float_range_open_low("ppo.reward_clip", p.reward_clip as f64, 0.0, 1e6)?;
        float_range_open_low("ppo.adam_epsilon", p.adam_epsilon as f64, 0.0, 1.0)?;
        int_range("ppo.learner_threads", p.learner_threads as u64, 1, 2)?;
        one_of("sampler.rule", &self.sampler.rule, &["vmc", "coachnet"])?;
        int_range(
            "sampler.prefix_len",
            self.sampler.prefix_len as u64,
            1,
            10_000,
        )?;
        float_range("sampler.alpha", self.sampler.alpha as f64, 0.0, 100.0)?;
        float_range_open_low("sampler.mu0", self.sampler.mu0 as f64, 0.0, 1.0)?;
        one_of(
            "sampler.mu_schedule",
            &self.sampler.mu_schedule,
            &["constant", "linear"],
        )?;
        let c = &self.coach;
        one_of("coach.model", &c.model, &["wsp", "mlp"])?;
        int_range("coach.horizon", c.horizon as u64, 2, 10_000)?;
        if self.sampler.prefix_len >= c.horizon {
            return Err(out_of_range(
                "sampler.prefix_len",
                &self.sampler.prefix_len.to_string(),
                &format!(
                    "allowed 1..{} (below coach.horizon = {})",
                    c.horizon, c.horizon
                ),
            ));
        }
        int_range(
            "coach.predict_stride",
            c.predict_stride as u64,
            1,
            c.horizon as u64,
        )?;
        int_range("coach.capacity", c.capacity as u64, 1, 10_000_000)?;
        int_range(
            "coach.stage1_episodes",
            c.stage1_episodes as u64,
            1,
            10_000_000,
        )?;
        float_range_open_low("coach.phi_scale", c.phi_scale, 0.0, 1e15)?;
        for (key, widths) in [
            ("coach.wsp_lstm", &c.wsp_lstm),
            ("coach.wsp_classifier", &c.wsp_classifier),
            ("coach.mlp_hidden", &c.mlp_hidden),
        ] {
            if widths.is_empty() || widths.iter().any(|&w| w == 0 || w > 8192) {
                return Err(out_of_range(
                    key,
                    &format!("{widths:?}"),
                    "one or more widths in 1..=8192",
                ));
            }
        }
        float_range("coach.k1", c.k1 as f64, 0.0, 1e6)?;
        float_range("coach.k2", c.k2 as f64, 0.0, 1e6)?;
        float_range_open_low("coach.learning_rate", c.learning_rate, 0.0, 1.0)?;
        int_range("coach.batch_size", c.batch_size as u64, 1, 1_000_000)?;
        int_range("coach.finetune_every", c.finetune_every, 1, u64::MAX / 2)?;
        float_range_open_low("coach.recency_half_life", c.recency_half_life, 0.0, 1e12)?;
        float_range("coach.min_failure_share", c.min_failure_share, 0.0, 1.0)?;
        float_range(
            "coach.max_failure_share",
            c.max_failure_share,
            c.min_failure_share,
            1.0,
        )?;
        let e = &self.experiment;
        int_range(
            "experiment.stage1_max_steps",
            e.stage1_max_steps,
            1,
            1_000_000_000_000,
        )?;
        int_range(
            "experiment.stage2_steps",
            e.stage2_steps,
            1,
            1_000_000_000_000,
        )?;
        float_range_open_low(
            "experiment.stage2_learning_rate",
            e.stage2_learning_rate,
            0.0,
            1.0,
        )?;
        int_range(
            "experiment.checkpoint_every",
            e.checkpoint_every,
            1,
            1_000_000_000_000,
        )?;
        int_range(
            "experiment.eval_episodes",
            e.eval_episodes as u64,
            1,
            1_000_000,
        )?;
        int_range(
            "experiment.coach_eval_episodes",
            e.coach_eval_episodes as u64,
            2,
            1_000_000,
        )?;
        int_range("eval.episodes", self.eval.episodes as u64, 1, 1_000_000)?;
        int_range(
            "eval.seed_start",
            self.eval.seed_start,
            0,
            crate::env::MAX_EVAL_SEED,
        )?;
        int_range("eval.n_envs", self.eval.n_envs as u64, 1, 4096)?;
        one_of(
            "physics.worlds",
            &self.physics.worlds,
            &["separate", "shared"],
        )?;
        int_range("physics.threads", self.physics.threads as u64, 1, 64)?;
        Ok(())
    }
}

/// The text of a preset, or of a file if `source` is not a preset name.
pub fn preset_or_file(source: &str) -> Result<String> {
    if let Some((_, text)) = PRESETS.iter().find(|(name, _)| *name == source) {
        return Ok((*text).to_string());
    }
    let path = Path::new(source);
    if path.is_file() {
        return std::fs::read_to_string(path).map_err(|e| Error::io(path, e));
    }
    Err(Error::UnknownPreset {
        name: source.to_string(),
        presets: PRESETS
            .iter()
            .map(|(n, _)| *n)
            .collect::<Vec<_>>()
            .join(", "),
    })
}

/// Overlays `layer` onto `base`, rejecting any key that `base` (the defaults) does not have.
fn merge_checked(base: &mut toml::Value, layer: toml::Value, prefix: &str) -> Result<()> {
    match (base, layer) {
        (toml::Value::Table(base), toml::Value::Table(layer)) => {
            for (key, value) in layer {
                let path = join(prefix, &key);
                match base.get_mut(&key) {
                    Some(slot) if slot.is_table() => merge_checked(slot, value, &path)?,
                    Some(slot) => *slot = value,
                    None => return Err(unknown_key(&path, base)),
                }
            }
            Ok(())
        }
        (base, layer) => {
            *base = layer;
            Ok(())
        }
    }
}

/// Applies one `key=value` override. The value is parsed as a TOML value, and taken as a plain
/// string if it does not parse (so `env.name=cartpole` needs no quotes).
fn apply_override(tree: &mut toml::Value, item: &str) -> Result<()> {
    let (key, raw) = item.split_once('=').ok_or_else(|| {
        Error::InvalidConfig(format!("override `{item}` must have the form key=value"))
    })?;
    let key = key.trim();
    let raw = raw.trim();
    let value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()));
    let mut slot = &mut *tree;
    let mut walked = String::new();
    for part in key.split('.') {
        let table = match slot {
            toml::Value::Table(table) => table,
            _ => {
                return Err(Error::UnknownKey {
                    key: key.to_string(),
                    hint: format!(" (`{walked}` is a value, not a table)"),
                });
            }
        };
        walked = join(&walked, part);
        if !table.contains_key(part) {
            let hint_table = toml::Value::Table(table.clone());
            return Err(unknown_key(&walked, hint_table.as_table().expect("table")));
        }
        slot = table.get_mut(part).expect("checked above");
    }
    if slot.is_table() {
        return Err(Error::InvalidConfig(format!(
            "`{key}` is a table; set one of its keys instead"
        )));
    }
    *slot = value;
    Ok(())
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

fn unknown_key(path: &str, level: &toml::Table) -> Error {
    let known: Vec<&str> = level.keys().map(String::as_str).collect();
    Error::UnknownKey {
        key: path.to_string(),
        hint: format!("; known keys here: {}", known.join(", ")),
    }
}

fn out_of_range(key: &str, value: &str, allowed: &str) -> Error {
    Error::OutOfRange {
        key: key.to_string(),
        value: value.to_string(),
        allowed: allowed.to_string(),
    }
}

fn int_range(key: &str, value: u64, lo: u64, hi: u64) -> Result<()> {
    if value < lo || value > hi {
        return Err(out_of_range(
            key,
            &value.to_string(),
            &format!("allowed {lo}..={hi}"),
        ));
    }
    Ok(())
}

fn float_range(key: &str, value: f64, lo: f64, hi: f64) -> Result<()> {
    if !value.is_finite() || value < lo || value > hi {
        return Err(out_of_range(
            key,
            &value.to_string(),
            &format!("allowed [{lo}, {hi}]"),
        ));
    }
    Ok(())
}

fn float_range_open_low(key: &str, value: f64, lo: f64, hi: f64) -> Result<()> {
    if !value.is_finite() || value <= lo || value > hi {
        return Err(out_of_range(
            key,
            &value.to_string(),
            &format!("allowed ({lo}, {hi}]"),
        ));
    }
    Ok(())
}

fn one_of(key: &str, value: &str, allowed: &[&str]) -> Result<()> {
    if !allowed.contains(&value) {
        return Err(out_of_range(
            key,
            &format!("\"{value}\""),
            &format!("one of {}", allowed.join(", ")),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_resolves_and_validates() {
        for (name, _) in PRESETS {
            Config::resolve(name, &[]).unwrap_or_else(|e| panic!("preset {name}: {e}"));
        }
    }

    #[test]
    fn overrides_reach_top_level_and_nested_keys() {
        let config = Config::resolve(
            "smoke",
            &[
                "seed=7".into(),
                "ppo.gamma=0.9".into(),
                "policy.hidden=[32, 16]".into(),
                "env.name=cartpole".into(),
            ],
        )
        .unwrap();
        assert_eq!(config.seed, 7);
        assert_eq!(config.ppo.gamma, 0.9);
        assert_eq!(config.policy.hidden, vec![32, 16]);
    }

    #[test]
    fn unknown_keys_are_named_with_their_path() {
        let err = Config::resolve("smoke", &["ppo.learning_rte=0.1".into()]).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("ppo.learning_rte"), "{text}");
        assert!(
            text.contains("learning_rate"),
            "hint lists known keys: {text}"
        );

        let err = Config::from_layers("[ppo]\nfoo = 1\n", &[]).unwrap_err();
        assert!(err.to_string().contains("ppo.foo"), "{err}");
        let err = Config::from_layers("bogus = 1\n", &[]).unwrap_err();
        assert!(err.to_string().contains("`bogus`"), "{err}");
    }

    #[test]
    fn out_of_range_values_name_key_and_range() {
        let err = Config::resolve("smoke", &["ppo.gamma=1.5".into()]).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("ppo.gamma") && text.contains("[0, 1]"),
            "{text}"
        );
        let err = Config::resolve("smoke", &["n_envs=0".into()]).unwrap_err();
        assert!(err.to_string().contains("n_envs") && err.to_string().contains("1..=4096"));
        let err = Config::resolve("smoke", &["policy.activation=gelu".into()]).unwrap_err();
        assert!(err.to_string().contains("tanh, relu"), "{err}");
    }

    #[test]
    fn type_errors_are_reported() {
        let err = Config::resolve("smoke", &["ppo.gamma=fast".into()]).unwrap_err();
        assert!(err.to_string().contains("gamma"), "{err}");
    }

    #[test]
    fn resolved_config_round_trips() {
        let config = Config::resolve("cartpole", &["seed=3".into()]).unwrap();
        let again = Config::from_layers(&config.to_toml(), &[]).unwrap();
        assert_eq!(config, again);
    }
}
