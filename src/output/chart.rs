//! Line charts for study reports: error against resolution, profiles, time series.

use super::picture::{register_fonts, FONT};
use super::{OutputError, Result};
use plotters::prelude::*;
use std::path::Path;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mark {
    /// A polyline through the points.
    Line,
    /// A polyline with a circle at every point.
    LinePoints,
    /// Circles only.
    Points,
    /// A dashed polyline (reference data, analytic lines).
    Dashed,
}

/// One named series of `(x, y)` points.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// The points, in drawing order.
    pub points: Vec<(f64, f64)>,
    /// How to draw them.
    pub mark: Mark,
    /// Index into a fixed palette, so related series can share a colour.
    pub colour: usize,
}

/// Axes and title of a chart.
#[derive(Clone, Debug, PartialEq)]
pub struct Chart {
    /// Title above the plot.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// Logarithmic x axis.
    pub log_x: bool,
    /// Logarithmic y axis.
    pub log_y: bool,
}

const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(90, 90, 90),
    RGBColor(23, 190, 207),
    RGBColor(188, 189, 34),
    RGBColor(227, 119, 194),
    RGBColor(140, 86, 75),
];

fn plot_error(path: &Path, e: impl std::fmt::Display) -> OutputError {
    OutputError::Plot {
        path: path.to_owned(),
        message: e.to_string(),
    }
}

/// The range of the values, padded; on a log axis, of the positive values only.
fn range(values: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && (!log || *v > 0.0))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return if log { (0.1, 10.0) } else { (0.0, 1.0) };
    }
    if log {
        (lo / 1.5, hi * 1.5)
    } else {
        let pad = if hi > lo {
            0.05 * (hi - lo)
        } else {
            0.5 * lo.abs().max(1.0)
        };
        (lo - pad, hi + pad)
    }
}

/// Draws `series` on one chart into a 1000 × 700 PNG at `path`.
///
/// # Errors
/// [`OutputError::Plot`] naming the file when plotters cannot draw or save it.
pub fn line_chart(path: &Path, chart: &Chart, series: &[Series]) -> Result<()> {
    stacked_charts(path, &[(chart.clone(), series.to_vec())])
}

/// Draws `charts` one above the other into a PNG at `path`, 1000 px wide and 700 px
/// per chart; each chart has its own axes and legend.
///
/// # Errors
/// [`OutputError::Plot`] naming the file when plotters cannot draw or save it.
pub fn stacked_charts(path: &Path, charts: &[(Chart, Vec<Series>)]) -> Result<()> {
    register_fonts(path)?;
    let height = 700 * charts.len().max(1) as u32;
    let root = BitMapBackend::new(path, (1000, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
    let areas = root.split_evenly((charts.len().max(1), 1));
    for ((chart, series), area) in charts.iter().zip(&areas) {
        draw_chart(path, area, chart, series)?;
    }
    root.present().map_err(|e| plot_error(path, e))?;
    Ok(())
}

/// Draws one chart into `area` (`path` only names the file in errors).
fn draw_chart(
    path: &Path,
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    chart: &Chart,
    series: &[Series],
) -> Result<()> {
    let xs = range(
        series.iter().flat_map(|s| s.points.iter().map(|p| p.0)),
        chart.log_x,
    );
    let ys = range(
        series.iter().flat_map(|s| s.points.iter().map(|p| p.1)),
        chart.log_y,
    );
    macro_rules! draw {
        ($x:expr, $y:expr) => {{
            let mut ctx = ChartBuilder::on(area)
                .caption(&chart.title, (FONT, 26))
                .margin(20)
                .x_label_area_size(55)
                .y_label_area_size(80)
                .build_cartesian_2d($x, $y)
                .map_err(|e| plot_error(path, e))?;
            ctx.configure_mesh()
                .x_desc(chart.x_label.as_str())
                .y_desc(chart.y_label.as_str())
                .label_style((FONT, 18))
                .axis_desc_style((FONT, 20))
                .draw()
                .map_err(|e| plot_error(path, e))?;
            for s in series {
                let colour = PALETTE[s.colour % PALETTE.len()];
                let pts: Vec<(f64, f64)> = s
                    .points
                    .iter()
                    .copied()
                    .filter(|&(x, y)| {
                        x.is_finite()
                            && y.is_finite()
                            && (!chart.log_x || x > 0.0)
                            && (!chart.log_y || y > 0.0)
                    })
                    .collect();
                let style = ShapeStyle::from(&colour).stroke_width(2);
                let anno = match s.mark {
                    Mark::Line | Mark::LinePoints => ctx
                        .draw_series(LineSeries::new(pts.clone(), style))
                        .map_err(|e| plot_error(path, e))?,
                    Mark::Dashed => ctx
                        .draw_series(DashedLineSeries::new(pts.clone(), 10, 6, style))
                        .map_err(|e| plot_error(path, e))?,
                    Mark::Points => ctx
                        .draw_series(pts.iter().map(|&p| Circle::new(p, 5, style)))
                        .map_err(|e| plot_error(path, e))?,
                };
                anno.label(s.label.as_str()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
                if s.mark == Mark::LinePoints {
                    ctx.draw_series(pts.iter().map(|&p| Circle::new(p, 4, style.filled())))
                        .map_err(|e| plot_error(path, e))?;
                }
            }
            ctx.configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((FONT, 18))
                .draw()
                .map_err(|e| plot_error(path, e))?;
        }};
    }
    match (chart.log_x, chart.log_y) {
        (false, false) => draw!(xs.0..xs.1, ys.0..ys.1),
        (true, false) => draw!((xs.0..xs.1).log_scale(), ys.0..ys.1),
        (false, true) => draw!(xs.0..xs.1, (ys.0..ys.1).log_scale()),
        (true, true) => draw!((xs.0..xs.1).log_scale(), (ys.0..ys.1).log_scale()),
    }
    Ok(())
}
