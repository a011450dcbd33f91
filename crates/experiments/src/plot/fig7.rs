//! Fig. 7 style: the reference path and the driven traverses in the plane, equal aspect.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::style::{
    AXIS_PX, FONT, LEGEND_ROW_PX, LegendEntry, NOTE_PX, Swatch, TICK_PX, TITLE_PX, draw_legend,
    legend_rows, sequence_color, text_style,
};
use super::{DrawError, Figure, FigureFiles, check_finite, empty, render};
use crate::error::Result;

/// One driven pose with its lateral (contouring) error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint {
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Lateral error at this point (m) (signed or absolute; its magnitude is used).
    pub lateral_error: f64,
}

/// One traverse of the course.
#[derive(Debug, Clone, PartialEq)]
pub struct Traverse {
    /// Legend label, e.g. `traverse 3`.
    pub label: String,
    /// Driven positions in time order.
    pub points: Vec<PathPoint>,
}

/// Input of [`fig7_paths`].
#[derive(Debug, Clone, PartialEq)]
pub struct Fig7Data {
    /// Figure title.
    pub title: String,
    /// Reference path vertices `(x, y)` (m) in driving order.
    pub reference: Vec<(f64, f64)>,
    /// The traverses.
    pub traverses: Vec<Traverse>,
}

/// Draws a Fig. 7 style figure to `dir/name.png` and `dir/name.svg`: the reference path (grey,
/// with arrows for the direction of travel and a start marker) and every traverse, with equal
/// scales on x and y; the point with the largest |lateral error| over all traverses is circled and
/// annotated with its value.
///
/// # Errors
/// [`ExperimentError::FigureData`](crate::ExperimentError::FigureData) when the reference has fewer
/// than two vertices, there is no traverse, a traverse is empty or a value is not finite;
/// [`ExperimentError::Plot`](crate::ExperimentError::Plot) /
/// [`ExperimentError::Io`](crate::ExperimentError::Io) on drawing or writing failure.
pub fn fig7_paths(dir: &Path, name: &str, data: &Fig7Data) -> Result<FigureFiles> {
    if data.reference.len() < 2 {
        return Err(empty(
            name,
            "the reference path (needs at least two vertices)",
        ));
    }
    for (i, &(x, y)) in data.reference.iter().enumerate() {
        check_finite(name, || format!("reference vertex {i}"), &[x, y])?;
    }
    if data.traverses.is_empty() {
        return Err(empty(name, "the list of traverses"));
    }
    for t in &data.traverses {
        if t.points.is_empty() {
            return Err(empty(name, &format!("traverse `{}`", t.label)));
        }
        for (i, p) in t.points.iter().enumerate() {
            check_finite(
                name,
                || format!("traverse `{}` at point {i}", t.label),
                &[p.x, p.y, p.lateral_error],
            )?;
        }
    }
    // Canvas height follows the course's aspect ratio so equal axis scales waste little space.
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in &data.reference {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let aspect = ((y1 - y0).max(1.0) / (x1 - x0).max(1.0)).clamp(0.3, 1.3);
    let height = (1160.0 * aspect + 220.0).round() as u32;
    render(dir, name, (1300, height), &Fig7(data))
}

struct Fig7<'a>(&'a Fig7Data);

const REFERENCE: RGBColor = RGBColor(150, 150, 150);
const HIGHLIGHT: RGBColor = RGBColor(0, 70, 200);

impl Figure for Fig7<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError<DB>> {
        let d = self.0;
        let body = root.margin(12, 6, 8, 8).titled(
            &d.title,
            (FONT, TITLE_PX).into_font().style(FontStyle::Bold),
        )?;

        // Largest |lateral error| over all traverses.
        let mut worst = (0usize, d.traverses[0].points[0]);
        for (ti, t) in d.traverses.iter().enumerate() {
            for p in &t.points {
                if p.lateral_error.abs() > worst.1.lateral_error.abs() {
                    worst = (ti, *p);
                }
            }
        }

        let mut entries = vec![LegendEntry {
            label: "reference path (arrows: direction)".into(),
            color: REFERENCE,
            swatch: Swatch::Line {
                marker: None,
                dashed: false,
                width: 6,
            },
        }];
        for (i, t) in d.traverses.iter().enumerate() {
            entries.push(LegendEntry {
                label: t.label.clone(),
                color: sequence_color(i),
                swatch: Swatch::Line {
                    marker: None,
                    dashed: false,
                    width: 2,
                },
            });
        }
        entries.push(LegendEntry {
            label: "largest lateral error".into(),
            color: HIGHLIGHT,
            swatch: Swatch::Ring,
        });
        let rows = legend_rows(&body, &entries)?;
        let (legend, area) = body.split_vertically(LEGEND_ROW_PX * rows + 4);
        draw_legend(&legend, &entries)?;

