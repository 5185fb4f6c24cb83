//! The config's schema: every section and key, with its meaning and units, and the defaults.
//!
//! It is one file of about 650 lines on purpose: like CleanRL's single `Args`, every key a run
//! can set is read in one place, each with its doc line, and a section split off into a file of
//! its own would be read without the others it interacts with.

use serde::{Deserialize, Serialize};

use crate::config::scenario::ScenarioSection;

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
    /// Prioritized Level Replay (used when `sampler.rule = "plr"`).
    pub plr: PlrConfig,
    /// Resources each job asks Slurm for (`coachnet slurm`).
    pub slurm: SlurmConfig,
    /// The failure predictor.
    pub coach: CoachConfig,
    /// The experiment: stage 1, then every stage-2 arm.
    pub experiment: ExperimentConfig,
    /// Rerun logging (when a `--rerun` sink is given).
    pub telemetry: TelemetryConfig,
    /// The environment's scenario families, which the environment parses and validates (empty:
    /// its own reset; the locomotion robots': Roboschool's).
    #[serde(default)]
    pub scenario: ScenarioSection,
}

/// CoachNet: data, architectures and training.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CoachConfig {
    /// Predictor that adversarial sampling uses: `wsp` or `mlp` (both are trained in stage 1).
    pub model: CoachKind,
    /// Horizon `H`: an episode fails if it terminates within its first `H` steps.
    pub horizon: usize,
    /// WSP predicts the state every `predict_stride` steps from the prefix up to `H` (1: every
    /// step, as in the paper).
    pub predict_stride: usize,
    /// Largest number of episodes kept.
    pub capacity: usize,
    /// Stage 1 collects data once the mean training return (last 100 episodes) reaches this.
    pub collect_after_return: f64,
    /// Episodes to collect in stage 1 before training CoachNet; stage 1 stops once they are
    /// stored. 0: no count, stage 1 runs its whole `experiment.stage1_max_steps` (as in the
    /// paper, which trains for a fixed number of steps), keeping the newest `capacity` episodes.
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
    /// The failure share is held within each of this many runs of the store in order of the
    /// agent's age (1: over the whole batch, as the paper states it). An early agent fails far
    /// more often than a late one, so over the whole store phi alone separates many failures;
    /// held within runs of similar age, the classes must be told apart by the prefix.
    /// Checkpoints written before the key existed read it as 1.
    #[serde(default = "one_age_bin")]
    pub age_bins: usize,
    /// Networks per predictor, each initialised from its own draws and trained on its own
    /// minibatches; p(fail) is their mean. One network's ranking of the scenarios of one agent
    /// version carries the accidents of its initialisation and batches, which a mean over
    /// independent members averages out. Training and scoring cost grow in proportion.
    /// Checkpoints written before the key existed read it as 1.
    #[serde(default = "one_member")]
    pub ensemble: usize,
    /// Which rollout labels a stored episode failed or not. `sampled`: the training episode
    /// itself, under the sampled actions it was collected with (the paper's label). `mean`: the
    /// same scenario run again for `H` steps by the policy's mean action, as the held-out test
    /// acts, so that CoachNet predicts the failure that the test counts; its steps are simulated
    /// apart and never reach the learner. The stored states are the training episode's either
    /// way, since those are the prefixes CoachNet scores. Checkpoints written before the key
    /// existed read it as `sampled`.
    #[serde(default)]
    pub label_action: LabelAction,
}

/// Which actions the rollout that labels a CoachNet record takes (`coach.label_action`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LabelAction {
    /// The training episode's own sampled actions.
    #[default]
    Sampled,
    /// The policy's mean action, on a rerun of the episode's scenario.
    Mean,
}

impl LabelAction {
    /// The config and report name.
    pub fn name(self) -> &'static str {
        match self {
            LabelAction::Sampled => "sampled",
            LabelAction::Mean => "mean",
        }
    }
}

/// `coach.age_bins` where a stored config predates it: the failure share over the whole batch.
fn one_age_bin() -> usize {
    1
}

