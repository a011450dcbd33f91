//! Fig. 5 style: lateral error along the path, mean ± 1 std over runs, per learner.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::style::{
    AXIS_PX, FONT, LEGEND_ROW_PX, LegendEntry, NOTE_PX, Swatch, TICK_PX, TITLE_PX, draw_legend,
    integer_label, learner_style, legend_rows, padded, text_style,
};
use super::{DrawError, Figure, FigureFiles, check_finite, empty, render};
use crate::error::{ExperimentError, Result};

/// Mean and standard deviation over runs of the lateral error at one vertex.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VertexStat {
    /// Path vertex (the x axis).
    pub vertex: u32,
    /// Mean lateral error over runs (m).
    pub mean: f64,
    /// Standard deviation over runs (m) (≥ 0).
    pub std: f64,
}

impl From<(u32, f64, f64)> for VertexStat {
    /// From `(vertex, mean, std)`.
    fn from((vertex, mean, std): (u32, f64, f64)) -> Self {
        Self { vertex, mean, std }
    }
}

/// One learner's lateral-error profile.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig5Series {
    /// Learner name (legend).
    pub learner: String,
    /// One entry per vertex, in increasing vertex order.
    pub points: Vec<VertexStat>,
}

/// Where the disturbance starts, drawn as a vertical line with a label.
#[derive(Debug, Clone, PartialEq)]
pub struct Disturbance {
    /// First disturbed vertex.
    pub vertex: u32,
    /// Label, e.g. `turn-rate commands × 0.5 from here`.
    pub label: String,
}

/// Input of [`fig5_lateral_error`].
#[derive(Debug, Clone, PartialEq)]
pub struct Fig5Data {
    /// Figure title.
    pub title: String,
    /// One series per learner.
    pub series: Vec<Fig5Series>,
    /// The disturbance onset, if any.
    pub disturbance: Option<Disturbance>,
}

/// Draws a Fig. 5 style figure to `dir/name.png` and `dir/name.svg`: for each learner the mean
/// lateral error (m) against vertex as a line and a translucent ±1 std band.
///
/// # Errors
/// [`ExperimentError::FigureData`] when there is no series, a series is empty, a value is not
/// finite or a std is negative; [`ExperimentError::Plot`] / [`ExperimentError::Io`] on drawing or
/// writing failure.
pub fn fig5_lateral_error(dir: &Path, name: &str, data: &Fig5Data) -> Result<FigureFiles> {
    if data.series.is_empty() {
        return Err(empty(name, "the list of series"));
    }
    for s in &data.series {
        if s.points.is_empty() {
            return Err(empty(name, &format!("series `{}`", s.learner)));
        }
        for p in &s.points {
            check_finite(
                name,
                || format!("series `{}` at vertex {}", s.learner, p.vertex),
                &[p.mean, p.std],
            )?;
            if p.std < 0.0 {
                return Err(ExperimentError::FigureData {
                    figure: name.to_string(),
                    message: format!(
                        "series `{}` at vertex {}: negative std {}",
                        s.learner, p.vertex, p.std
                    ),
                });
            }
        }
    }
    render(dir, name, (1500, 760), &Fig5(data))
}

struct Fig5<'a>(&'a Fig5Data);

impl Figure for Fig5<'_> {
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
            .map(|(i, s)| LegendEntry {
                label: s.learner.clone(),
                color: learner_style(&s.learner, i).0,
                swatch: Swatch::Line {
                    marker: None,
                    dashed: false,
                    width: 3,
                },
            })
            .collect();
        entries.push(LegendEntry {
            label: "shaded: ±1 std over runs".into(),
            color: RGBColor(90, 90, 90),
            swatch: Swatch::Band,
        });
        let rows = legend_rows(&body, &entries)?;
        let (legend, area) = body.split_vertically(LEGEND_ROW_PX * rows + 4);
        draw_legend(&legend, &entries)?;

        let pts = || d.series.iter().flat_map(|s| s.points.iter());
        let vmin = pts().map(|p| p.vertex).min().unwrap_or(0) as f64;
        let vmax = pts().map(|p| p.vertex).max().unwrap_or(1) as f64;
        let lo = pts().map(|p| p.mean - p.std).fold(0.0_f64, f64::min);
        let hi = pts().map(|p| p.mean + p.std).fold(0.0_f64, f64::max);
        let (ylo, yhi) = padded(lo, hi, 0.06);
        let mut chart = ChartBuilder::on(&area)
            .margin(12)
            .margin_right(30)
            .x_label_area_size(48)
            .y_label_area_size(90)
            .build_cartesian_2d(vmin..vmax.max(vmin + 1.0), ylo..yhi)?;
        chart
            .configure_mesh()
            .max_light_lines(1)
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(210, 210, 210))
            .x_labels(12)
            .x_label_formatter(&integer_label)
            .y_labels(8)
            .x_desc("path vertex")
            .y_desc("lateral error [m]")
            .axis_desc_style((FONT, AXIS_PX))
            .label_style((FONT, TICK_PX))
            .draw()?;

        // Bands first so every mean line is drawn on top of every band.
        for (i, s) in d.series.iter().enumerate() {
            let color = learner_style(&s.learner, i).0;
            let mut poly: Vec<(f64, f64)> = s
                .points
                .iter()
                .map(|p| (p.vertex as f64, p.mean + p.std))
                .collect();
            poly.extend(
                s.points
                    .iter()
                    .rev()
                    .map(|p| (p.vertex as f64, p.mean - p.std)),
            );
            chart.draw_series(std::iter::once(Polygon::new(
                poly,
                color.mix(0.16).filled(),
            )))?;
        }
        for (i, s) in d.series.iter().enumerate() {
            let color = learner_style(&s.learner, i).0;
            chart.draw_series(LineSeries::new(
                s.points.iter().map(|p| (p.vertex as f64, p.mean)),
                color.stroke_width(3),
            ))?;
        }
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(vmin, 0.0), (vmax, 0.0)],
            RGBColor(120, 120, 120).stroke_width(1),
        )))?;

        if let Some(dist) = &d.disturbance {
            let x = dist.vertex as f64;
            chart.draw_series(DashedLineSeries::new(
                [(x, ylo), (x, yhi)],
                10,
                6,
                BLACK.stroke_width(2),
            ))?;
            let (px, py) = chart.backend_coord(&(x, yhi));
            let style = text_style(NOTE_PX);
            let (tw, th) = root.estimate_text_size(&dist.label, &style)?;
            root.draw(&Rectangle::new(
                [(px + 4, py + 4), (px + 12 + tw as i32, py + 12 + th as i32)],
                WHITE.mix(0.9).filled(),
            ))?;
            root.draw(&Text::new(
                dist.label.clone(),
                (px + 8, py + 8),
                text_style(NOTE_PX).pos(Pos::new(HPos::Left, VPos::Top)),
            ))?;
        }
        Ok(())
    }
}
