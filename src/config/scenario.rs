//! The `[scenario]` section: the scenario families of the run's environment, kept as a table
//! that the environment parses and validates itself (see `coachnet::env::ScenarioFamilies`).
//! The config knows no family: the locomotion robots' terrain, pushes, initial state and
//! dynamics live with them, and an environment of your own brings its own.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// `[scenario]` as written: one sub-table per family, each with its own keys.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct ScenarioSection(pub toml::Table);

impl ScenarioSection {
    /// Whether the section is empty.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The families that are on: sub-tables whose `enabled` is `true`.
    pub fn enabled_families(&self) -> Vec<&str> {
        self.0
            .iter()
            .filter(|(_, family)| {
                family
                    .get("enabled")
                    .and_then(toml::Value::as_bool)
                    .unwrap_or(false)
            })
            .map(|(name, _)| name.as_str())
            .collect()
    }

    /// Whether every entry is a family that is off (`enabled = false`): what an environment
    /// without families takes, so that configs written out with a full, unused section load.
    pub fn all_off(&self) -> bool {
        self.0.values().all(|family| {
            family
                .get("enabled")
                .and_then(toml::Value::as_bool)
                .is_some_and(|on| !on)
        })
    }

    /// The section parsed as `T`, every key `T` does not know refused, and an error naming its
    /// dotted path (`scenario.terrain.hard_shar`).
    pub fn parse<T: DeserializeOwned>(&self) -> Result<T> {
        serde_path_to_error::deserialize(toml::Value::Table(self.0.clone())).map_err(|e| {
            let key = e.path().to_string();
            Error::InvalidConfig(format!("`scenario.{key}`: {}", e.into_inner()))
        })
    }

    /// The section of `families`, every key written out. It goes through TOML text, as a
    /// whole config does, so that an `f32` reads back as its shortest decimal (`0.6`, not the
    /// `f64` nearest to it).
    pub fn of<T: Serialize>(families: &T) -> ScenarioSection {
        toml::to_string(families)
            .ok()
            .and_then(|text| toml::from_str(&text).ok())
            .map(ScenarioSection)
            .unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn families_on_and_off_by_hand() {
        let section: ScenarioSection = toml::from_str(
            "[terrain]\nenabled = true\nblocks = 3\n[push]\nenabled = false\n[other]\nx = 1\n",
        )
        .unwrap();
        assert_eq!(section.enabled_families(), vec!["terrain"]);
        assert!(!section.all_off());
        let off: ScenarioSection =
            toml::from_str("[terrain]\nenabled = false\n[push]\nenabled = false\n").unwrap();
        assert!(off.all_off() && off.enabled_families().is_empty());
        assert!(ScenarioSection::default().all_off());
    }
}
