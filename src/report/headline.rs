//! The few lines a person reads first after an experiment: each arm's held-out failure rate at
//! the last checkpoint, its ratio to VMC with the verdict, ADV against each control arm, and
//! whether stage 2 taught VMC anything. Read back from a report's `summary.json`, so that
//! `coachnet report` prints the same lines for any experiment directory, old ones included.

use std::fmt::Write;
use std::path::Path;

use serde_json::Value;

use crate::config::Arm;
use crate::report::intervals::{progress_verdict, ratio_verdict};
use crate::stats::Interval;

/// The headline of the report in `report_dir`, whose `summary.json` is `summary`: about a dozen
/// lines of plain text, ending with where the report is.
pub fn headline(summary: &Value, report_dir: &Path) -> String {
    let mut out = String::new();
    let seeds: Vec<String> = summary["seeds"]
        .as_array()
        .map(|s| s.iter().map(Value::to_string).collect())
        .unwrap_or_default();
    let last = summary["checkpoints"].as_array().and_then(|c| c.last());
    let steps = last.and_then(Value::as_u64).unwrap_or(0);
    let _ = writeln!(
        out,
        "{} on training seeds {}: held-out failure rate at {steps} stage-2 steps ({} episodes \
         per seed), 95 % intervals",
        summary["env"].as_str().unwrap_or("?"),
        seeds.join(", "),
        summary["eval_episodes"]
    );
    // The arm column fits the longest name, and is never narrower than the main job's.
    let width = summary["arms"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(arm_of)
        .map(|arm| arm.title().len())
        .fold(18, usize::max);
    let _ = writeln!(
        out,
        "  {:<width$} {:<22} {:<20} verdict",
        "arm", "failure rate", "ratio to VMC"
    );
    let against_vmc = last_comparisons(&summary["comparisons"]);
    for name in summary["arms"].as_array().into_iter().flatten() {
        let Some(arm) = arm_of(name) else { continue };
        let rate = summary["per_arm"][arm.name()]["failure_rate"]
            .as_array()
            .and_then(|r| r.last())
            .and_then(interval);
        let comparison = against_vmc.iter().find(|(a, _, _)| *a == arm);
        let (ratio, verdict) = match comparison {
            Some((arm, baseline, ratio)) => {
                (format_ratio(ratio), ratio_verdict(*arm, *baseline, ratio))
            }
            None => (String::new(), String::new()),
        };
        let row = format!(
            "  {:<width$} {:<22} {:<20} {verdict}",
            arm.title(),
            rate.map_or("–".into(), |r| format_rate(&r)),
            ratio
        );
        let _ = writeln!(out, "{}", row.trim_end());
    }
    for (arm, baseline, ratio) in last_comparisons(&summary["adv_against_controls"]) {
        let _ = writeln!(
            out,
            "{} against {}: {}, {}",
            arm.title(),
            baseline.title(),
            format_ratio(&ratio),
            ratio_verdict(arm, baseline, &ratio)
        );
    }
    let vmc_progress = summary["stage2_progress"]
        .as_array()
        .into_iter()
        .flatten()
        .find(|p| arm_of(&p["arm"]) == Some(Arm::Vmc));
    if let Some(ratio) = vmc_progress.and_then(|p| interval(&p["failure_ratio"])) {
        let _ = writeln!(
            out,
            "did stage 2 teach VMC? its failure rate at the end over its start: {}, {}",
            format_ratio(&ratio),
            progress_verdict(&ratio)
        );
    }
    if let Some(missing) = summary["missing_jobs"].as_array().filter(|m| !m.is_empty()) {
        let names: Vec<&str> = missing.iter().filter_map(Value::as_str).collect();
        let _ = writeln!(
            out,
            "partial: {} job(s) have not finished: {}",
            names.len(),
            names.join(", ")
        );
    }
    let _ = writeln!(
        out,
        "report: {} (tables and plots; summary.json beside it, or --json to print it)",
        report_dir.join("report.md").display()
    );
    out
}

/// The last checkpoint's comparison of each arm with its baseline, from a list (per arm) of
/// lists (per checkpoint) of comparisons.
fn last_comparisons(lists: &Value) -> Vec<(Arm, Arm, Interval)> {
    lists
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|per_checkpoint| {
            let last = per_checkpoint.as_array()?.last()?;
            Some((
                arm_of(&last["arm"])?,
                arm_of(&last["baseline"])?,
                interval(&last["failure_ratio"])?,
            ))
        })
        .collect()
}

fn arm_of(value: &Value) -> Option<Arm> {
    serde_json::from_value(value.clone()).ok()
}

/// An interval as `summary.json` holds it; JSON writes a non-finite end as `null`, read back
/// as NaN so that the verdict says the ratio is undefined.
fn interval(value: &Value) -> Option<Interval> {
    let field = |key: &str| value.get(key).map(|v| v.as_f64().unwrap_or(f64::NAN));
    Some(Interval {
        estimate: field("estimate")?,
        low: field("low")?,
        high: field("high")?,
    })
}

fn format_rate(i: &Interval) -> String {
    format!("{:.3} [{:.3}, {:.3}]", i.estimate, i.low, i.high)
}

fn format_ratio(i: &Interval) -> String {
    format!("{:.2} [{:.2}, {:.2}]", i.estimate, i.low, i.high)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn the_headline_of_a_summary_by_hand() {
        let summary = json!({
            "env": "hopper",
            "seeds": [1, 2],
            "arms": ["vmc", "adv"],
            "checkpoints": [0, 100],
            "eval_episodes": 50,
            "missing_jobs": [],
            "per_arm": {
                "vmc": {"failure_rate": [null, {"estimate": 0.4, "low": 0.3, "high": 0.5}]},
                "adv": {"failure_rate": [null, {"estimate": 0.2, "low": 0.1, "high": 0.3}]},
            },
            "comparisons": [[
                {"arm": "adv", "baseline": "vmc", "failure_ratio": {"estimate": 9.0, "low": 9.0, "high": 9.0}},
                {"arm": "adv", "baseline": "vmc", "failure_ratio": {"estimate": 0.5, "low": 0.25, "high": 0.75}},
            ]],
            "adv_against_controls": [],
            "stage2_progress": [
                {"arm": "vmc", "failure_ratio": {"estimate": 1.1, "low": 0.9, "high": null}},
            ],
        });
        let text = headline(&summary, Path::new("runs/x/report"));
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 6, "{text}");
        assert!(lines[0].starts_with(
            "hopper on training seeds 1, 2: held-out failure rate at 100 stage-2 steps (50 episodes"
        ));
        assert_eq!(
            lines[2], "  VMC                0.400 [0.300, 0.500]",
            "no ratio for VMC itself"
        );
        // The last checkpoint's comparison, not the first's.
        assert!(lines[3].contains("0.200 [0.100, 0.300]"), "{text}");
        assert!(lines[3].contains("0.50 [0.25, 0.75]"), "{text}");
        assert!(
            lines[3].ends_with("ADV fails less than VMC, resolved at 95 %"),
            "{text}"
        );
        // A `null` end is read as not finite: the verdict says so instead of failing.
        assert!(
            lines[4].contains("1.10 [0.90, NaN]")
                && lines[4].ends_with("not resolved (the stage-1 agent did not fail)"),
            "{text}"
        );
        assert_eq!(
            lines[5],
            "report: runs/x/report/report.md (tables and plots; summary.json beside it, or --json to print it)"
        );
    }
}
