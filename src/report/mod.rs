//! The experiment report: plots, `report.md` and `summary.json` ([`write`]), with the
//! intervals that say how sure the comparison is ([`intervals`]).

pub mod curves;
pub mod intervals;
mod plot;
pub mod write;

pub use write::{REPORT_TIMING_KEYS, SeedRuns, first_difference, report_figures, write_report};