/// `coach.ensemble` where a stored config predates it: one network per predictor.
fn one_member() -> usize {
    1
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
    /// when `ppo.anneal_lr` is set. Stage 2 continues an agent whose stage-1 rate has annealed
    /// to about 0, so it gets a rate of its own.
    pub stage2_learning_rate: f64,
    /// Checkpoint (and evaluate) every this many stage-2 steps.
    pub checkpoint_every: u64,
    /// Held-out evaluation episodes per checkpoint.
    pub eval_episodes: usize,
    /// Held-out seeds for CoachNet's predictor-quality table.
    pub coach_eval_episodes: usize,
    /// Checkpoints at the end of stage 2 over which the report also compares the arms, each
    /// held-out scenario's outcome averaged over them (the last checkpoint's comparison stays
    /// the headline): a steadier read where held-out failures swing between checkpoints.
    pub final_window: usize,
    /// The stage-2 arms, each run per training seed from the same stage-1 checkpoint. `vmc` is
    /// the baseline every other arm is compared with, so it must be listed; `random` and
    /// `learnability` follow ADV's acceptance rate, so they need `adv`.
    pub arms: Vec<Arm>,
}

/// What each job of an experiment asks Slurm for.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SlurmConfig {
    /// `--cpus-per-task`; the job's `physics.threads` follows it.
    pub cpus_per_task: usize,
    /// `--mem`, e.g. `4G`.
    pub mem: String,
    /// `--time`, e.g. `24:00:00`.
    pub time: String,
    /// `--partition`; empty for the cluster's default.
    pub partition: String,
}

/// Prioritized Level Replay (Jiang et al. 2021) over scenario seeds, as in the level sampler of
/// `facebookresearch/dcd` for an unbounded seed space (`sample_full_distribution`): new seeds are
/// staged until their first episode is scored, then enter a buffer of the best-scored seeds.
/// A seed's score is its episodes' mean positive value loss, `mean(max(A_t, 0))` over its
/// transitions' GAE advantages (dcd's `positive_value_loss`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlrConfig {
    /// Probability of replaying a buffered seed instead of drawing a new one (dcd's
    /// `level_replay_prob`), once the buffer is `rho` full; the proportionate schedule caps it
    /// at the buffer's fill.
    pub replay_prob: f64,
    /// Fill of the buffer (0..1) before any replay (dcd's `level_replay_rho`).
    pub rho: f64,
    /// Seeds kept (dcd's `level_replay_seed_buffer_size`).
    pub buffer_size: usize,
    /// Temperature of the rank prioritisation: weight `(1 / rank)^(1 / temperature)`.
    pub temperature: f64,
    /// Weight of staleness (episodes since a seed was last drawn) in the replay distribution.
    pub staleness_coef: f64,
}

/// How the physics of the instances is laid out and stepped.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PhysicsConfig {
    /// `separate` (one rapier world per instance, stepped in parallel) or `shared` (one world,
    /// robots isolated by collision groups).
    pub worlds: WorldLayout,
    /// Threads stepping separate worlds.
    pub threads: usize,
    /// Rapier solver iterations per substep, in place of the environment's own
    /// ([`EnvSpec::solver_iterations`](crate::env::EnvSpec::solver_iterations)). Absent: the
    /// environment's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solver_iterations: Option<usize>,
    /// The natural frequency, Hz, of the spring that resolves contacts against fixed bodies
    /// (the ground, scenery), in place of rapier's default: lower is a softer ground, which
    /// sinks further under a load before it pushes back. Absent: rapier's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_contact_frequency: Option<f32>,
}

