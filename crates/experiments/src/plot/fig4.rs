//! Fig. 4 style: multi-step prediction quality per run and learner, with configuration bands.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::style::{
    AXIS_PX, FONT, LEGEND_ROW_PX, LegendEntry, NOTE_PX, Swatch, TICK_PX, TITLE_PX, draw_legend,
    draw_marker, integer_label, learner_style, legend_rows, text_style,
};
use super::{DrawError, Figure, FigureFiles, check_finite, empty, render};
use crate::error::{ExperimentError, Result};

/// Median and 25th/75th percentiles of a per-run metric.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunQuartiles {
    /// Run number (1-based, the x axis).
    pub run: u32,
    /// 25th percentile.
    pub q25: f64,
    /// Median (the marker).
    pub median: f64,
    /// 75th percentile.
    pub q75: f64,
}

impl From<(u32, f64, f64, f64)> for RunQuartiles {
    /// From `(run, q25, median, q75)`.
    fn from((run, q25, median, q75): (u32, f64, f64, f64)) -> Self {
        Self {
            run,
            q25,
            median,
            q75,
        }
    }
}

/// One learner's per-run quartiles of one metric.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig4Series {
    /// Learner name, shown in the legend (known names get fixed colours).
    pub learner: String,
    /// One entry per run.
    pub points: Vec<RunQuartiles>,
}

/// A range of runs driven in one operating configuration, drawn as a shaded, labelled band.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigSpan {
    /// Configuration name, e.g. `Loaded & Understeer`.
    pub name: String,
    /// First run of the span (inclusive).
    pub first_run: u32,
    /// Last run of the span (inclusive).
    pub last_run: u32,
}

impl ConfigSpan {
    /// Collapses a per-run configuration list (`configs[i]` is run `i + 1`) into spans of
    /// consecutive runs with the same name.
    pub fn from_sequence<S: AsRef<str>>(configs: &[S]) -> Vec<ConfigSpan> {
        let mut spans: Vec<ConfigSpan> = Vec::new();
        for (i, c) in configs.iter().enumerate() {
            let run = i as u32 + 1;
            match spans.last_mut() {
                Some(s) if s.name == c.as_ref() => s.last_run = run,
                _ => spans.push(ConfigSpan {
                    name: c.as_ref().to_string(),
                    first_run: run,
                    last_run: run,
                }),
            }
        }
        spans
    }
}

/// Input of [`fig4_prediction`].
#[derive(Debug, Clone, PartialEq)]
pub struct Fig4Data {
    /// Figure title.
    pub title: String,
    /// M-RMSE per learner (rad/s) (top panel).
    pub rmse: Vec<Fig4Series>,
    /// M-RMSZ per learner (−) (bottom panel, dashed reference line at 1).
    pub rmsz: Vec<Fig4Series>,
    /// Configuration bands; may be empty.
    pub spans: Vec<ConfigSpan>,
    /// Unit of the M-RMSE axis, e.g. `rad/s` for the rotational dynamics.
    pub rmse_unit: String,
}

/// Draws a Fig. 4 style figure to `dir/name.png` and `dir/name.svg`.
///
/// Two panels share the run axis: M-RMSE (top) and M-RMSZ (bottom, with a dashed line at 1.0:
/// below it the predicted variance is conservative). Each learner is a median marker with a
/// 25th-75th percentile bar, offset slightly along x so learners do not overlap; configurations
/// are shaded background bands labelled above the top panel.
///
/// # Errors
/// [`ExperimentError::FigureData`] when there is no series, a series has no points, a value is not
/// finite, or quartiles are out of order; [`ExperimentError::Plot`] / [`ExperimentError::Io`] when
/// drawing or writing fails.
pub fn fig4_prediction(dir: &Path, name: &str, data: &Fig4Data) -> Result<FigureFiles> {
    validate(name, data)?;
    render(dir, name, (1500, 1050), &Fig4(data))
}

fn validate(name: &str, data: &Fig4Data) -> Result<()> {
    if data.rmse.is_empty() && data.rmsz.is_empty() {
        return Err(empty(name, "the list of series"));
    }
    for (metric, list) in [("M-RMSE", &data.rmse), ("M-RMSZ", &data.rmsz)] {
        for s in list {
            if s.points.is_empty() {
                return Err(empty(name, &format!("{metric} series `{}`", s.learner)));
            }
            for p in &s.points {
                check_finite(
                    name,
                    || format!("{metric} series `{}` at run {}", s.learner, p.run),
                    &[p.q25, p.median, p.q75],
                )?;
                if !(p.q25 <= p.median && p.median <= p.q75) {
                    return Err(ExperimentError::FigureData {
                        figure: name.to_string(),
                        message: format!(
                            "{metric} series `{}` at run {}: need q25 <= median <= q75, got {} / {} / {}",
                            s.learner, p.run, p.q25, p.median, p.q75
                        ),
                    });
                }
            }
        }
    }
    for s in &data.spans {
        if s.first_run > s.last_run {
            return Err(ExperimentError::FigureData {
                figure: name.to_string(),
                message: format!(
                    "configuration span `{}` starts at run {} after its end {}",
                    s.name, s.first_run, s.last_run
                ),
            });
        }
    }
    Ok(())
}