        // Data bounding box.
        let all = d.reference.iter().copied().chain(
            d.traverses
                .iter()
                .flat_map(|t| t.points.iter().map(|p| (p.x, p.y))),
        );
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for (x, y) in all {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        let pad = 0.05 * (x1 - x0).max(y1 - y0).max(1.0);
        let (x0, x1, y0, y1) = (x0 - pad, x1 + pad, y0 - pad, y1 + pad);

        // Equal aspect: measure the plotting area once, then widen the shorter range so one metre
        // has the same number of pixels on both axes.
        let builder = |xr: std::ops::Range<f64>, yr: std::ops::Range<f64>| {
            ChartBuilder::on(&area)
                .margin(14)
                .margin_right(30)
                .x_label_area_size(48)
                .y_label_area_size(80)
                .build_cartesian_2d(xr, yr)
        };
        let probe = builder(x0..x1, y0..y1)?;
        let (pw, ph) = probe.plotting_area().dim_in_pixel();
        drop(probe);
        let scale = (pw as f64 / (x1 - x0)).min(ph as f64 / (y1 - y0));
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let (hw, hh) = (pw as f64 / scale / 2.0, ph as f64 / scale / 2.0);
        let mut chart = builder((cx - hw)..(cx + hw), (cy - hh)..(cy + hh))?;
        let span = 2.0 * hw.max(hh);
        chart
            .configure_mesh()
            .max_light_lines(1)
            .light_line_style(RGBColor(238, 238, 238))
            .bold_line_style(RGBColor(215, 215, 215))
            .x_label_formatter(&|v| metres(*v, span))
            .y_label_formatter(&|v| metres(*v, span))
            .x_desc("x [m]")
            .y_desc("y [m]")
            .axis_desc_style((FONT, AXIS_PX))
            .label_style((FONT, TICK_PX))
            .draw()?;

        chart.draw_series(LineSeries::new(
            d.reference.iter().copied(),
            REFERENCE.mix(0.55).stroke_width(9),
        ))?;
        for (i, t) in d.traverses.iter().enumerate() {
            chart.draw_series(LineSeries::new(
                t.points.iter().map(|p| (p.x, p.y)),
                sequence_color(i).stroke_width(2),
            ))?;
        }

        // Direction arrows at four places along the reference, and the start.
        let n = d.reference.len();
        for k in [1, 3, 5, 7] {
            let i = (k * (n - 1) / 8).min(n - 2);
            let a = chart.backend_coord(&d.reference[i]);
            let b = chart.backend_coord(&d.reference[i + 1]);
            let (dx, dy) = ((b.0 - a.0) as f64, (b.1 - a.1) as f64);
            let len = (dx * dx + dy * dy).sqrt();
            if len < 1e-9 {
                continue;
            }
            let (ux, uy) = (dx / len, dy / len);
            let tip = (a.0 as f64 + ux * 9.0, a.1 as f64 + uy * 9.0);
            let back = (tip.0 - ux * 20.0, tip.1 - uy * 20.0);
            let p = |x: f64, y: f64| (x.round() as i32, y.round() as i32);
            root.draw(&Polygon::new(
                vec![
                    p(tip.0, tip.1),
                    p(back.0 - uy * 9.0, back.1 + ux * 9.0),
                    p(back.0 + uy * 9.0, back.1 - ux * 9.0),
                ],
                BLACK.filled(),
            ))?;
        }
        let s = chart.backend_coord(&d.reference[0]);
        root.draw(&Circle::new(s, 7, BLACK.filled()))?;
        root.draw(&Text::new(
            "start",
            (s.0 + 10, s.1 + 6),
            text_style(NOTE_PX).pos(Pos::new(HPos::Left, VPos::Top)),
        ))?;

        // Mark the end of an open path (a closed one ends where it starts).
        let (first, last) = (d.reference[0], d.reference[n - 1]);
        if ((first.0 - last.0).powi(2) + (first.1 - last.1).powi(2)).sqrt() > 1.0 {
            let e = chart.backend_coord(&last);
            root.draw(&Rectangle::new(
                [(e.0 - 6, e.1 - 6), (e.0 + 6, e.1 + 6)],
                BLACK.filled(),
            ))?;
            root.draw(&Text::new(
                "end",
                (e.0 + 10, e.1 + 6),
                text_style(NOTE_PX).pos(Pos::new(HPos::Left, VPos::Top)),
            ))?;
        }

        // Circle the worst point and annotate it, placing the text towards the plot centre so it
        // stays inside the plotting area.
        let (ti, wp) = worst;
        let c = chart.backend_coord(&(wp.x, wp.y));
        root.draw(&Circle::new(c, 24, HIGHLIGHT.stroke_width(3)))?;
        let centre = chart.backend_coord(&(cx, cy));
        let dir_x = if c.0 <= centre.0 { 1 } else { -1 };
        let dir_y = if c.1 <= centre.1 { 1 } else { -1 };
        let anchor = (c.0 + dir_x * 70, c.1 + dir_y * 60);
        root.draw(&PathElement::new(
            vec![(c.0 + dir_x * 17, c.1 + dir_y * 17), anchor],
            HIGHLIGHT.stroke_width(2),
        ))?;
        let text = format!(
            "max lateral error {:.2} m ({})",
            wp.lateral_error.abs(),
            d.traverses[ti].label
        );
        let font = text_style(AXIS_PX).color(&HIGHLIGHT);
        let (tw, th) = root.estimate_text_size(&text, &font)?;
        let hpos = if dir_x > 0 { HPos::Left } else { HPos::Right };
        let vpos = if dir_y > 0 { VPos::Top } else { VPos::Bottom };
        let tx = anchor.0 + dir_x * 4;
        let (bx0, bx1) = if dir_x > 0 {
            (tx - 3, tx + tw as i32 + 3)
        } else {
            (tx - tw as i32 - 3, tx + 3)
        };
        let (by0, by1) = if dir_y > 0 {
            (anchor.1 - 2, anchor.1 + th as i32 + 4)
        } else {
            (anchor.1 - th as i32 - 4, anchor.1 + 2)
        };
        root.draw(&Rectangle::new(
            [(bx0, by0), (bx1, by1)],
            WHITE.mix(0.85).filled(),
        ))?;
        root.draw(&Text::new(
            text,
            (tx, anchor.1),
            font.pos(Pos::new(hpos, vpos)),
        ))?;
        Ok(())
    }
}

/// Tick label in metres: no decimals on courses wider than 20 m, one decimal otherwise.
fn metres(v: f64, span: f64) -> String {
    if span > 20.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.1}")
    }
}
