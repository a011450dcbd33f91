//! Chance-constraint calibration figures of `safety` scenarios (see [`crate::safety`]):
//! empirical against nominal risk with the diagonal (one line per learner and propagator, Wilson
//! 95 % CI bars), and risk against mean speed (the price of safety). Both use log-10 risk axes;
//! a rate of 0 (or a CI limit of 0) is drawn at the axis floor [`CalibrationData::floor`].

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::style::{
    AXIS_PX, FONT, LEGEND_ROW_PX, LegendEntry, Swatch, TICK_PX, TITLE_PX, draw_legend, draw_marker,
    learner_style, legend_rows, padded, sequence_color,
};
use super::{DrawError, Figure, FigureFiles, check_finite, empty, render};
use crate::error::{ExperimentError, Result};

/// One setting of a calibration line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationPoint {
    /// Nominal risk of the setting (e.g. $1-\Phi(r^c)$), in (0, 1].
    pub nominal: f64,
    /// Empirical violation rate, in [0, 1].
    pub empirical: f64,
    /// Lower limit of its CI.
    pub ci_low: f64,
    /// Upper limit of its CI.
    pub ci_high: f64,
    /// Mean speed of the setting (m/s).
    pub speed: f64,
}

/// One line: a learner and propagator.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationSeries {
    /// Legend label, `"learner, propagator"` (the learner picks the marker).
    pub label: String,
    /// Points in any order (drawn sorted by nominal risk, or by speed).
    pub points: Vec<CalibrationPoint>,
}

/// Input of [`calibration_figure`] and [`risk_speed_figure`].
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationData {
    /// Title.
    pub title: String,
    /// What the nominal risk is (x axis of the calibration plot).
    pub nominal_label: String,
    /// What the empirical rate is (y axis).
    pub empirical_label: String,
    /// Smallest risk drawn (rates below, e.g. 0, are drawn here), in (0, 1).
    pub floor: f64,
    /// The lines.
    pub series: Vec<CalibrationSeries>,
}

fn check(name: &str, data: &CalibrationData) -> Result<()> {
    if data.series.is_empty() {
        return Err(empty(name, "the list of series"));
    }
    if !(data.floor > 0.0 && data.floor < 1.0) {
        return Err(ExperimentError::FigureData {
            figure: name.to_string(),
            message: format!("floor {} is not in (0, 1)", data.floor),
        });
    }
    for s in &data.series {
        if s.points.is_empty() {
            return Err(empty(name, &format!("series `{}`", s.label)));
        }
        for p in &s.points {
            check_finite(
                name,
                || format!("series `{}`", s.label),
                &[p.nominal, p.empirical, p.ci_low, p.ci_high, p.speed],
            )?;
            if p.nominal <= 0.0 {
                return Err(ExperimentError::FigureData {
                    figure: name.to_string(),
                    message: format!(
                        "series `{}`: nominal risk {} on a log axis",
                        s.label, p.nominal
                    ),
                });
            }
        }
    }
    Ok(())
}

/// Draws empirical against nominal risk (log-log) with the diagonal $y = x$ and Wilson CI bars
/// to `dir/name.png` and `.svg`. Points above the diagonal are over-confident settings.
///
/// # Errors
/// [`ExperimentError::FigureData`] for no series, an empty series, a non-finite value, a
/// non-positive nominal risk or a floor outside (0, 1); [`ExperimentError::Plot`] /
/// [`ExperimentError::Io`] on drawing or writing failure.
pub fn calibration_figure(dir: &Path, name: &str, data: &CalibrationData) -> Result<FigureFiles> {
    check(name, data)?;
    render(
        dir,
        name,
        (1200, 900),
        &Calib {
            d: data,
            speed: false,
        },
    )
}

/// Draws the empirical risk (log) against the mean speed, one line per series in order of the
/// nominal risk, to `dir/name.png` and `.svg`.
///
/// # Errors
/// As [`calibration_figure`].
pub fn risk_speed_figure(dir: &Path, name: &str, data: &CalibrationData) -> Result<FigureFiles> {
    check(name, data)?;
    render(
        dir,
        name,
        (1200, 800),
        &Calib {
            d: data,
            speed: true,
        },
    )
}

