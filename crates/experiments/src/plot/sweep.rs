//! Sweep figures: a metric against a swept parameter, one line per learner, with the 95 % CI
//! band over replicates.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::style::{
    AXIS_PX, FONT, LEGEND_ROW_PX, LegendEntry, Marker, Swatch, TICK_PX, TITLE_PX, draw_legend,
    draw_marker, learner_style, legend_rows, padded, sequence_color,
};
use super::{DrawError, Figure, FigureFiles, check_finite, empty, render};
use crate::error::{ExperimentError, Result};

/// One point of a sweep line: the parameter value and the metric's mean with its CI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepPoint {
    /// Parameter value.
    pub x: f64,
    /// Mean over replicates.
    pub mean: f64,
    /// Lower limit of the CI (NaN when undefined, e.g. one replicate: no band is drawn there).
    pub ci_low: f64,
    /// Upper limit of the CI.
    pub ci_high: f64,
}

/// One line: a learner (and the values of the other swept keys).
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSeries {
    /// Legend label; its first word is the learner (it picks the colour).
    pub label: String,
    /// Points in increasing `x`.
    pub points: Vec<SweepPoint>,
}

/// Input of [`sweep_figure`].
#[derive(Debug, Clone, PartialEq)]
pub struct SweepData {
    /// Title.
    pub title: String,
    /// Parameter name (x axis).
    pub x_label: String,
    /// Metric name (y axis).
    pub y_label: String,
    /// Logarithmic x axis (all x > 0).
    pub log_x: bool,
    /// The lines.
    pub series: Vec<SweepSeries>,
}

/// Draws a sweep figure to `dir/name.png` and `.svg`: metric against parameter, lines with
/// markers, a translucent 95 % CI band per line; a log-10 x axis when `log_x`.
///
/// # Errors
/// [`ExperimentError::FigureData`] for no series, an empty series, a non-finite x or mean, or a
/// non-positive x on a log axis; [`ExperimentError::Plot`] / [`ExperimentError::Io`] on
/// drawing or writing failure.
pub fn sweep_figure(dir: &Path, name: &str, data: &SweepData) -> Result<FigureFiles> {
    if data.series.is_empty() {
        return Err(empty(name, "the list of series"));
    }
    for s in &data.series {
        if s.points.is_empty() {
            return Err(empty(name, &format!("series `{}`", s.label)));
        }
        for p in &s.points {
            check_finite(name, || format!("series `{}`", s.label), &[p.x, p.mean])?;
            if data.log_x && p.x <= 0.0 {
                return Err(ExperimentError::FigureData {
                    figure: name.to_string(),
                    message: format!("series `{}`: x = {} on a log axis", s.label, p.x),
                });
            }
        }
    }
    render(dir, name, (1200, 760), &Sweep(data))
}

struct Sweep<'a>(&'a SweepData);

impl Sweep<'_> {
    fn x(&self, x: f64) -> f64 {
        if self.0.log_x { x.log10() } else { x }
    }

    fn style(&self, i: usize, label: &str) -> (RGBColor, Marker) {
        let learner = label.split(',').next().unwrap_or(label);
        let same_learner = self
            .0
            .series
            .iter()
            .filter(|s| s.label.split(',').next() == Some(learner))
            .count();
        if same_learner > 1 {
            (sequence_color(i), learner_style(learner, i).1)
        } else {
            learner_style(learner, i)
        }
    }
}

impl Figure for Sweep<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError<DB>> {
        let d = self.0;
        let body = root.margin(12, 6, 8, 8).titled(
            &d.title,
            (FONT, TITLE_PX).into_font().style(FontStyle::Bold),
        )?;
        let mut entries: Vec<LegendEntry> = d
            .series
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let (color, marker) = self.style(i, &s.label);
                LegendEntry {
                    label: s.label.clone(),
                    color,
                    swatch: Swatch::Line {
                        marker: Some(marker),
                        dashed: false,
                        width: 2,
                    },
                }
            })
            .collect();
        entries.push(LegendEntry {
            label: "shaded: 95 % CI over replicates".into(),
            color: RGBColor(90, 90, 90),
            swatch: Swatch::Band,
        });
        let rows = legend_rows(&body, &entries)?;
        let (legend, area) = body.split_vertically(LEGEND_ROW_PX * rows + 4);
        draw_legend(&legend, &entries)?;

        let pts = || d.series.iter().flat_map(|s| s.points.iter());
        let (xmin, xmax) = pts().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(self.x(p.x)), b.max(self.x(p.x)))
        });
        let (xlo, xhi) = padded(xmin, xmax, 0.05);
        let finite = |v: f64, m: f64| if v.is_finite() { v } else { m };
        let lo = pts()
            .map(|p| finite(p.ci_low, p.mean))
            .fold(f64::INFINITY, f64::min);
        let hi = pts()
            .map(|p| finite(p.ci_high, p.mean))
            .fold(f64::NEG_INFINITY, f64::max);
        let (ylo, yhi) = padded(lo.min(0.0_f64.max(lo)), hi, 0.08);
        let log = d.log_x;
        let x_fmt = move |x: &f64| {
            if log {
                let v = 10f64.powf(*x);
                fastslow_io::format_number(v)
            } else {
                fastslow_io::format_number(*x)
            }
        };
        let mut chart = ChartBuilder::on(&area)
            .margin(12)
            .margin_right(30)
            .x_label_area_size(48)
            .y_label_area_size(100)
            .build_cartesian_2d(xlo..xhi, ylo..yhi)?;
        chart
            .configure_mesh()
            .max_light_lines(1)
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(210, 210, 210))
            .x_labels(8)
            .x_label_formatter(&x_fmt)
            .y_labels(8)
            .x_desc(if log {
                format!("{} (log scale)", d.x_label)
            } else {
                d.x_label.clone()
            })
            .y_desc(d.y_label.as_str())
            .axis_desc_style((FONT, AXIS_PX))
            .label_style((FONT, TICK_PX))
            .draw()?;
        for (i, s) in d.series.iter().enumerate() {
            let color = self.style(i, &s.label).0;
            let band: Vec<&SweepPoint> = s
                .points
                .iter()
                .filter(|p| p.ci_low.is_finite() && p.ci_high.is_finite())
                .collect();
            if band.len() >= 2 {
                let mut poly: Vec<(f64, f64)> =
                    band.iter().map(|p| (self.x(p.x), p.ci_high)).collect();
                poly.extend(band.iter().rev().map(|p| (self.x(p.x), p.ci_low)));
                chart.draw_series(std::iter::once(Polygon::new(
                    poly,
                    color.mix(0.15).filled(),
                )))?;
            }
        }
        for (i, s) in d.series.iter().enumerate() {
            let (color, marker) = self.style(i, &s.label);
            chart.draw_series(LineSeries::new(
                s.points.iter().map(|p| (self.x(p.x), p.mean)),
                color.stroke_width(2),
            ))?;
            for p in &s.points {
                if p.ci_low.is_finite() && p.ci_high.is_finite() {
                    chart.draw_series(std::iter::once(PathElement::new(
                        vec![(self.x(p.x), p.ci_low), (self.x(p.x), p.ci_high)],
                        color.stroke_width(1),
                    )))?;
                }
                draw_marker(
                    root,
                    chart.backend_coord(&(self.x(p.x), p.mean)),
                    marker,
                    6,
                    color,
                )?;
            }
        }
        Ok(())
    }
}
