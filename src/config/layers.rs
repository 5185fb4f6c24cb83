//! Resolving a config from its layers: [`Config::default`], then a preset or a file, then
//! `--set key=value` overrides with dotted paths. Unknown keys are rejected with their full path
//! and the keys that exist at that level.

use std::path::Path;

use crate::config::schema::Config;
use crate::error::{Error, Result};

/// Presets compiled into the binary, by name. The files live in `assets/experiments/`.
pub const PRESETS: &[(&str, &str)] = &[
    (
        "cartpole",
        include_str!("../../assets/experiments/cartpole.toml"),
    ),
    ("smoke", include_str!("../../assets/experiments/smoke.toml")),
    (
        "hopper",
        include_str!("../../assets/experiments/hopper.toml"),
    ),
    (
        "walker2d",
        include_str!("../../assets/experiments/walker2d.toml"),
    ),
    (
        "halfcheetah",
        include_str!("../../assets/experiments/halfcheetah.toml"),
    ),
    (
        "experiment",
        include_str!("../../assets/experiments/experiment.toml"),
    ),
    (
        "hopper-terrain",
        include_str!("../../assets/experiments/hopper-terrain.toml"),
    ),
    (
        "hopper-ledge",
        include_str!("../../assets/experiments/hopper-ledge.toml"),
    ),
    (
        "hopper-push",
        include_str!("../../assets/experiments/hopper-push.toml"),
    ),
    (
        "hopper-init",
        include_str!("../../assets/experiments/hopper-init.toml"),
    ),
    (
        "walker2d-zoo",
        include_str!("../../assets/experiments/walker2d-zoo.toml"),
    ),
    (
        "walker2d-terrain",
        include_str!("../../assets/experiments/walker2d-terrain.toml"),
    ),
    (
        "hopper-terrain-quick",
        include_str!("../../assets/experiments/hopper-terrain-quick.toml"),
    ),
    (
        "hopper-paper",
        include_str!("../../assets/experiments/hopper-paper.toml"),
    ),
    (
        "walker2d-paper",
        include_str!("../../assets/experiments/walker2d-paper.toml"),
    ),
    (
        "halfcheetah-paper",
        include_str!("../../assets/experiments/halfcheetah-paper.toml"),
    ),
];

/// The training preset of `coachnet train` without `--config`.
pub const DEFAULT_PRESET: &str = "cartpole";

/// The experiment that `coachnet` runs when it is given no arguments.
pub const DEFAULT_EXPERIMENT: &str = "hopper-terrain-quick";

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
        // Deserialising the merged tree directly (not a re-printed document) lets an error name
        // the key it is about, with its dotted path.
        let config: Config = serde_path_to_error::deserialize(tree).map_err(|e| {
            let key = e.path().to_string();
            Error::InvalidConfig(format!("`{key}`: {}", e.into_inner()))
        })?;
        config.validate()?;
        Ok(config)
    }

    /// Reads a resolved config file (as written into a run directory).
    pub fn load(path: &Path) -> Result<Config> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Config::from_layers(&text, &[]).map_err(|e| Error::Serde {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })
    }

    /// The config as TOML, every key written out.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a Config always serialises to TOML")
    }
}

