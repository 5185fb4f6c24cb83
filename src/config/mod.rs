//! Run configuration: one TOML document, every default written out.
//!
//! A config is resolved in three layers ([`layers`]): [`Config::default`], then a preset or
//! file, then `--set key=value` overrides (dotted paths for nested keys). Unknown keys are
//! rejected with the full dotted path and the keys that do exist at that level; values are
//! range-checked by [`Config::validate`] ([`validate`]) before anything is written to disk. The
//! config is pure data: choices are serde enums, spelled in TOML as lower-case strings.

pub mod layers;
pub(crate) mod ranges;
pub mod scenario;
pub mod schema;
mod slurm;
pub mod validate;

pub use layers::{DEFAULT_EXPERIMENT, DEFAULT_PRESET, PRESETS, preset_or_file};
pub use scenario::ScenarioSection;
pub use schema::*;
