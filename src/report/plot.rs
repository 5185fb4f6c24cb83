//! Plotting and aggregation shared by the experiment report and the learning curves: SVG line
//! plots with shaded bands (plotters), and metrics binned over environment steps.

use plotters::prelude::*;
use serde_json::Value;
use std::path::Path;

use crate::error::{Error, Result};

/// One curve: a name, points, and an optional (lower, upper) spread per point.
pub(crate) struct Curve {
    pub(crate) name: String,
    pub(crate) color: RGBColor,
    pub(crate) points: Vec<(f64, f64)>,
    pub(crate) spread: Vec<(f64, f64, f64)>,
    /// Drawn dashed, without a band: a reference level rather than a measurement.
    pub(crate) dashed: bool,
}

pub(crate) fn plot_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Serde {
        path: path.to_path_buf(),
        reason: format!("plotting failed: {e}"),
    }
}

/// Draws `curves` (with shaded spreads) into an SVG file.
pub(crate) fn line_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    curves: &[Curve],
) -> Result<()> {
    let xs = curves.iter().flat_map(|c| c.points.iter().map(|p| p.0));
    let ys = curves.iter().flat_map(|c| {
        c.points
            .iter()
            .map(|p| p.1)
            .chain(c.spread.iter().flat_map(|s| [s.1, s.2]))
    });
    let (mut x0, mut x1) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in xs {
        x0 = x0.min(x);
        x1 = x1.max(x);
    }
    let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
    for y in ys.filter(|y| y.is_finite()) {
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() || !y0.is_finite() {
        return Ok(());
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    let pad = ((y1 - y0) * 0.08).max(1e-3);
    let (y0, y1) = (y0 - pad, y1 + pad);
    let root = SVGBackend::new(path, (860, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(14)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| plot_error(path, e))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .x_label_formatter(&|x| {
            if x1 >= 10_000.0 {
                format!("{:.0}k", x / 1000.0)
            } else if x1 <= 1.0 {
                format!("{x:.1}")
            } else {
                format!("{x:.0}")
            }
        })
        .draw()
        .map_err(|e| plot_error(path, e))?;
    for curve in curves {
        if curve.spread.len() > 1 {
            let mut outline: Vec<(f64, f64)> = curve.spread.iter().map(|s| (s.0, s.2)).collect();
            outline.extend(curve.spread.iter().rev().map(|s| (s.0, s.1)));
            chart
                .draw_series(std::iter::once(Polygon::new(
                    outline,
                    curve.color.mix(0.18),
                )))
                .map_err(|e| plot_error(path, e))?;
        }
        let color = curve.color;
        if curve.dashed {
            chart
                .draw_series(DashedLineSeries::new(
                    curve.points.clone(),
                    8,
                    5,
                    color.stroke_width(2),
                ))
                .map_err(|e| plot_error(path, e))?
                .label(curve.name.clone())
                .legend(move |(x, y)| {
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (8, 0)], color.stroke_width(2))
                        + PathElement::new(vec![(14, 0), (22, 0)], color.stroke_width(2))
                });
        } else {
            chart
                .draw_series(LineSeries::new(curve.points.clone(), color.stroke_width(2)))
                .map_err(|e| plot_error(path, e))?
                .label(curve.name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 22, y)], color.stroke_width(2))
                });
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .border_style(BLACK)
        .background_style(WHITE.mix(0.85))
        .draw()
        .map_err(|e| plot_error(path, e))?;
    root.present().map_err(|e| plot_error(path, e))?;
    Ok(())
}

pub(crate) fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| Error::Serde {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}

/// The mean over seeds and the (min, max) spread, point by point.
pub(crate) fn across_seeds(series: &[Vec<f64>]) -> (Vec<f64>, Vec<(f64, f64)>) {
    let n = series.iter().map(Vec::len).min().unwrap_or(0);
    let mut mean = Vec::with_capacity(n);
    let mut spread = Vec::with_capacity(n);
    for k in 0..n {
        let vals: Vec<f64> = series
            .iter()
            .map(|s| s[k])
            .filter(|v| v.is_finite())
            .collect();
        if vals.is_empty() {
            mean.push(f64::NAN);
            spread.push((f64::NAN, f64::NAN));
            continue;
        }
        mean.push(vals.iter().sum::<f64>() / vals.len() as f64);
        spread.push((
            vals.iter().cloned().fold(f64::INFINITY, f64::min),
            vals.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        ));
    }
    (mean, spread)
}

pub(crate) fn curve(name: &str, color: RGBColor, xs: &[f64], series: &[Vec<f64>]) -> Curve {
    let (mean, spread) = across_seeds(series);
    Curve {
        dashed: false,
        name: name.to_string(),
        color,
        points: xs
            .iter()
            .zip(&mean)
            .filter(|(_, y)| y.is_finite())
            .map(|(&x, &y)| (x, y))
            .collect(),
        spread: xs
            .iter()
            .zip(&spread)
            .filter(|(_, s)| s.0.is_finite())
            .map(|(&x, s)| (x, s.0, s.1))
            .collect(),
    }
}

/// Mean of `key` over the metrics lines whose `global_step` falls in each bin `(grid[k-1], grid[k]]`,
/// weighted by `weight_key` when given.
pub(crate) fn binned(
    lines: &[Value],
    grid: &[f64],
    key: &str,
    weight_key: Option<&str>,
) -> Vec<f64> {
    grid.iter()
        .enumerate()
        .map(|(k, &hi)| {
            let lo = if k == 0 {
                f64::NEG_INFINITY
            } else {
                grid[k - 1]
            };
            let (mut sum, mut weight) = (0.0, 0.0);
            for line in lines {
                let step = line["global_step"].as_f64().unwrap_or(0.0);
                if step <= lo || step > hi {
                    continue;
                }
                if let Some(v) = line[key].as_f64() {
                    let w = weight_key.and_then(|w| line[w].as_f64()).unwrap_or(1.0);
                    sum += v * w;
                    weight += w;
                }
            }
            if weight > 0.0 { sum / weight } else { f64::NAN }
        })
        .collect()
}