/// The text of a preset, or of a file if `source` is not a preset name.
pub fn preset_or_file(source: &str) -> Result<String> {
    if let Some((_, text)) = PRESETS.iter().find(|(name, _)| *name == source) {
        return Ok((*text).to_string());
    }
    let path = Path::new(source);
    if path.is_dir() {
        return Err(Error::InvalidConfig(format!(
            "`{source}` is a directory; --config takes a preset name or a TOML file (a run's \
             resolved config is its config.toml)"
        )));
    }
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
/// The section whose keys the environment checks, not the config: any key may stand under it.
const FREE_SECTION: &str = "scenario";

fn merge_checked(base: &mut toml::Value, layer: toml::Value, prefix: &str) -> Result<()> {
    match (base, layer) {
        (toml::Value::Table(base), toml::Value::Table(layer)) => {
            for (key, value) in layer {
                let path = join(prefix, &key);
                if path == FREE_SECTION || path.starts_with(&format!("{FREE_SECTION}.")) {
                    merge_free(base, key, value);
                    continue;
                }
                match base.get_mut(&key) {
                    Some(slot) if slot.is_table() => merge_checked(slot, value, &path)?,
                    Some(slot) => *slot = value,
                    None if OPTIONAL_KEYS.contains(&path.as_str()) => {
                        base.insert(key, value);
                    }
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

/// Merges `value` into `base[key]`, tables key by key, with no key checked: the environment
/// checks what its section holds.
fn merge_free(base: &mut toml::Table, key: String, value: toml::Value) {
    match (base.get_mut(&key), value) {
        (Some(toml::Value::Table(slot)), toml::Value::Table(layer)) => {
            for (k, v) in layer {
                merge_free(slot, k, v);
            }
        }
        (_, value) => {
            base.insert(key, value);
        }
    }
}

/// Sets `scenario.<path>` to `value`, making the tables on the way: the environment checks the
/// keys when it parses its section.
fn set_free(tree: &mut toml::Value, path: &str, value: toml::Value, key: &str) -> Result<()> {
    let not_a_table = |walked: &str| Error::UnknownKey {
        key: key.to_string(),
        hint: format!(" (`{walked}` is a value, not a table)"),
    };
    let mut table = tree
        .as_table_mut()
        .and_then(|t| {
            t.entry(FREE_SECTION)
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
        })
        .ok_or_else(|| not_a_table(FREE_SECTION))?;
    let parts: Vec<&str> = path.split('.').collect();
    let mut walked = FREE_SECTION.to_string();
    for part in &parts[..parts.len() - 1] {
        walked = join(&walked, part);
        table = table
            .entry(*part)
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| not_a_table(&walked))?;
    }
    table.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

/// Keys a config may leave out (and a written config leaves out when unset), which an override
/// may still set.
const OPTIONAL_KEYS: &[&str] = &[
    "env.robot",
    "env.max_episode_steps",
    "env.contact_flags",
    "env.friction_combine",
    "env.mjcf_soft_constraints",
    "env.mjcf_reading",
    "env.link_damping",
    "physics.solver_iterations",
    "physics.ground_contact_frequency",
];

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
    if let Some(path) = key.strip_prefix(&format!("{FREE_SECTION}.")) {
        return set_free(tree, path, value, key);
    }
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
        if !table.contains_key(part) && OPTIONAL_KEYS.contains(&walked.as_str()) {
            table.insert(part.to_string(), toml::Value::String(String::new()));
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// `env.robot` and `env.max_episode_steps`, which a written config leaves out unless they
    /// are set, load from a file layer (a run's `config.toml`) and from an override, and are
    /// written back.
    #[test]
    fn an_optional_key_loads_from_a_file_and_from_an_override() {
        let mut config = Config::resolve("hopper", &[]).unwrap();
        assert!(!config.to_toml().contains("robot"));
        config.env.robot = Some("mine.xml".into());
        let written = config.to_toml();
        let read = Config::from_layers(&written, &[]).unwrap();
        assert_eq!(read.env.robot, Some("mine.xml".into()));
        assert_eq!(read.to_toml(), written);
        let overridden =
            Config::from_layers(&written, &["env.robot=\"other.xml\"".into()]).unwrap();
        assert_eq!(overridden.env.robot, Some("other.xml".into()));
        let limited = Config::from_layers(&written, &["env.max_episode_steps=300".into()]).unwrap();
        assert_eq!(limited.env.max_episode_steps, Some(300));
        assert_eq!(
            Config::from_layers(&limited.to_toml(), &[]).unwrap(),
            limited
        );
        let physics = Config::from_layers(
            &written,
            &[
                "physics.solver_iterations=9".into(),
                "physics.ground_contact_frequency=15.0".into(),
            ],
        )
        .unwrap();
        assert_eq!(physics.physics.solver_iterations, Some(9));
        assert_eq!(physics.physics.ground_contact_frequency, Some(15.0));
        assert_eq!(
            Config::from_layers(&physics.to_toml(), &[]).unwrap(),
            physics
        );
        let refused = Config::from_layers(&written.replace("robot =", "robots ="), &[]);
        assert!(refused.unwrap_err().to_string().contains("env.robots"));
    }

    /// A checkpoint stores CoachNet's settings as JSON (`coach.json`); one written before
    /// `coach.age_bins` or `coach.ensemble` existed still loads, with the batch-wide failure
    /// share and the single network per predictor it was trained with.
    #[test]
    fn a_stored_coach_config_without_later_keys_reads_their_old_behaviour() {
        let mut config = Config::default().coach;
        config.age_bins = 5;
        config.ensemble = 3;
        let mut stored = serde_json::to_value(&config).unwrap();
        for key in ["age_bins", "ensemble"] {
            stored.as_object_mut().unwrap().remove(key).unwrap();
        }
        let read: crate::config::CoachConfig = serde_json::from_value(stored).unwrap();
        assert_eq!((read.age_bins, read.ensemble), (1, 1));
        config.age_bins = 1;
        config.ensemble = 1;
        assert_eq!(read, config);
    }

    /// An experiment's `config.toml` written before `experiment.final_window` existed still
    /// loads, with the default window, so its report can be written again.
    #[test]
    fn an_experiment_config_without_the_final_window_loads() {
        let mut config = Config::resolve("smoke", &[]).unwrap();
        config.experiment.final_window = 5;
        let text: String = config
            .to_toml()
            .lines()
            .filter(|l| !l.starts_with("final_window"))
            .map(|l| format!("{l}\n"))
            .collect();
        assert_ne!(text, config.to_toml());
        let read = Config::from_layers(&text, &[]).unwrap();
        assert_eq!(read.experiment.final_window, 3);
        config.experiment.final_window = 3;
        assert_eq!(read, config);
    }

    #[test]
    fn every_preset_resolves_and_validates() {
        for (name, _) in PRESETS {
            Config::resolve(name, &[]).unwrap_or_else(|e| panic!("preset {name}: {e}"));
        }
    }

    #[test]
    fn the_main_jobs_stage_one_is_hopper_terrains() {
        // The README reads the main job's two agents as those of the same seeds in a
        // `hopper-terrain` experiment: only stage 2's budget, the held-out counts and the arms
        // may differ.
        let full = Config::resolve("hopper-terrain", &[]).unwrap();
        let mut quick = Config::resolve(DEFAULT_EXPERIMENT, &[]).unwrap();
        assert_ne!(quick, full, "the main job cuts stage 2");
        quick.experiment.stage2_steps = full.experiment.stage2_steps;
        quick.experiment.eval_episodes = full.experiment.eval_episodes;
        quick.experiment.coach_eval_episodes = full.experiment.coach_eval_episodes;
        quick.experiment.arms = full.experiment.arms.clone();
        quick.eval.episodes = full.eval.episodes;
        assert_eq!(quick, full);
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
        let err = Config::resolve("smoke", &["physics.solver_iterations=0".into()]).unwrap_err();
        assert!(
            err.to_string().contains("physics.solver_iterations"),
            "{err}"
        );
        let err =
            Config::resolve("smoke", &["physics.ground_contact_frequency=0".into()]).unwrap_err();
        assert!(
            err.to_string().contains("physics.ground_contact_frequency"),
            "{err}"
        );
        let err = Config::resolve("smoke", &["env.max_episode_steps=0".into()]).unwrap_err();
        assert!(err.to_string().contains("env.max_episode_steps"), "{err}");
        let err = Config::resolve("smoke", &["experiment.final_window=0".into()]).unwrap_err();
        assert!(err.to_string().contains("experiment.final_window"), "{err}");
        let err = Config::resolve("smoke", &["policy.activation=gelu".into()]).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("policy.activation") && text.contains("`tanh` or `relu`"),
            "{text}"
        );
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
