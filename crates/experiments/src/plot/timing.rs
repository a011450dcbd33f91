//! The timing figure: the distribution of control-step times per QP backend and propagator, as
//! empirical CDFs on a log time axis, with the paper's reported step time marked.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::style::{
    AXIS_PX, FONT, LEGEND_ROW_PX, LegendEntry, NOTE_PX, Swatch, TICK_PX, TITLE_PX, draw_legend,
    legend_rows, sequence_color, text_style,
};
use super::{DrawError, Figure, FigureFiles, check_finite, empty, render};
use crate::error::{ExperimentError, Result};

/// One distribution of step times.
#[derive(Debug, Clone, PartialEq)]
pub struct TimingSeries {
    /// Legend label (e.g. `osqp, ekf`).
    pub label: String,
    /// Step times, ms (any order).
    pub step_ms: Vec<f64>,
}

/// Input of [`timing_figure`].
#[derive(Debug, Clone, PartialEq)]
pub struct TimingData {
    /// Title.
    pub title: String,
    /// One distribution per line.
    pub series: Vec<TimingSeries>,
    /// A reference time (ms) and its label, drawn as a dashed vertical line.
    pub reference_ms: Option<(f64, String)>,
}

/// Draws the step-time distributions to `dir/name.png` and `.svg`: for each series the fraction
/// of steps at most $t$ against $t$ (log axis), with the median and p99 in the legend.
///
/// # Errors
/// [`ExperimentError::FigureData`] for no series, an empty series, or a time that is not
/// positive and finite; [`ExperimentError::Plot`] / [`ExperimentError::Io`] on failure.
pub fn timing_figure(dir: &Path, name: &str, data: &TimingData) -> Result<FigureFiles> {
    if data.series.is_empty() {
        return Err(empty(name, "the list of series"));
    }
    for s in &data.series {
        if s.step_ms.is_empty() {
            return Err(empty(name, &format!("series `{}`", s.label)));
        }
        check_finite(name, || format!("series `{}`", s.label), &s.step_ms)?;
        if s.step_ms.iter().any(|t| *t <= 0.0) {
            return Err(ExperimentError::FigureData {
                figure: name.to_string(),
                message: format!("series `{}` has a step time ≤ 0", s.label),
            });
        }
    }
    let sorted: Vec<Vec<f64>> = data
        .series
        .iter()
        .map(|s| {
            let mut v = s.step_ms.clone();
            v.sort_by(f64::total_cmp);
            v
        })
        .collect();
    render(dir, name, (1200, 760), &Timing { data, sorted })
}

struct Timing<'a> {
    data: &'a TimingData,
    sorted: Vec<Vec<f64>>,
}

impl Figure for Timing<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError<DB>> {
        let d = self.data;
        let body = root.margin(12, 6, 8, 8).titled(
            &d.title,
            (FONT, TITLE_PX).into_font().style(FontStyle::Bold),
        )?;
        let entries: Vec<LegendEntry> = d
            .series
            .iter()
            .zip(&self.sorted)
            .enumerate()
            .map(|(i, (s, v))| LegendEntry {
                label: format!(
                    "{} (median {} ms, p99 {} ms)",
                    s.label,
                    fastslow_io::format_number(crate::aggregate::percentile(v, 0.5)),
                    fastslow_io::format_number(crate::aggregate::percentile(v, 0.99))
                ),
                color: sequence_color(i),
                swatch: Swatch::Line {
                    marker: None,
                    dashed: false,
                    width: 3,
                },
            })
            .collect();
        let rows = legend_rows(&body, &entries)?;
        let (legend, area) = body.split_vertically(LEGEND_ROW_PX * rows + 4);
        draw_legend(&legend, &entries)?;

        let mut lo = self
            .sorted
            .iter()
            .map(|v| v[0])
            .fold(f64::INFINITY, f64::min);
        let mut hi = self
            .sorted
            .iter()
            .map(|v| v[v.len() - 1])
            .fold(f64::NEG_INFINITY, f64::max);
        if let Some((r, _)) = &d.reference_ms {
            lo = lo.min(*r);
            hi = hi.max(*r);
        }
        let (xlo, xhi) = ((lo * 0.8).log10(), (hi * 1.25).log10());
        let mut chart = ChartBuilder::on(&area)
            .margin(12)
            .margin_right(30)
            .x_label_area_size(48)
            .y_label_area_size(90)
            .build_cartesian_2d(xlo..xhi, 0.0..1.02)?;
        let fmt = |x: &f64| fastslow_io::format_number(10f64.powf(*x));
        chart
            .configure_mesh()
            .max_light_lines(1)
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(210, 210, 210))
            .x_labels(10)
            .x_label_formatter(&fmt)
            .y_labels(6)
            .x_desc("control-step time [ms] (log scale)")
            .y_desc("fraction of steps ≤ time")
            .axis_desc_style((FONT, AXIS_PX))
            .label_style((FONT, TICK_PX))
            .draw()?;
        for (i, v) in self.sorted.iter().enumerate() {
            let n = v.len() as f64;
            chart.draw_series(LineSeries::new(
                v.iter()
                    .enumerate()
                    .map(|(k, t)| (t.log10(), (k + 1) as f64 / n)),
                sequence_color(i).stroke_width(3),
            ))?;
        }
        if let Some((r, label)) = &d.reference_ms {
            let x = r.log10();
            chart.draw_series(DashedLineSeries::new(
                [(x, 0.0), (x, 1.02)],
                10,
                6,
                BLACK.stroke_width(2),
            ))?;
            let (px, py) = chart.backend_coord(&(x, 0.5));
            root.draw(&Text::new(
                label.clone(),
                (px - 8, py),
                text_style(NOTE_PX).pos(Pos::new(HPos::Right, VPos::Center)),
            ))?;
        }
        Ok(())
    }
}
