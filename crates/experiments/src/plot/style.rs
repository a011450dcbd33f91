//! Shared look of all figures: colours, markers, fonts, the legend row and axis ranges.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::DrawError;

/// Font family registered in [`super::ensure_fonts`].
pub(crate) const FONT: &str = "sans-serif";
/// Title size (px).
pub(crate) const TITLE_PX: u32 = 28;
/// Axis description size (px).
pub(crate) const AXIS_PX: u32 = 20;
/// Tick label and legend size (px).
pub(crate) const TICK_PX: u32 = 17;
/// Small annotation size (px).
pub(crate) const NOTE_PX: u32 = 16;

/// Okabe-Ito colour-blind-safe palette (without yellow, which is unreadable on white).
const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(230, 159, 0),   // orange
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(86, 180, 233),  // sky blue
    RGBColor(0, 0, 0),       // black
];

/// Marker shapes, cycled per series so that series differ without colour too.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Marker {
    Circle,
    Triangle,
    Square,
    Diamond,
    Cross,
}

const MARKERS: [Marker; 5] = [
    Marker::Circle,
    Marker::Triangle,
    Marker::Square,
    Marker::Diamond,
    Marker::Cross,
];

/// Colour and marker of one learner, fixed by name for the known learners so that the same learner
/// looks the same in every figure, and cycled by index for other names.
pub(crate) fn learner_style(name: &str, index: usize) -> (RGBColor, Marker) {
    match name {
        "static" => (RGBColor(90, 90, 90), Marker::Square),
        "gp" => (RGBColor(90, 90, 90), Marker::Square),
        "longterm" => (PALETTE[0], Marker::Triangle),
        "fast" => (PALETTE[3], Marker::Diamond),
        "fastslow" => (PALETTE[1], Marker::Circle),
        _ => (
            PALETTE[index % PALETTE.len()],
            MARKERS[index % MARKERS.len()],
        ),
    }
}

/// Colour of the `index`-th item of a plain sequence (traverses, ...).
pub(crate) fn sequence_color(index: usize) -> RGBColor {
    PALETTE[index % PALETTE.len()]
}

/// Draws a marker centred on backend pixel `p` of `area` (absolute coordinates of the area).
pub(crate) fn draw_marker<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: (i32, i32),
    marker: Marker,
    size: i32,
    color: RGBColor,
) -> Result<(), DrawError<DB>> {
    let fill = color.filled();
    let edge = color.stroke_width(2);
    match marker {
        Marker::Circle => area.draw(&Circle::new(p, size, fill)),
        Marker::Triangle => area.draw(&Polygon::new(
            vec![
                (p.0, p.1 - size - 1),
                (p.0 - size - 1, p.1 + size),
                (p.0 + size + 1, p.1 + size),
            ],
            fill,
        )),
        Marker::Square => area.draw(&Rectangle::new(
            [
                (p.0 - size + 1, p.1 - size + 1),
                (p.0 + size - 1, p.1 + size - 1),
            ],
            fill,
        )),
        Marker::Diamond => area.draw(&Polygon::new(
            vec![
                (p.0, p.1 - size - 1),
                (p.0 + size + 1, p.1),
                (p.0, p.1 + size + 1),
                (p.0 - size - 1, p.1),
            ],
            fill,
        )),
        Marker::Cross => {
            area.draw(&PathElement::new(
                vec![(p.0 - size, p.1 - size), (p.0 + size, p.1 + size)],
                edge,
            ))?;
            area.draw(&PathElement::new(
                vec![(p.0 - size, p.1 + size), (p.0 + size, p.1 - size)],
                edge,
            ))
        }
    }
}

/// How a legend entry is drawn.
#[derive(Debug, Clone)]
pub(crate) enum Swatch {
    /// A line with an optional marker on it.
    Line {
        marker: Option<Marker>,
        dashed: bool,
        width: u32,
    },
    /// A filled, translucent box (a band).
    Band,
    /// A hollow circle (an annotation marker).
    Ring,
}

/// One legend entry.
#[derive(Debug, Clone)]
pub(crate) struct LegendEntry {
    pub label: String,
    pub color: RGBColor,
    pub swatch: Swatch,
}

/// Height (px) of a legend row, for splitting it off the drawing area.
pub(crate) const LEGEND_ROW_PX: u32 = 34;

/// Width (px) of a legend swatch and the gap between entries.
const SWATCH_W: i32 = 34;
const ENTRY_GAP: i32 = 28;

/// Legend rows (entry indices per row) and each entry's width (px).
type LegendLayout = (Vec<Vec<usize>>, Vec<i32>);

