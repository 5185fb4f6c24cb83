//! Resume points, piece by piece: each plugin says what of its state a resume point keeps
//! beside the checkpoint, and how to put it back, so that the driver that writes the point
//! names none of the plugins' types.
//!
//! A resume point's state is one CBOR map. A plugin's [`ResumePart`] adds entries to it (each a
//! key and a value) and reads them back; it may also add entries to every instance's map (a
//! running episode's CoachNet trace, say). Keys are the plugin's to choose and must not clash
//! with another plugin's: a point written before parts existed used the same keys, so it still
//! loads.

use bevy::prelude::*;
use ciborium::Value;
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::collections::BTreeMap;

use crate::error::{Error, Result};

/// Entries of a resume point's map, as `(key, value)`.
pub type Entries = Vec<(String, Value)>;

/// A resume point's map (the whole point's, or one instance's), read back.
#[derive(Debug, Clone, Default)]
pub struct PointMap(BTreeMap<String, Value>);

impl PointMap {
    /// The map of a CBOR value, which must be a map with text keys.
    pub fn from_value(value: Value) -> Result<PointMap> {
        let Value::Map(entries) = value else {
            return Err(Error::InvalidConfig(
                "a resume point's state is not a map".into(),
            ));
        };
        let mut map = BTreeMap::new();
        for (key, value) in entries {
            let Value::Text(key) = key else {
                return Err(Error::InvalidConfig(
                    "a resume point's state has a key that is not text".into(),
                ));
            };
            map.insert(key, value);
        }
        Ok(PointMap(map))
    }

    /// The entry `key` as a `T`; `None` when the point has none (written before the entry
    /// existed, or by a run without the plugin).
    pub fn get<T: DeserializeOwned>(&self, key: &str) -> Result<Option<T>> {
        self.0
            .get(key)
            .map(|value| {
                value
                    .deserialized()
                    .map_err(|e| Error::InvalidConfig(format!("resume point entry `{key}`: {e}")))
            })
            .transpose()
    }

    /// The entry `key` as a `T`, which the point must hold.
    pub fn require<T: DeserializeOwned>(&self, key: &str) -> Result<T> {
        self.get(key)?
            .ok_or_else(|| Error::InvalidConfig(format!("the resume point has no entry `{key}`")))
    }
}

/// One entry for a resume point: `key` and `value` serialised.
pub fn entry<T: Serialize + ?Sized>(key: &str, value: &T) -> Result<(String, Value)> {
    let value = Value::serialized(value)
        .map_err(|e| Error::InvalidConfig(format!("resume point entry `{key}`: {e}")))?;
    Ok((key.to_string(), value))
}

/// The map value of `entries`, for writing.
pub fn map_value(entries: Entries) -> Value {
    Value::Map(
        entries
            .into_iter()
            .map(|(key, value)| (Value::Text(key), value))
            .collect(),
    )
}

/// What one plugin keeps in a resume point, and how it puts it back. Restoring runs on an App
/// built afresh for the same run, after its episodes in flight have been re-simulated and its
/// checkpoint's networks put in.
#[derive(Clone, Copy)]
pub struct ResumePart {
    /// The plugin's state outside its checkpoint, as entries of the point's map.
    pub save: fn(&mut World) -> Result<Entries>,
    /// Puts that state back from the point's map.
    pub restore: fn(&mut World, &PointMap) -> Result<()>,
    /// What the plugin keeps of one running instance (its entity), as entries of that
    /// instance's map.
    pub save_instance: fn(&World, Entity) -> Result<Entries>,
    /// Puts an instance's state back from its map.
    pub restore_instance: fn(&mut World, Entity, &PointMap) -> Result<()>,
}

impl ResumePart {
    /// A part with nothing per instance.
    pub fn global(
        save: fn(&mut World) -> Result<Entries>,
        restore: fn(&mut World, &PointMap) -> Result<()>,
    ) -> ResumePart {
        ResumePart {
            save,
            restore,
            save_instance: |_, _| Ok(Vec::new()),
            restore_instance: |_, _, _| Ok(()),
        }
    }
}

/// The parts the plugins of an App registered, in registration order.
#[derive(Resource, Default, Clone)]
pub struct ResumeParts(pub Vec<ResumePart>);

/// Registers a plugin's [`ResumePart`] on an App.
pub trait RegisterResumePart {
    /// Adds `part` to the App's [`ResumeParts`].
    fn register_resume_part(&mut self, part: ResumePart) -> &mut Self;
}

impl RegisterResumePart for App {
    fn register_resume_part(&mut self, part: ResumePart) -> &mut Self {
        self.init_resource::<ResumeParts>();
        self.world_mut().resource_mut::<ResumeParts>().0.push(part);
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_read_back_as_they_were_written_and_a_missing_one_is_none() {
        let value = map_value(vec![
            entry("counters", &[1u64, 2, 3]).unwrap(),
            entry("name", "adv").unwrap(),
        ]);
        let map = PointMap::from_value(value).unwrap();
        assert_eq!(
            map.get::<Vec<u64>>("counters").unwrap(),
            Some(vec![1, 2, 3])
        );
        assert_eq!(map.require::<String>("name").unwrap(), "adv");
        assert_eq!(map.get::<u64>("absent").unwrap(), None);
        assert!(map.require::<u64>("absent").is_err());
        assert!(
            map.get::<u64>("name").is_err(),
            "a value of another type is an error"
        );
    }
}