/// Which environment to build.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EnvConfig {
    /// Registered environment name, e.g. `cartpole`.
    pub name: String,
    /// A robot file of the user's for a locomotion environment (`hopper`, `walker2d`,
    /// `halfcheetah`): MJCF (`.xml`) or the crate's own TOML description (`.toml`), in place
    /// of the built-in robot. The environment's rules (power factor, termination, contact
    /// flags) stay its own. Absent: the built-in robot.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot: Option<std::path::PathBuf>,
    /// The episode's step limit, in control steps, in place of the environment's own
    /// ([`EnvSpec::max_episode_steps`](crate::env::EnvSpec::max_episode_steps)): Gymnasium's
    /// `gym.make(..., max_episode_steps=n)`. An episode that reaches it is truncated, not
    /// failed, so it also sets the horizon of the held-out failure rate. Absent: the
    /// environment's own limit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_episode_steps: Option<u32>,
    /// When the observation's contact flags are measured, for an environment that observes
    /// contacts (the locomotion tasks' feet). Absent: [`ContactFlags::CurrentStep`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_flags: Option<ContactFlags>,
    /// How a body's friction coefficient and the ground's combine into the contact's, for the
    /// locomotion tasks. Absent: [`FrictionCombine::Max`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction_combine: Option<FrictionCombine>,
    /// What an MJCF robot file's soft-constraint parameters do, for the locomotion tasks.
    /// Absent: [`MjcfSoftConstraints::Refuse`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mjcf_soft_constraints: Option<MjcfSoftConstraints>,
    /// Whose reading of an MJCF robot file the locomotion tasks take. Absent:
    /// [`MjcfReading::Mujoco`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mjcf_reading: Option<MjcfReading>,
    /// Bullet's velocity damping of multibody links, per second, for the locomotion tasks:
    /// each control step every body of the robot takes a force `-m v (k + k |v|)` at its centre
    /// of mass and a torque `-I w (k + k |w|)`, as Bullet's articulated bodies do at their
    /// default `k` = 0.04, which PyBullet's environments keep. At most 10. Absent: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link_damping: Option<f32>,
}

impl EnvConfig {
    /// How an MJCF robot file is read under this config.
    pub fn mjcf_options(&self) -> MjcfOptions {
        MjcfOptions {
            reading: self.mjcf_reading.unwrap_or_default(),
            soft_constraints: self.mjcf_soft_constraints.unwrap_or_default(),
        }
    }
}

/// How an MJCF robot file is read: whose reading, and what its soft-constraint parameters do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MjcfOptions {
    /// Whose reading.
    pub reading: MjcfReading,
    /// What the soft-constraint parameters do under MuJoCo's reading (PyBullet's ignores them).
    pub soft_constraints: MjcfSoftConstraints,
}

/// Whose reading of an MJCF file a robot is built from. The same file makes different robots
/// in MuJoCo and in PyBullet, and policies trained in one simulator meet the other's robot:
/// PyBullet's reading lets a file be run as the PyBullet environments ran it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MjcfReading {
    /// MuJoCo's: masses and inertias from the geoms at their densities, `settotalmass`, joint
    /// damping, armature and stiffness, the actuators' gears, and the file's gravity and
    /// timestep.
    #[default]
    Mujoco,
    /// PyBullet 3's `loadMJCF`, with the motors of `pybullet_envs`: every geom at 1000 kg/m³
    /// (a `density` is not read), an `<inertial>`'s `mass` and `pos` read whatever
    /// `inertiafromgeom` says (its inertia is not), `settotalmass` not applied; each link's
    /// inertia the solid box of its shapes' bounding box, as Bullet's compound shapes
    /// compute it; each link's centre of mass where Bullet's importer puts its inertial frame;
    /// no joint damping, armature, stiffness or soft-constraint parameters; each joint driven
    /// at the environment's own robot's gear (`pybullet_envs`' `power_coef`, not the file's
    /// gear); the environment's gravity and timestep. The rules are in
    /// `envs::locomotion::mjcf::pybullet`.
    Pybullet,
}

/// What an MJCF file's soft-constraint parameters (a geom's `solref`, `solimp` and `solmix`, a
/// joint's `solreflimit`, `solimplimit`, `solreffriction` and `solimpfriction`) do. They set
/// how MuJoCo's solver softens each contact and limit; rapier's contacts and limits have no
/// per-geom or per-joint counterpart, so a file that sets them runs differently here whatever
/// is done with them, and loading it is the user's explicit choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MjcfSoftConstraints {
    /// A file that sets one is refused, naming it and its line.
    #[default]
    Refuse,
    /// They are read and not applied: contacts and limits take rapier's own softness, as
    /// PyBullet's `loadMJCF` gives them Bullet's.
    Ignore,
}