/// Splits the legend entries greedily into rows that fit `area`'s width; returns the rows (entry
/// indices) and each entry's width (px).
fn legend_layout<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[LegendEntry],
) -> Result<LegendLayout, DrawError<DB>> {
    let font = text_style(TICK_PX);
    let width = area.dim_in_pixel().0 as i32 - 20;
    let mut sizes = Vec::with_capacity(entries.len());
    for e in entries {
        let (w, _) = area.estimate_text_size(&e.label, &font)?;
        sizes.push(SWATCH_W + 8 + w as i32);
    }
    let mut rows: Vec<Vec<usize>> = vec![Vec::new()];
    let mut used = 0;
    for (i, &w) in sizes.iter().enumerate() {
        let row = rows.last_mut().expect("at least one row");
        if row.is_empty() {
            row.push(i);
            used = w;
        } else if used + ENTRY_GAP + w > width {
            rows.push(vec![i]);
            used = w;
        } else {
            row.push(i);
            used += ENTRY_GAP + w;
        }
    }
    Ok((rows, sizes))
}

/// Number of rows [`draw_legend`] needs on `area`.
pub(crate) fn legend_rows<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[LegendEntry],
) -> Result<u32, DrawError<DB>> {
    Ok(legend_layout(area, entries)?.0.len() as u32)
}

/// Draws the legend as centred rows across `area` (pixel coordinates of the area), wrapping when
/// the entries do not fit one row. Drawn outside the plotting area so it never hides data.
pub(crate) fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[LegendEntry],
) -> Result<(), DrawError<DB>> {
    let (rows, sizes) = legend_layout(area, entries)?;
    let width = area.dim_in_pixel().0 as i32;
    let style = text_style(TICK_PX).pos(Pos::new(HPos::Left, VPos::Center));
    for (r, row) in rows.iter().enumerate() {
        let total: i32 =
            row.iter().map(|&i| sizes[i]).sum::<i32>() + ENTRY_GAP * (row.len() as i32 - 1);
        let mut x = (width - total) / 2;
        let y = LEGEND_ROW_PX as i32 / 2 + r as i32 * LEGEND_ROW_PX as i32;
        for &i in row {
            let e = &entries[i];
            let (x0, x1) = (x, x + SWATCH_W);
            match e.swatch {
                Swatch::Line {
                    marker,
                    dashed,
                    width,
                } => {
                    let st = e.color.stroke_width(width);
                    if dashed {
                        area.draw(&plotters::element::DashedPathElement::new(
                            vec![(x0, y), (x1, y)],
                            6,
                            4,
                            st,
                        ))?;
                    } else {
                        area.draw(&PathElement::new(vec![(x0, y), (x1, y)], st))?;
                    }
                    if let Some(m) = marker {
                        draw_marker(area, ((x0 + x1) / 2, y), m, 5, e.color)?;
                    }
                }
                Swatch::Band => {
                    area.draw(&Rectangle::new(
                        [(x0, y - 8), (x1, y + 8)],
                        e.color.mix(0.25).filled(),
                    ))?;
                    area.draw(&PathElement::new(
                        vec![(x0, y), (x1, y)],
                        e.color.stroke_width(2),
                    ))?;
                }
                Swatch::Ring => {
                    area.draw(&Circle::new(((x0 + x1) / 2, y), 9, e.color.stroke_width(2)))?;
                }
            }
            area.draw(&Text::new(e.label.clone(), (x1 + 8, y), style.clone()))?;
            x += sizes[i] + ENTRY_GAP;
        }
    }
    Ok(())
}

/// A padded axis range covering `lo..hi`; a degenerate range is widened so the axis is usable.
pub(crate) fn padded(lo: f64, hi: f64, pad_frac: f64) -> (f64, f64) {
    if hi - lo <= 1e-12 {
        let w = if lo.abs() > 1e-12 {
            lo.abs() * 0.1
        } else {
            1.0
        };
        return (lo - w, hi + w);
    }
    let pad = (hi - lo) * pad_frac;
    (lo - pad, hi + pad)
}

/// Integer tick label for a run axis (empty for non-integer positions).
pub(crate) fn integer_label(x: &f64) -> String {
    if (x - x.round()).abs() < 1e-6 {
        format!("{}", x.round() as i64)
    } else {
        String::new()
    }
}

/// Text style of the figure font at `px` pixels.
pub(crate) fn text_style(px: u32) -> TextStyle<'static> {
    TextStyle::from((FONT, px).into_font())
}
