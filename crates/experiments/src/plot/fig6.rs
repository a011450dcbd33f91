//! Fig. 6 style: RMS lateral error per run, one line per learner.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::style::{
    AXIS_PX, FONT, LEGEND_ROW_PX, LegendEntry, Swatch, TICK_PX, TITLE_PX, draw_legend, draw_marker,
    integer_label, learner_style, legend_rows,
};
use super::{DrawError, Figure, FigureFiles, check_finite, empty, render};
use crate::error::{ExperimentError, Result};

/// One learner's RMS lateral error per run.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig6Series {
    /// Learner name (legend).
    pub learner: String,
    /// `(run, RMS lateral error [m])`, in increasing run order.
    pub points: Vec<(u32, f64)>,
}

/// Input of [`fig6_rms_per_run`].
#[derive(Debug, Clone, PartialEq)]
pub struct Fig6Data {
    /// Figure title.
    pub title: String,
    /// One series per learner.
    pub series: Vec<Fig6Series>,
}

/// Draws a Fig. 6 style figure to `dir/name.png` and `dir/name.svg`: RMS lateral error (m)
/// against run number, lines with markers per learner.
///
/// # Errors
/// [`ExperimentError::FigureData`] when there is no series, a series is empty or a value is
/// negative or not finite; [`ExperimentError::Plot`] / [`ExperimentError::Io`] on drawing or
/// writing failure.
pub fn fig6_rms_per_run(dir: &Path, name: &str, data: &Fig6Data) -> Result<FigureFiles> {
    if data.series.is_empty() {
        return Err(empty(name, "the list of series"));
    }
    for s in &data.series {
        if s.points.is_empty() {
            return Err(empty(name, &format!("series `{}`", s.learner)));
        }
        for &(run, v) in &s.points {
            check_finite(
                name,
                || format!("series `{}` at run {run}", s.learner),
                &[v],
            )?;
            if v < 0.0 {
                return Err(ExperimentError::FigureData {
                    figure: name.to_string(),
                    message: format!("series `{}` at run {run}: negative RMS {v}", s.learner),
                });
            }
        }
    }
    render(dir, name, (1200, 760), &Fig6(data))
}

struct Fig6<'a>(&'a Fig6Data);

impl Figure for Fig6<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError<DB>> {
        let d = self.0;
        let body = root.margin(12, 6, 8, 8).titled(
            &d.title,
            (FONT, TITLE_PX).into_font().style(FontStyle::Bold),
        )?;
        let entries: Vec<LegendEntry> = d
            .series
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let (color, marker) = learner_style(&s.learner, i);
                LegendEntry {
                    label: s.learner.clone(),
                    color,
                    swatch: Swatch::Line {
                        marker: Some(marker),
                        dashed: false,
                        width: 2,
                    },
                }
            })
            .collect();
        let rows = legend_rows(&body, &entries)?;
        let (legend, area) = body.split_vertically(LEGEND_ROW_PX * rows + 4);
        draw_legend(&legend, &entries)?;

        let pts = || d.series.iter().flat_map(|s| s.points.iter());
        let rmin = pts().map(|p| p.0).min().unwrap_or(1);
        let rmax = pts().map(|p| p.0).max().unwrap_or(1);
        let hi = pts().map(|p| p.1).fold(0.0_f64, f64::max);
        let hi = if hi > 0.0 { hi * 1.12 } else { 1.0 };
        let mut chart = ChartBuilder::on(&area)
            .margin(12)
            .margin_right(30)
            .x_label_area_size(48)
            .y_label_area_size(90)
            .build_cartesian_2d((rmin as f64 - 0.4)..(rmax as f64 + 0.4), 0.0..hi)?;
        chart
            .configure_mesh()
            .max_light_lines(1)
            .disable_x_mesh()
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(210, 210, 210))
            .x_labels((rmax - rmin + 2) as usize)
            .x_label_formatter(&integer_label)
            .y_labels(8)
            .x_desc("run")
            .y_desc("RMS lateral error [m]")
            .axis_desc_style((FONT, AXIS_PX))
            .label_style((FONT, TICK_PX))
            .draw()?;
        for (i, s) in d.series.iter().enumerate() {
            let (color, marker) = learner_style(&s.learner, i);
            chart.draw_series(LineSeries::new(
                s.points.iter().map(|&(r, v)| (r as f64, v)),
                color.stroke_width(2),
            ))?;
            for &(r, v) in &s.points {
                draw_marker(root, chart.backend_coord(&(r as f64, v)), marker, 6, color)?;
            }
        }
        Ok(())
    }
}
