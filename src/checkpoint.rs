//! Checkpoints: everything needed to evaluate an agent or continue training it.
//!
//! A checkpoint is a directory (`<run>/checkpoints/<env_steps>/`) holding
//! - `agent.json`: format version, environment spec, network shape, observation and reward
//!   normalisers, step counters, update count and the random generators' states;
//! - `policy.bpk`: the actor-critic parameters (burnpack);
//! - `optimizer.bpk`: the Adam state (burnpack);
//! - `config.toml`: the config of the run that wrote it;
//! - with CoachNet: `coach.json` (sizes, state statistics, random generator),
//!   `coach_wsp.bpk` / `coach_mlp.bpk` (the predictors; with `coach.ensemble = K > 1` also
//!   `coach_wsp_1.bpk` to `coach_wsp_<K-1>.bpk` and likewise MLP), their optimisers, and
//!   `coach_dataset.cbor` (every stored episode).
//!
//! It is written into a temporary sibling directory and renamed into place, so a checkpoint
//! directory is either complete or absent.

use burn::module::Module;
use burn::store::ModuleRecord;
use burn::tensor::Device;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

use crate::agent::state::{AgentMode, AgentState};
use crate::coach::predictor::Coach;
use crate::config::{CoachConfig, CoachKind, Config};
use crate::env::EnvSpec;
use crate::episode::StepCounters;
use crate::error::{Error, Result};
use crate::rl::normalize::{RewardScaler, RunningMeanStd};
use crate::rl::policy::{ActorCritic, PolicyShape};
use crate::rl::ppo::learner::PpoLearner;

/// Version of the checkpoint layout.
pub const FORMAT_VERSION: u32 = 1;

const AGENT_FILE: &str = "agent.json";
const POLICY_FILE: &str = "policy.bpk";
const OPTIMIZER_FILE: &str = "optimizer.bpk";
const CONFIG_FILE: &str = "config.toml";

/// The JSON part of a checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AgentManifest {
    /// Layout version ([`FORMAT_VERSION`]).
    pub format_version: u32,
    /// The environment the agent was trained on.
    pub env: EnvSpec,
    /// Network shape.
    pub shape: PolicyShape,
    /// Observation statistics.
    pub obs_stats: RunningMeanStd,
    /// Reward scaling statistics.
    pub reward_scaler: RewardScaler,
    /// Step counters when the checkpoint was written.
    pub counters: StepCounters,
    /// PPO updates done.
    pub updates: u64,
    /// Action-noise generator.
    pub action_rng: Xoshiro256PlusPlus,
    /// Minibatch-shuffle generator.
    pub update_rng: Xoshiro256PlusPlus,
    /// The agent's age in environment steps (all stages) when the checkpoint was written.
    #[serde(default)]
    pub age: u64,
}

/// The JSON part of a checkpoint's CoachNet.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CoachManifest {
    /// CoachNet settings (architecture sizes included).
    pub config: CoachConfig,
    /// State size.
    pub state_dim: usize,
    /// Prefix length.
    pub prefix_len: usize,
    /// Statistics of the recorded states.
    pub state_stats: RunningMeanStd,
    /// Batch-sampling generator.
    pub rng: Xoshiro256PlusPlus,
    /// Minibatch steps of each predictor so far.
    pub wsp_steps: u64,
    /// Minibatch steps of each predictor so far.
    pub mlp_steps: u64,
}

const COACH_FILE: &str = "coach.json";
const COACH_DATASET_FILE: &str = "coach_dataset.cbor";

/// The model and optimiser files of `kind`'s `member` (the first member's names are those of
/// a single network, so that checkpoints without an ensemble read as one of one).
fn coach_files(kind: CoachKind, member: usize) -> (String, String) {
    let stem = match member {
        0 => format!("coach_{}", kind.name()),
        m => format!("coach_{}_{m}", kind.name()),
    };
    (format!("{stem}.bpk"), format!("{stem}_optimizer.bpk"))
}