/// How two friction coefficients combine into a contact's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrictionCombine {
    /// The larger of the two: MuJoCo's rule, which the robot files' values come from.
    Max,
    /// Their product: Bullet's rule (so PyBullet's 0.8 on a part and 0.8 on the floor give
    /// 0.64).
    Multiply,
}

/// When an observation's contact flags are measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactFlags {
    /// After the step's physics, as the rest of the observation is.
    CurrentStep,
    /// As the step before left them (none at a reset): Roboschool's and PyBullet's order, which
    /// build the observation before they update the feet's contacts.
    PreviousStep,
}

/// Gaussian MLP actor-critic. Actor and critic are separate networks of the same shape.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PolicyConfig {
    /// Hidden layer widths, e.g. `[64, 64]`.
    pub hidden: Vec<usize>,
    /// Hidden activation: `tanh` or `relu`.
    pub activation: Activation,
    /// Initial log standard deviation of the action distribution (state-independent), or with
    /// `gsde` of every entry of the exploration matrix.
    pub init_log_std: f32,
    /// Generalized state-dependent exploration (Raffin et al. 2021; Stable-Baselines3's
    /// `use_sde`): the action noise is `latent(s) @ E`, a linear function of the actor's last
    /// hidden layer through a random matrix `E[i, j] ~ N(0, exp(log_std[i, j])^2)` that is held
    /// for `gsde_resample_every` steps, so exploration is smooth in time and state.
    pub gsde: bool,
    /// Control steps an instance keeps its exploration matrix before drawing a new one (SB3's
    /// `sde_sample_freq`); 0 draws only at the start of each rollout. Every PPO update starts a
    /// new rollout, whose matrices are drawn from the updated deviations.
    pub gsde_resample_every: usize,
    /// Orthogonal initialisation (CleanRL's, and Stable-Baselines3's `ortho_init`); otherwise
    /// PyTorch's default uniform ranges, as rl-baselines3-zoo's PyBullet presets use.
    pub orthogonal_init: bool,
    /// Appends the time left in the episode, `1 - t / max_episode_steps` (t: control steps
    /// taken), to the policy's input: sb3_contrib's `TimeFeatureWrapper`, which
    /// rl-baselines3-zoo's PyBullet presets use. It tells actor and critic how far the step
    /// limit is, so the value of a state near the limit is not mistaken for one far from it. The
    /// feature is normalised with the observation; the environment's observation, and what
    /// CoachNet reads, are unchanged.
    pub time_feature: bool,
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
    /// Anneal the clipping coefficient linearly to zero over `total_steps`, as
    /// Stable-Baselines3's linear `clip_range` schedule (rl-baselines3-zoo's `lin_0.4`). A clipped
    /// value loss uses the same coefficient.
    pub anneal_clip: bool,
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
    /// Threads for the PPO update (1 or 2): with 2, the actor's and the critic's losses and
    /// gradients (which share no parameter) are computed side by side; with 1, one after the
    /// other. Both give the same update bit for bit.
    pub learner_threads: usize,
}