struct Fig4<'a>(&'a Fig4Data);

/// Pastel band colours; one per distinct configuration name, in order of first appearance.
const BANDS: [RGBColor; 6] = [
    RGBColor(238, 238, 238),
    RGBColor(253, 228, 196),
    RGBColor(214, 234, 248),
    RGBColor(220, 240, 220),
    RGBColor(240, 222, 240),
    RGBColor(250, 245, 200),
];

impl Figure for Fig4<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError<DB>> {
        let d = self.0;
        let body = root.margin(12, 6, 8, 8).titled(
            &d.title,
            (FONT, TITLE_PX).into_font().style(FontStyle::Bold),
        )?;

        // Learner names in first-appearance order across both panels.
        let mut learners: Vec<String> = Vec::new();
        for s in d.rmse.iter().chain(&d.rmsz) {
            if !learners.contains(&s.learner) {
                learners.push(s.learner.clone());
            }
        }
        let mut entries: Vec<LegendEntry> = learners
            .iter()
            .enumerate()
            .map(|(i, l)| {
                let (color, marker) = learner_style(l, i);
                LegendEntry {
                    label: l.clone(),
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
            label: "M-RMSZ = 1: predicted σ matches the error".into(),
            color: BLACK,
            swatch: Swatch::Line {
                marker: None,
                dashed: true,
                width: 2,
            },
        });
        entries.push(LegendEntry {
            label: "marker: median, bar: 25th-75th percentile".into(),
            color: RGBColor(60, 60, 60),
            swatch: Swatch::Line {
                marker: None,
                dashed: false,
                width: 2,
            },
        });
        let rows = legend_rows(&body, &entries)?;
        let (legend, panels) = body.split_vertically(LEGEND_ROW_PX * rows + 4);
        draw_legend(&legend, &entries)?;

        // Run axis shared by both panels.
        let runs = d
            .rmse
            .iter()
            .chain(&d.rmsz)
            .flat_map(|s| s.points.iter().map(|p| p.run))
            .chain(d.spans.iter().flat_map(|s| [s.first_run, s.last_run]));
        let (mut rmin, mut rmax) = (u32::MAX, 0);
        for r in runs {
            rmin = rmin.min(r);
            rmax = rmax.max(r);
        }
        let x_range = (rmin as f64 - 0.6)..(rmax as f64 + 0.6);

        let mut band_names: Vec<&str> = Vec::new();
        for s in &d.spans {
            if !band_names.contains(&s.name.as_str()) {
                band_names.push(&s.name);
            }
        }
        let band_color = |n: &str| {
            let i = band_names.iter().position(|b| *b == n).unwrap_or(0);
            BANDS[i % BANDS.len()]
        };

        let (h, _) = (panels.dim_in_pixel().1, ());
        let label_strip = if d.spans.is_empty() { 0 } else { 56 };
        let (top, bottom) = panels.split_vertically((h + label_strip) / 2);
        let panels = [
            (
                top,
                &d.rmse,
                format!("M-RMSE [{}]", d.rmse_unit),
                false,
                label_strip,
            ),
            (bottom, &d.rmsz, "M-RMSZ [−]".to_string(), true, 0),
        ];
        let n_learners = learners.len().max(1);
        let step = (0.6 / n_learners as f64).min(0.16);
        for (area, series, y_desc, is_z, top_strip) in panels {
            let mut hi = series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.q75))
                .fold(0.0_f64, f64::max);
            let lo = series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.q25))
                .fold(0.0_f64, f64::min);
            if is_z {
                hi = hi.max(1.0);
            }
            if hi <= lo {
                hi = lo + 1.0;
            }
            let y_range = lo..(hi + (hi - lo) * 0.08);
            let mut chart = ChartBuilder::on(&area)
                .margin_left(10)
                .margin_right(25)
                .margin_top(8 + top_strip)
                .margin_bottom(8)
                .x_label_area_size(48)
                .y_label_area_size(90)
                .build_cartesian_2d(x_range.clone(), y_range.clone())?;

            // Configuration bands behind everything.
            for s in &d.spans {
                chart.draw_series(std::iter::once(Rectangle::new(
                    [
                        (s.first_run as f64 - 0.5, y_range.start),
                        (s.last_run as f64 + 0.5, y_range.end),
                    ],
                    band_color(&s.name).filled(),
                )))?;
            }
            chart
                .configure_mesh()
                .max_light_lines(1)
                .disable_x_mesh()
                .light_line_style(RGBColor(225, 225, 225))
                .bold_line_style(RGBColor(205, 205, 205))
                .x_labels((rmax - rmin + 2) as usize)
                .x_label_formatter(&integer_label)
                .y_labels(8)
                .x_desc("run")
                .y_desc(y_desc)
                .axis_desc_style((FONT, AXIS_PX))
                .label_style((FONT, TICK_PX))
                .draw()?;

            if is_z {
                chart.draw_series(DashedLineSeries::new(
                    [(x_range.start, 1.0), (x_range.end, 1.0)],
                    10,
                    6,
                    BLACK.stroke_width(2),
                ))?;
            }

            for s in series.iter() {
                let li = learners.iter().position(|l| *l == s.learner).unwrap_or(0);
                let (color, marker) = learner_style(&s.learner, li);
                let dx = (li as f64 - (n_learners as f64 - 1.0) / 2.0) * step;
                for p in &s.points {
                    let x = p.run as f64 + dx;
                    let a = chart.backend_coord(&(x, p.q25));
                    let b = chart.backend_coord(&(x, p.q75));
                    let st = color.stroke_width(2);
                    root.draw(&PathElement::new(vec![a, b], st))?;
                    root.draw(&PathElement::new(vec![(a.0 - 4, a.1), (a.0 + 4, a.1)], st))?;
                    root.draw(&PathElement::new(vec![(b.0 - 4, b.1), (b.0 + 4, b.1)], st))?;
                    let m = chart.backend_coord(&(x, p.median));
                    draw_marker(root, m, marker, 5, color)?;
                }
            }

            // Band labels in the strip above the top panel, staggered in two rows when a label is
            // wider than its band would allow. When even two rows cannot hold them without
            // overlap (many short spans), draw a colour key of the configurations instead.
            if top_strip > 0 {
                let font = text_style(NOTE_PX);
                let mut placed = Vec::with_capacity(d.spans.len());
                let mut row_right = [i32::MIN; 2];
                let mut fits = true;
                for s in &d.spans {
                    let (l, top_px) = chart.backend_coord(&(s.first_run as f64 - 0.5, y_range.end));
                    let (r, _) = chart.backend_coord(&(s.last_run as f64 + 0.5, y_range.end));
                    let (tw, _) = root.estimate_text_size(&s.name, &font)?;
                    let cx = (l + r) / 2;
                    let half = tw as i32 / 2 + 3;
                    let Some(row) = (0..2).find(|&k| cx - half > row_right[k] + 4) else {
                        fits = false;
                        break;
                    };
                    row_right[row] = cx + half;
                    placed.push((s, cx, top_px, half, row));
                }
                if fits {
                    for (s, cx, top_px, half, row) in placed {
                        let y = top_px - 6 - row as i32 * 24;
                        // Tick linking the label to its band.
                        root.draw(&PathElement::new(
                            vec![(cx, y + 2), (cx, top_px)],
                            RGBColor(150, 150, 150).stroke_width(1),
                        ))?;
                        root.draw(&Rectangle::new(
                            [(cx - half, y - 19), (cx + half, y + 1)],
                            band_color(&s.name).filled(),
                        ))?;
                        root.draw(&Text::new(
                            s.name.clone(),
                            (cx, y),
                            font.clone().pos(Pos::new(HPos::Center, VPos::Bottom)),
                        ))?;
                    }
                } else {
                    let (_, top_px) = chart.backend_coord(&(x_range.start, y_range.end));
                    let (left, _) = chart.backend_coord(&(x_range.start, y_range.end));
                    let (right, _) = chart.backend_coord(&(x_range.end, y_range.end));
                    let key_font = font.clone().pos(Pos::new(HPos::Left, VPos::Center));
                    let mut widths = Vec::with_capacity(band_names.len());
                    for n in &band_names {
                        widths.push(26 + root.estimate_text_size(n, &font)?.0 as i32);
                    }
                    let intro = "background colour = configuration:";
                    let intro_w = root.estimate_text_size(intro, &font)?.0 as i32;
                    let total: i32 =
                        intro_w + widths.iter().sum::<i32>() + 24 * widths.len() as i32;
                    let mut x = left + ((right - left) - total).max(0) / 2;
                    let y = top_px - 18;
                    root.draw(&Text::new(intro, (x, y), key_font.clone()))?;
                    x += intro_w + 24;
                    for (n, w) in band_names.iter().zip(&widths) {
                        root.draw(&Rectangle::new(
                            [(x, y - 8), (x + 18, y + 8)],
                            band_color(n).filled(),
                        ))?;
                        root.draw(&Rectangle::new(
                            [(x, y - 8), (x + 18, y + 8)],
                            RGBColor(150, 150, 150).stroke_width(1),
                        ))?;
                        root.draw(&Text::new(n.to_string(), (x + 24, y), key_font.clone()))?;
                        x += w + 24;
                    }
                }
            }
        }
        Ok(())
    }
}