fn save_coach(dir: &Path, coach: &Coach, with_dataset: bool) -> Result<()> {
    let manifest = CoachManifest {
        config: coach.config.clone(),
        state_dim: coach.dims.state_dim,
        prefix_len: coach.dims.prefix_len,
        state_stats: coach.state_stats.clone(),
        rng: coach.rng.clone(),
        wsp_steps: coach.wsp.steps,
        mlp_steps: coach.mlp.steps,
    };
    let json = serde_json::to_string_pretty(&manifest).expect("coach manifest serialises");
    write_file(&dir.join(COACH_FILE), json.as_bytes())?;
    for kind in [CoachKind::Wsp, CoachKind::Mlp] {
        for (m, member) in coach.predictor(kind).members.iter().enumerate() {
            let (model_file, optimizer_file) = coach_files(kind, m);
            member
                .model
                .clone()
                .into_record()
                .save(dir.join(&model_file))
                .map_err(|e| Error::checkpoint(dir.join(&model_file), e.to_string()))?;
            member
                .optimizer
                .save(dir.join(&optimizer_file))
                .map_err(|e| Error::checkpoint(dir.join(&optimizer_file), e.to_string()))?;
        }
    }
    if with_dataset {
        let path = dir.join(COACH_DATASET_FILE);
        let file = std::fs::File::create(&path).map_err(|e| Error::io(&path, e))?;
        ciborium::into_writer(&coach.dataset, std::io::BufWriter::new(file))
            .map_err(|e| Error::checkpoint(&path, e.to_string()))?;
    }
    Ok(())
}

/// What of CoachNet a checkpoint holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoachContent {
    /// No CoachNet.
    None,
    /// The predictors, their optimisers and statistics, but not the episode store (periodic
    /// checkpoints: the store can be tens of megabytes).
    Models,
    /// Everything, the episode store included (final checkpoints).
    Everything,
}

/// Writes a checkpoint of `agent` (and CoachNet, if given) to `dir`, which must not exist yet.
/// `age` is the agent's age in environment steps over all stages.
#[allow(clippy::too_many_arguments)]
pub fn save(
    dir: &Path,
    agent: &AgentState,
    coach: Option<(&Coach, CoachContent)>,
    spec: &EnvSpec,
    counters: StepCounters,
    age: u64,
    config: &Config,
) -> Result<()> {
    let learner = agent
        .learner
        .as_ref()
        .ok_or_else(|| Error::checkpoint(dir, "only a training agent can be checkpointed"))?;
    write_into_place(dir, |tmp| {
        let manifest = AgentManifest {
            format_version: FORMAT_VERSION,
            env: spec.clone(),
            shape: agent.shape.clone(),
            obs_stats: agent.obs_stats.clone(),
            reward_scaler: agent.reward_scaler.clone(),
            counters,
            updates: agent.updates,
            action_rng: agent.action_rng.clone(),
            update_rng: agent.update_rng.clone(),
            age,
        };
        let json = serde_json::to_string_pretty(&manifest).expect("manifest serialises");
        write_file(&tmp.join(AGENT_FILE), json.as_bytes())?;
        write_file(&tmp.join(CONFIG_FILE), config.to_toml().as_bytes())?;
        learner
            .model
            .clone()
            .into_record()
            .save(tmp.join(POLICY_FILE))
            .map_err(|e| Error::checkpoint(tmp.join(POLICY_FILE), e.to_string()))?;
        learner
            .optimizer
            .save(tmp.join(OPTIMIZER_FILE))
            .map_err(|e| Error::checkpoint(tmp.join(OPTIMIZER_FILE), e.to_string()))?;
        match coach {
            Some((coach, CoachContent::Models)) => save_coach(tmp, coach, false)?,
            Some((coach, CoachContent::Everything)) => save_coach(tmp, coach, true)?,
            _ => {}
        }
        Ok(())
    })
}

/// Fills a temporary sibling of `dir` with `fill`, then renames it to `dir`, which must not
/// exist by then: a checkpoint directory is either complete or absent.
fn write_into_place(dir: &Path, fill: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let parent = dir
        .parent()
        .ok_or_else(|| Error::checkpoint(dir, "checkpoint path has no parent directory"))?;
    std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = parent.join(format!(".tmp-{name}"));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
    }
    std::fs::create_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
    fill(&tmp)?;
    if dir.exists() {
        return Err(Error::checkpoint(
            dir,
            "already exists; refusing to overwrite it",
        ));
    }
    std::fs::rename(&tmp, dir).map_err(|e| Error::io(dir, e))?;
    Ok(())
}