/// How episodes are accepted after their prefix.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SamplerConfig {
    /// `vmc` (vanilla Monte Carlo: accept every episode) or `coachnet` (adversarial sampling).
    pub rule: SamplerRule,
    /// Prefix length `l`: the verdict is given after this many steps of an episode.
    pub prefix_len: usize,
    /// Exponent on the predicted failure probability: `p = min(f^alpha + mu, 1)`.
    pub alpha: f32,
    /// Initial `mu`.
    pub mu0: f32,
    /// `constant` or `linear` (from `mu0` to 1 over `mu_ramp_steps`).
    pub mu_schedule: MuScheduleKind,
    /// Steps of the linear ramp; 0 means `mu_ramp_share` of the run.
    pub mu_ramp_steps: u64,
    /// The linear ramp's length as a share of the run's `total_steps` (stage 2's budget in an
    /// experiment), 0..1, where `mu_ramp_steps` is 0: a shorter ramp keeps the selection
    /// strong (`mu` low) over less of the run and keeps everything after it.
    #[serde(default = "default_mu_ramp_share")]
    pub mu_ramp_share: f64,
    /// The share of episodes the `stratum` rule draws from the hard stratum of scenarios
    /// (0..1), for an environment whose scenarios have strata.
    #[serde(default = "default_hard_share")]
    pub hard_share: f64,
}

fn default_hard_share() -> f64 {
    0.5
}

fn default_mu_ramp_share() -> f64 {
    1.0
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
                robot: None,
                max_episode_steps: None,
                contact_flags: None,
                friction_combine: None,
                mjcf_soft_constraints: None,
                mjcf_reading: None,
                link_damping: None,
                name: "cartpole".into(),
            },
            policy: PolicyConfig {
                hidden: vec![64, 64],
                activation: Activation::Tanh,
                init_log_std: 0.0,
                gsde: false,
                gsde_resample_every: 0,
                orthogonal_init: true,
                time_feature: false,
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
                anneal_clip: false,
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
                rule: SamplerRule::Vmc,
                prefix_len: 5,
                alpha: 1.0,
                mu0: 0.1,
                mu_schedule: MuScheduleKind::Linear,
                mu_ramp_steps: 0,
                mu_ramp_share: 1.0,
                hard_share: default_hard_share(),
            },
            eval: EvalConfig {
                episodes: 50,
                seed_start: 1_000_000,
                n_envs: 10,
            },
            checkpoint: CheckpointConfig { every_steps: 0 },
            physics: PhysicsConfig {
                worlds: WorldLayout::Separate,
                threads: 2,
                solver_iterations: None,
                ground_contact_frequency: None,
            },
            coach: CoachConfig {
                model: CoachKind::Wsp,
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
                age_bins: 1,
                ensemble: 1,
                label_action: LabelAction::Sampled,
            },
            experiment: ExperimentConfig {
                stage1_max_steps: 1_000_000,
                stage2_steps: 500_000,
                stage2_learning_rate: 3e-4,
                checkpoint_every: 50_000,
                eval_episodes: 50,
                coach_eval_episodes: 100,
                final_window: 3,
                arms: Arm::DEFAULT.to_vec(),
            },
            slurm: SlurmConfig {
                cpus_per_task: 2,
                mem: "4G".into(),
                time: "24:00:00".into(),
                partition: String::new(),
            },
            plr: PlrConfig {
                replay_prob: 0.5,
                rho: 0.5,
                buffer_size: 1000,
                temperature: 0.1,
                staleness_coef: 0.1,
            },
            telemetry: TelemetryConfig::default(),
            scenario: ScenarioSection::default(),
        }
    }
}

/// Rerun telemetry throttling: which instances and steps are logged when a `--rerun` sink is
/// open.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TelemetryConfig {
    /// Bodies are logged for instances `0 .. instances`.
    pub instances: usize,
    /// ... every this many episodes of each of them (1: every episode).
    pub every_episodes: u64,
    /// ... every this many control steps.
    pub every_steps: u32,
}

impl Default for TelemetryConfig {
    fn default() -> Self {
        TelemetryConfig {
            instances: 1,
            every_episodes: 10,
            every_steps: 2,
        }
    }
}

/// Hidden-layer activation of the actor and the critic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// Hyperbolic tangent (the PPO default for continuous control).
    Tanh,
    /// Rectified linear unit.
    Relu,
}

/// Which failure predictor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CoachKind {
    /// CoachNet-WSP: an LSTM state predictor rolls the prefix out, then a classifier.
    Wsp,
    /// CoachNet-MLP: a classifier on the prefix alone.
    Mlp,
}

