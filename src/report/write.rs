//! The experiment report, written in phases, each in a file of its own: the finished runs are
//! loaded (`load.rs`), every interval is computed once (`analysis.rs`), then the plots
//! (`figures.rs`), `summary.json` (`summary.rs`) and `report.md` (`markdown.rs`) are written
//! from the same figures.

use std::path::Path;

use crate::config::Config;
use crate::error::{Error, Result};
use crate::report::analysis::Analysis;
use crate::report::figures::write_figures;
use crate::report::load::SeedRuns;
use crate::report::markdown::report_markdown;
use crate::report::summary::summary_json;
use crate::run_dir::write_atomic;

/// Writes `<out>/report/`: the plots, `report.md` and `summary.json`, over the finished runs
/// (`missing` names the jobs that have not finished; the report says so). `scenarios` is the
/// environment's scenario distribution in words.
pub fn write_report(
    config: &Config,
    out: &Path,
    runs: &[SeedRuns],
    missing: &[String],
    scenarios: &str,
) -> Result<()> {
    let dir = out.join("report");
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    let analysis = Analysis::new(config, runs)?;
    let eval_episodes = config.experiment.eval_episodes;
    write_figures(&dir, eval_episodes, &analysis)?;
    let summary = summary_json(runs, missing, eval_episodes, &analysis);
    write_atomic(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)
            .expect("summary serialises")
            .as_bytes(),
    )?;
    let md = report_markdown(config, runs, missing, scenarios, &analysis);
    write_atomic(&dir.join("report.md"), md.as_bytes())
}
