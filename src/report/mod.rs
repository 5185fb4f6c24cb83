//! The experiment report: plots, `report.md` and `summary.json` ([`write`]), with the
//! intervals that say how sure the comparison is ([`intervals`]) and each arm's failure profile
//! over its seeds ([`profile`]).

pub mod curves;
pub mod intervals;
mod plot;
pub mod profile;
pub mod write;

pub use write::{REPORT_TIMING_KEYS, SeedRuns, first_difference, report_figures, write_report};