impl CoachKind {
    /// The config and report name.
    pub fn name(self) -> &'static str {
        match self {
            CoachKind::Wsp => "wsp",
            CoachKind::Mlp => "mlp",
        }
    }
}

/// The acceptance rule of one run's stage 2 (`sampler.rule`).
///
/// Three enums name the rule that decides which episodes reach the learner, each for a reason.
/// `SamplerRule` is the rule of one run, spelt as every config and checkpoint written so far
/// spells it (`coachnet`); [`Arm`] is an experiment's arm, spelt as every experiment directory
/// spells it (`adv`), and [`Arm::rule`] is the one place where the two meet. Folding them into
/// one would rename one of the two spellings in files that resumed runs compare bit for bit.
/// `sampler::AcceptanceRule` is the Judge's running state built from the rule (`mu` now, the
/// acceptance curve a control follows, the recent scores learnability scales by), which is
/// maths, not config, and has no PLR case because PLR keeps every episode and draws scenarios
/// instead.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SamplerRule {
    /// Vanilla Monte Carlo: accept every episode.
    Vmc,
    /// Adversarial sampling: keep an episode with `p = min(f^alpha + mu, 1)`.
    Coachnet,
    /// The control for rejecting at all: keep an episode with a probability that follows a
    /// given acceptance curve (in an experiment, ADV's of the same seed), ignoring the prefix.
    Random,
    /// Sampling for learnability: keep an episode with a probability proportional to
    /// `f (1 - f)`, scaled so the acceptance rate follows a given curve.
    Learnability,
    /// Prioritized Level Replay over scenario seeds: every episode is kept, and the scenarios
    /// are drawn by PLR (see [`PlrConfig`]).
    Plr,
    /// The oracle: the `coachnet` rule with CoachNet's `f` replaced by the truth, whether this
    /// very episode fails within `coach.horizon` steps. The verdict waits for the outcome, so
    /// the rejected episodes are simulated whole; their steps past the prefix are not counted
    /// against the budget (a prefix rule would not have run them) and are reported apart.
    Oracle,
    /// The curriculum of someone who knows the task: every episode is kept, and its scenario is
    /// from the hard stratum with probability `hard_share` (for an environment whose scenarios
    /// have strata).
    Stratum,
}

impl SamplerRule {
    /// The config and report name.
    pub fn name(self) -> &'static str {
        match self {
            SamplerRule::Vmc => "vmc",
            SamplerRule::Coachnet => "coachnet",
            SamplerRule::Random => "random",
            SamplerRule::Learnability => "learnability",
            SamplerRule::Plr => "plr",
            SamplerRule::Oracle => "oracle",
            SamplerRule::Stratum => "stratum",
        }
    }
}

/// One stage-2 arm of an experiment. Every arm starts from the same stage-1 checkpoint of its
/// seed and has the same environment-step budget, rejected prefixes included.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Arm {
    /// Vanilla Monte Carlo: every episode is accepted. The baseline of every comparison.
    Vmc,
    /// Adversarial sampling with CoachNet, `p = min(f^alpha + mu, 1)`.
    Adv,
    /// Rejection at random, at ADV's acceptance rate at the same step (read from the ADV run of
    /// the same seed): separates CoachNet's ranking from rejecting at all.
    Random,
    /// Prioritized Level Replay over scenario seeds.
    Plr,
    /// Sampling for learnability: acceptance peaks where CoachNet's `f` is near 0.5, at ADV's
    /// acceptance rate.
    Learnability,
    /// ADV's rule and schedule with the truth in place of CoachNet's `f`: what a perfect
    /// predictor would do, at the cost of simulating rejected episodes whole (reported apart).
    Oracle,
    /// The hard stratum of scenarios drawn at `sampler.hard_share`: a curriculum that knows
    /// which scenarios are hard.
    Stratum,
    /// A check rather than a sampler: stage 2 on the hard stratum alone. Its hard-stratum test
    /// failures against VMC's say whether the hard cases can be learned at all.
    Specialist,
}