/// Writes a copy of the checkpoint `source` to `dir` (which must not exist yet) with `coach`,
/// episode store included, in place of its CoachNet and `config` as its config: the same agent
/// with another CoachNet. Written into a temporary sibling and renamed, as [`save`] is.
pub fn save_with_coach(
    source: &Checkpoint,
    dir: &Path,
    coach: &Coach,
    config: &Config,
) -> Result<()> {
    write_into_place(dir, |tmp| {
        for file in [AGENT_FILE, POLICY_FILE, OPTIMIZER_FILE] {
            std::fs::copy(source.dir.join(file), tmp.join(file))
                .map_err(|e| Error::io(source.dir.join(file), e))?;
        }
        write_file(&tmp.join(CONFIG_FILE), config.to_toml().as_bytes())?;
        save_coach(tmp, coach, true)
    })
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).map_err(|e| Error::io(path, e))
}

/// A loaded checkpoint, ready to become an agent.
pub struct Checkpoint {
    /// Where it was read from.
    pub dir: PathBuf,
    /// The manifest.
    pub manifest: AgentManifest,
    /// The config of the run that wrote it.
    pub config: Config,
}

/// Resolves `path` to a checkpoint directory: a checkpoint itself, or a run directory (its
/// newest checkpoint, by step count).
pub fn resolve(path: &Path) -> Result<PathBuf> {
    if path.join(AGENT_FILE).is_file() {
        return Ok(path.to_path_buf());
    }
    let checkpoints = path.join("checkpoints");
    if !checkpoints.is_dir() {
        if !path.exists() {
            return Err(Error::checkpoint(path, "does not exist"));
        }
        return Err(Error::checkpoint(
            path,
            format!("neither a checkpoint (no {AGENT_FILE}) nor a run directory (no checkpoints/)"),
        ));
    }
    let mut best: Option<(u64, PathBuf)> = None;
    for entry in std::fs::read_dir(&checkpoints).map_err(|e| Error::io(&checkpoints, e))? {
        let entry = entry.map_err(|e| Error::io(&checkpoints, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if let Ok(step) = name.parse::<u64>()
            && best.as_ref().is_none_or(|(s, _)| step > *s)
        {
            best = Some((step, entry.path()));
        }
    }
    best.map(|(_, p)| p)
        .ok_or_else(|| Error::checkpoint(&checkpoints, "holds no checkpoint"))
}

/// Reads and checks a checkpoint's manifest and config. Parameters are read by [`Checkpoint::to_agent`].
pub fn load(path: &Path) -> Result<Checkpoint> {
    let dir = resolve(path)?;
    for file in [AGENT_FILE, POLICY_FILE, OPTIMIZER_FILE, CONFIG_FILE] {
        if !dir.join(file).is_file() {
            return Err(Error::checkpoint(&dir, format!("missing {file}")));
        }
    }
    let text = std::fs::read_to_string(dir.join(AGENT_FILE))
        .map_err(|e| Error::io(dir.join(AGENT_FILE), e))?;
    let manifest: AgentManifest = serde_json::from_str(&text)
        .map_err(|e| Error::checkpoint(dir.join(AGENT_FILE), format!("corrupt: {e}")))?;
    if manifest.format_version != FORMAT_VERSION {
        return Err(Error::checkpoint(
            &dir,
            format!(
                "format version {} is not supported (expected {FORMAT_VERSION})",
                manifest.format_version
            ),
        ));
    }
    let config = Config::load(&dir.join(CONFIG_FILE))?;
    if config.env.name != manifest.env.name {
        return Err(Error::checkpoint(
            dir.join(CONFIG_FILE),
            format!(
                "names environment `{}`, but the agent in {AGENT_FILE} was trained on `{}`; \
                 restore the checkpoint's own config.toml",
                config.env.name, manifest.env.name
            ),
        ));
    }
    Ok(Checkpoint {
        dir,
        manifest,
        config,
    })
}

impl Checkpoint {
    /// Whether the checkpoint holds CoachNet.
    pub fn has_coach(&self) -> bool {
        self.dir.join(COACH_FILE).is_file()
    }

    /// Loads CoachNet (both predictors, optimisers, data). Fails if the checkpoint has none or a
    /// file is missing or corrupt.
    pub fn to_coach(&self, seed: u64) -> Result<Coach> {
        let path = self.dir.join(COACH_FILE);
        let text = std::fs::read_to_string(&path).map_err(|_| {
            Error::checkpoint(
                &self.dir,
                format!("missing {COACH_FILE} (no CoachNet in this checkpoint)"),
            )
        })?;
        let manifest: CoachManifest = serde_json::from_str(&text)
            .map_err(|e| Error::checkpoint(&path, format!("corrupt: {e}")))?;
        let mut coach = Coach::new(
            &manifest.config,
            manifest.state_dim,
            manifest.prefix_len,
            seed,
        )?;
        for kind in [CoachKind::Wsp, CoachKind::Mlp] {
            let predictor = match kind {
                CoachKind::Wsp => &mut coach.wsp,
                CoachKind::Mlp => &mut coach.mlp,
            };
            for (m, member) in predictor.members.iter_mut().enumerate() {
                let (model_file, optimizer_file) = coach_files(kind, m);
                let model_path = self.dir.join(&model_file);
                if !model_path.is_file() {
                    return Err(Error::checkpoint(
                        &self.dir,
                        format!(
                            "missing {model_file} (coach.json's coach.ensemble = {} asks for \
                             that many networks per predictor)",
                            manifest.config.ensemble
                        ),
                    ));
                }
                let record = ModuleRecord::load(&model_path)
                    .map_err(|e| Error::checkpoint(&model_path, format!("corrupt: {e}")))?;
                member.model = member
                    .model
                    .clone()
                    .try_load_record(record)
                    .map_err(|e| Error::checkpoint(&model_path, e.to_string()))?;
                member.scoring = member.model.valid();
                let optimizer_path = self.dir.join(&optimizer_file);
                member.optimizer = member
                    .optimizer
                    .clone()
                    .load(&optimizer_path)
                    .map_err(|e| Error::checkpoint(&optimizer_path, format!("corrupt: {e}")))?;
            }
        }
        coach.wsp.steps = manifest.wsp_steps;
        coach.mlp.steps = manifest.mlp_steps;
        coach.state_stats = manifest.state_stats;
        coach.rng = manifest.rng;
        // Periodic checkpoints hold no episode store: CoachNet then starts with an empty one.
        let data_path = self.dir.join(COACH_DATASET_FILE);
        if data_path.is_file() {
            let file = std::fs::File::open(&data_path).map_err(|e| Error::io(&data_path, e))?;
            coach.dataset = ciborium::from_reader(std::io::BufReader::new(file))
                .map_err(|e| Error::checkpoint(&data_path, format!("corrupt: {e}")))?;
        }
        Ok(coach)
    }

    /// Builds an agent for `spec` with `n_envs` instances. Fails if the environment or any
    /// dimension differs from the one the checkpoint was trained on, or if a parameter file is
    /// corrupt.
    pub fn to_agent(&self, spec: &EnvSpec, n_envs: usize, mode: AgentMode) -> Result<AgentState> {
        let m = &self.manifest;
        if m.env.name != spec.name {
            return Err(Error::checkpoint(
                &self.dir,
                format!("trained on `{}`, not on `{}`", m.env.name, spec.name),
            ));
        }
        for (what, expected, got) in [
            ("observation", spec.observation_dim, m.shape.observation_dim),
            ("action", spec.action_dim, m.shape.action_dim),
        ] {
            if expected != got {
                return Err(Error::Dimension {
                    what: format!("{what} (checkpoint {})", self.dir.display()),
                    expected,
                    got,
                });
            }
        }
        let mut config = self.config.clone();
        config.n_envs = n_envs;
        let device = Device::flex().autodiff();
        // Initial values are overwritten by the record; the seed does not matter.
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(0);
        let fresh = ActorCritic::new(
            &m.shape,
            config.policy.init_log_std,
            true,
            &mut rng,
            &device,
        );
        let record = ModuleRecord::load(self.dir.join(POLICY_FILE))
            .map_err(|e| Error::checkpoint(self.dir.join(POLICY_FILE), format!("corrupt: {e}")))?;
        let model = fresh
            .try_load_record(record)
            .map_err(|e| Error::checkpoint(self.dir.join(POLICY_FILE), e.to_string()))?;
        let mut learner = PpoLearner::new(
            model,
            &config.ppo,
            device,
            m.shape.input_dim(),
            spec.action_dim,
        );
        learner.optimizer = learner
            .optimizer
            .clone()
            .load(self.dir.join(OPTIMIZER_FILE))
            .map_err(|e| {
                Error::checkpoint(self.dir.join(OPTIMIZER_FILE), format!("corrupt: {e}"))
            })?;
        let mut agent = AgentState::assemble(
            &config,
            spec,
            mode,
            m.shape.clone(),
            learner,
            m.obs_stats.clone(),
            Some(m.reward_scaler.clone()),
        )?;
        agent.updates = m.updates;
        agent.action_rng = m.action_rng.clone();
        agent.update_rng = m.update_rng.clone();
        Ok(agent)
    }
}
