//! The report's plots (SVG, through plotters): held-out failures and return per checkpoint, the
//! failure profile, training return and the sampler's rates.

use plotters::prelude::*;
use std::path::Path;

use crate::config::Arm;
use crate::error::Result;
use crate::report::analysis::Analysis;
use crate::report::load::ArmRuns;
use crate::report::plot::{Curve, binned, curve, line_plot};
use crate::stats::Interval;

const MU_COLOR: RGBColor = RGBColor(0x2c, 0xa0, 0x2c);
const MEAN_F_COLOR: RGBColor = RGBColor(0x17, 0xbe, 0xcf);

/// An arm's colour in every plot.
pub(super) fn arm_color(arm: Arm) -> RGBColor {
    match arm {
        Arm::Vmc => RGBColor(0x1f, 0x77, 0xb4),
        Arm::Adv => RGBColor(0xd6, 0x27, 0x28),
        Arm::Random => RGBColor(0x7f, 0x7f, 0x7f),
        Arm::Plr => RGBColor(0x94, 0x67, 0xbd),
        Arm::Learnability => RGBColor(0xff, 0x7f, 0x0e),
        Arm::Oracle => RGBColor(0x2c, 0xa0, 0x2c),
        Arm::Stratum => RGBColor(0x8c, 0x56, 0x4b),
        Arm::Specialist => RGBColor(0xe3, 0x77, 0xc2),
    }
}

/// An arm's name in plots and tables.
pub(super) fn arm_label(arm: Arm) -> &'static str {
    match arm {
        Arm::Adv => "ADV (CoachNet)",
        Arm::Oracle => "oracle (reads the truth)",
        other => other.title(),
    }
}

/// A curve of per-checkpoint intervals: the estimate as the line, the interval as the band.
fn interval_curve(
    name: &str,
    color: RGBColor,
    xs: &[f64],
    intervals: &[Option<Interval>],
) -> Curve {
    let finite = |i: &&Interval| i.estimate.is_finite();
    Curve {
        dashed: false,
        name: name.to_string(),
        color,
        points: xs
            .iter()
            .zip(intervals)
            .filter_map(|(&x, i)| i.as_ref().filter(finite).map(|i| (x, i.estimate)))
            .collect(),
        spread: xs
            .iter()
            .zip(intervals)
            .filter_map(|(&x, i)| {
                i.as_ref()
                    .filter(|i| i.low.is_finite() && i.high.is_finite())
                    .map(|i| (x, i.low, i.high))
            })
            .collect(),
    }
}

/// Whether `arm` has curves in `sampler.svg` (an acceptance rate): the arms that reject after
/// the prefix. Without one of them the plot is not written, and the report does not show it.
pub(super) fn has_sampler_curves(arm: Arm) -> bool {
    matches!(arm, Arm::Adv | Arm::Random | Arm::Learnability)
}

/// Writes `test_failures.svg`, `test_return.svg`, `failure_profile.svg` (when an arm has a
/// profile), `training_return.svg` and `sampler.svg` into `dir`.
pub(super) fn write_figures(dir: &Path, eval_episodes: usize, analysis: &Analysis) -> Result<()> {
    let Analysis {
        arms,
        grid,
        own,
        profiles,
        ..
    } = analysis;
    let xs: Vec<f64> = grid.iter().map(|&s| s as f64).collect();
    // One curve per arm of one of its own intervals (failure rate or return IQM) at every
    // checkpoint: the estimate as the line, the interval as the band.
    let bands = |pick: fn(&(Interval, Interval)) -> Interval| -> Vec<Curve> {
        arms.iter()
            .zip(own)
            .map(|(a, own)| {
                let picked: Vec<Option<Interval>> =
                    own.iter().map(|o| o.as_ref().map(pick)).collect();
                interval_curve(arm_label(a.arm), arm_color(a.arm), &xs, &picked)
            })
            .collect()
    };
    line_plot(
        &dir.join("test_failures.svg"),
        &format!("Test-time failure rate ({eval_episodes} held-out episodes per seed)"),
        "environment steps of stage 2 (rejected prefixes included)",
        "failure rate (band: 95 % bootstrap interval)",
        &bands(|o| o.0),
    )?;
    line_plot(
        &dir.join("test_return.svg"),
        "Test-time return, interquartile mean (held-out episodes)",
        "environment steps of stage 2 (rejected prefixes included)",
        "IQM return (band: 95 % bootstrap interval)",
        &bands(|o| o.1),
    )?;
    if let Some(first) = profiles.first() {
        let curves: Vec<Curve> = profiles
            .iter()
            .map(|p| {
                let share: Vec<Option<Interval>> = p.share.iter().copied().map(Some).collect();
                interval_curve(arm_label(p.arm), arm_color(p.arm), &p.thresholds, &share)
            })
            .collect();
        line_plot(
            &dir.join("failure_profile.svg"),
            &format!(
                "Failure profile at {} steps: seeds failing on at most τ",
                first.env_steps
            ),
            "held-out failure rate τ",
            "share of training seeds (band: 95 % interval)",
            &curves,
        )?;
    }
    let train_grid: Vec<f64> = xs.iter().copied().filter(|&x| x > 0.0).collect();
    let per_seed_binned = |a: &ArmRuns, key: &str, weight: Option<&str>| -> Vec<Vec<f64>> {
        a.metrics
            .iter()
            .map(|m| binned(m, &train_grid, key, weight))
            .collect()
    };
    let training: Vec<Curve> = arms
        .iter()
        .map(|a| {
            curve(
                arm_label(a.arm),
                arm_color(a.arm),
                &train_grid,
                &per_seed_binned(a, "charts/episode_return", Some("charts/episodes")),
            )
        })
        .collect();
    line_plot(
        &dir.join("training_return.svg"),
        "Training episode return (accepted episodes)",
        "environment steps of stage 2 (rejected prefixes included)",
        "mean return (band: range over seeds)",
        &training,
    )?;
    let mut sampler_curves: Vec<Curve> = arms
        .iter()
        .filter(|a| has_sampler_curves(a.arm))
        .map(|a| {
            curve(
                &format!("acceptance, {}", arm_label(a.arm)),
                arm_color(a.arm),
                &train_grid,
                &per_seed_binned(a, "sampler/acceptance_rate", None),
            )
        })
        .collect();
    if let Some(adv) = arms.iter().find(|a| a.arm == Arm::Adv) {
        sampler_curves.push(curve(
            "mu (ADV)",
            MU_COLOR,
            &train_grid,
            &per_seed_binned(adv, "sampler/mu", None),
        ));
        sampler_curves.push(curve(
            "mean f (ADV)",
            MEAN_F_COLOR,
            &train_grid,
            &per_seed_binned(adv, "sampler/mean_f", None),
        ));
    }
    line_plot(
        &dir.join("sampler.svg"),
        "Acceptance rates, ADV's mu and mean predicted f",
        "environment steps of stage 2",
        "rate / probability (band: range over seeds)",
        &sampler_curves,
    )?;
    Ok(())
}