impl Arm {
    /// The arms of an experiment that lists none: the method and its controls. The oracle, the
    /// stratum curriculum and the specialist bound what any sampler could do and are listed
    /// where wanted (the last two need scenarios with strata).
    pub const DEFAULT: [Arm; 5] = [Arm::Vmc, Arm::Adv, Arm::Random, Arm::Plr, Arm::Learnability];

    /// Every arm, in report order.
    pub const ALL: [Arm; 8] = [
        Arm::Vmc,
        Arm::Adv,
        Arm::Random,
        Arm::Plr,
        Arm::Learnability,
        Arm::Oracle,
        Arm::Stratum,
        Arm::Specialist,
    ];

    /// The config, directory and report name.
    pub fn name(self) -> &'static str {
        match self {
            Arm::Vmc => "vmc",
            Arm::Adv => "adv",
            Arm::Random => "random",
            Arm::Plr => "plr",
            Arm::Learnability => "learnability",
            Arm::Oracle => "oracle",
            Arm::Stratum => "stratum",
            Arm::Specialist => "specialist",
        }
    }

    /// The name a report's sentences give the arm: the acronyms in capitals, the controls in
    /// words ("ADV fails less than random rejection").
    pub fn title(self) -> &'static str {
        match self {
            Arm::Vmc => "VMC",
            Arm::Adv => "ADV",
            Arm::Random => "random rejection",
            Arm::Plr => "PLR",
            Arm::Learnability => "learnability",
            Arm::Oracle => "oracle",
            Arm::Stratum => "stratum curriculum",
            Arm::Specialist => "hard-stratum specialist",
        }
    }

    /// The acceptance rule the arm's stage 2 runs with.
    pub fn rule(self) -> SamplerRule {
        match self {
            Arm::Vmc => SamplerRule::Vmc,
            Arm::Adv => SamplerRule::Coachnet,
            Arm::Random => SamplerRule::Random,
            Arm::Plr => SamplerRule::Plr,
            Arm::Learnability => SamplerRule::Learnability,
            Arm::Oracle => SamplerRule::Oracle,
            Arm::Stratum | Arm::Specialist => SamplerRule::Stratum,
        }
    }

    /// The hard stratum's share of the arm's training scenarios, where the arm sets it: all of
    /// them for the specialist, `sampler.hard_share` for the stratum curriculum.
    pub fn hard_share(self, sampler_hard_share: f64) -> Option<f64> {
        match self {
            Arm::Stratum => Some(sampler_hard_share),
            Arm::Specialist => Some(1.0),
            _ => None,
        }
    }

    /// Whether the arm's acceptance rate is ADV's, so its run waits for ADV's of the same seed.
    pub fn follows_adv(self) -> bool {
        matches!(self, Arm::Random | Arm::Learnability)
    }
}

/// How `mu` moves over a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MuScheduleKind {
    /// `mu = mu0` throughout.
    Constant,
    /// From `mu0` to 1 over `mu_ramp_steps`.
    Linear,
}

impl MuScheduleKind {
    /// The config and report name.
    pub fn name(self) -> &'static str {
        match self {
            MuScheduleKind::Constant => "constant",
            MuScheduleKind::Linear => "linear",
        }
    }
}

/// How instances are spread over rapier contexts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WorldLayout {
    /// One context per instance, stepped in parallel.
    Separate,
    /// One context for all instances, isolated by collision groups.
    Shared,
}

impl WorldLayout {
    /// Parses the config spelling.
    pub fn parse(name: &str) -> Option<WorldLayout> {
        match name {
            "separate" => Some(WorldLayout::Separate),
            "shared" => Some(WorldLayout::Shared),
            _ => None,
        }
    }
}

impl Config {
    /// The PPO batch size: accepted transitions per update.
    pub fn batch_size(&self) -> usize {
        self.ppo.n_steps * self.n_envs
    }

    /// The minibatch size: the batch split into `ppo.n_minibatches` parts.
    pub fn minibatch_size(&self) -> usize {
        self.batch_size() / self.ppo.n_minibatches
    }
}