struct Calib<'a> {
    d: &'a CalibrationData,
    speed: bool,
}

impl Calib<'_> {
    fn lg(&self, r: f64) -> f64 {
        r.max(self.d.floor).log10()
    }

    fn style(&self, i: usize, label: &str) -> (RGBColor, super::style::Marker) {
        let learner = label.split(',').next().unwrap_or(label);
        (sequence_color(i), learner_style(learner, i).1)
    }
}

impl Figure for Calib<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError<DB>> {
        let d = self.d;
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
        if !self.speed {
            entries.push(LegendEntry {
                label: "empirical = nominal".into(),
                color: RGBColor(0, 0, 0),
                swatch: Swatch::Line {
                    marker: None,
                    dashed: true,
                    width: 1,
                },
            });
        }
        let rows = legend_rows(&body, &entries)?;
        let (legend, area) = body.split_vertically(LEGEND_ROW_PX * rows + 4);
        draw_legend(&legend, &entries)?;

        let pts = || d.series.iter().flat_map(|s| s.points.iter());
        let ys = pts().flat_map(|p| [self.lg(p.ci_low), self.lg(p.ci_high), self.lg(p.empirical)]);
        let (mut ylo, mut yhi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
            (a.min(y), b.max(y))
        });
        let (xlo, xhi) = if self.speed {
            let (a, b) = pts().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.speed), b.max(p.speed))
            });
            padded(a, b, 0.05)
        } else {
            let xs = pts().map(|p| self.lg(p.nominal));
            let (a, b) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x), b.max(x))
            });
            // Same range on both axes so the diagonal is at 45°.
            ylo = ylo.min(a);
            yhi = yhi.max(b);
            (ylo - 0.1, yhi + 0.1)
        };
        let (ylo, yhi) = (ylo - 0.1, yhi + 0.1);
        let risk_fmt = |x: &f64| fastslow_io::format_number(10f64.powf(*x));
        let speed_fmt = |x: &f64| fastslow_io::format_number(*x);
        let mut chart = ChartBuilder::on(&area)
            .margin(12)
            .margin_right(30)
            .x_label_area_size(48)
            .y_label_area_size(100)
            .build_cartesian_2d(xlo..xhi, ylo..yhi)?;
        let x_desc = if self.speed {
            "mean speed (m/s)".to_string()
        } else {
            format!("{} (log scale)", d.nominal_label)
        };
        let y_desc = format!("{} (log scale)", d.empirical_label);
        let mut mesh = chart.configure_mesh();
        mesh.max_light_lines(1)
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(210, 210, 210))
            .x_labels(8)
            .y_labels(8)
            .y_label_formatter(&risk_fmt)
            .x_desc(x_desc.as_str())
            .y_desc(y_desc.as_str())
            .axis_desc_style((FONT, AXIS_PX))
            .label_style((FONT, TICK_PX));
        if self.speed {
            mesh.x_label_formatter(&speed_fmt);
        } else {
            mesh.x_label_formatter(&risk_fmt);
        }
        mesh.draw()?;
        if !self.speed {
            let (a, b) = (xlo.max(ylo), xhi.min(yhi));
            chart.draw_series(DashedLineSeries::new(
                vec![(a, a), (b, b)],
                6,
                4,
                RGBColor(0, 0, 0).stroke_width(1),
            ))?;
        }
        for (i, s) in d.series.iter().enumerate() {
            let (color, marker) = self.style(i, &s.label);
            let mut p = s.points.clone();
            p.sort_by(|a, b| b.nominal.total_cmp(&a.nominal));
            let x = |q: &CalibrationPoint| {
                if self.speed {
                    q.speed
                } else {
                    self.lg(q.nominal)
                }
            };
            chart.draw_series(LineSeries::new(
                p.iter().map(|q| (x(q), self.lg(q.empirical))),
                color.stroke_width(2),
            ))?;
            for q in &p {
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(x(q), self.lg(q.ci_low)), (x(q), self.lg(q.ci_high))],
                    color.stroke_width(1),
                )))?;
                draw_marker(
                    root,
                    chart.backend_coord(&(x(q), self.lg(q.empirical))),
                    marker,
                    6,
                    color,
                )?;
            }
        }
        Ok(())
    }
}
