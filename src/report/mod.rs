//! The experiment report: plots, `report.md` and `summary.json` ([`write`]), with the
//! intervals that say how sure the comparison is ([`intervals`]).

pub mod intervals;
pub mod write;

pub use write::{SeedRuns, write_report};
