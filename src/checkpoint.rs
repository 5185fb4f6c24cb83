//! Checkpoints: everything needed to evaluate an agent or continue training it.
//!
//! A checkpoint is a directory (`<run>/checkpoints/<env_steps>/`) holding
//! - `agent.json`: format version, environment spec, network shape, observation and reward
//!   normalisers, step counters, update count and the random generators' states;
//! - `policy.bpk`: the actor-critic parameters (burnpack);
//! - `optimizer.bpk`: the Adam state (burnpack);
//! - `config.toml`: the config of the run that wrote it.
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

use crate::agent::{AgentMode, AgentState};
use crate::config::Config;
use crate::env::EnvSpec;
use crate::error::{Error, Result};
use crate::normalize::{RewardScaler, RunningMeanStd};
use crate::pipeline::StepCounters;
use crate::policy::{ActorCritic, PolicyShape};
use crate::ppo::PpoLearner;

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
}

/// Writes a checkpoint of `agent` to `dir` (which must not exist yet).
pub fn save(
    dir: &Path,
    agent: &AgentState,
    spec: &EnvSpec,
    counters: StepCounters,
    config: &Config,
) -> Result<()> {
    let learner = agent
        .learner
        .as_ref()
        .ok_or_else(|| Error::checkpoint(dir, "only a training agent can be checkpointed"))?;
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
    if dir.exists() {
        return Err(Error::checkpoint(
            dir,
            "already exists; refusing to overwrite it",
        ));
    }
    std::fs::rename(&tmp, dir).map_err(|e| Error::io(dir, e))?;
    Ok(())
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

/// Reads and checks a checkpoint's manifest and config. Parameters are read by [`to_agent`].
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
    Ok(Checkpoint {
        dir,
        manifest,
        config,
    })
}

impl Checkpoint {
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
        let fresh = ActorCritic::new(&m.shape, config.policy.init_log_std, &mut rng, &device);
        let record = ModuleRecord::load(self.dir.join(POLICY_FILE))
            .map_err(|e| Error::checkpoint(self.dir.join(POLICY_FILE), format!("corrupt: {e}")))?;
        let model = fresh
            .try_load_record(record)
            .map_err(|e| Error::checkpoint(self.dir.join(POLICY_FILE), e.to_string()))?;
        let mut learner = PpoLearner::new(
            model,
            &config.ppo,
            device,
            spec.observation_dim,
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
