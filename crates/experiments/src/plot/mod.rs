//! Figures in the style of the paper's Figs. 4-7, written as PNG and SVG.
//!
//! Each figure function takes plain data structs (no table library), validates them (non-empty,
//! finite) and writes `NAME.png` and `NAME.svg` into a directory, each atomically (rendered to a
//! temporary file in the same directory, then renamed). Text uses DejaVu Sans embedded in the
//! binary and registered with plotters' `ab_glyph` backend, so no system font is needed.
//!
//! | function | paper | content |
//! |---|---|---|
//! | [`fig4_prediction`] | Fig. 4 | M-RMSE and M-RMSZ per run and learner, median with 25/75 bars, configuration bands |
//! | [`fig5_lateral_error`] | Fig. 5 | lateral error against vertex, mean ± 1 std per learner, disturbance marked |
//! | [`fig6_rms_per_run`] | Fig. 6 | RMS lateral error against run per learner |
//! | [`fig7_paths`] | Fig. 7 | reference path and traverses in the plane, largest error circled |
//! | [`calibration_figure`] | — | empirical against nominal risk of a `safety` scenario, diagonal drawn |
//! | [`risk_speed_figure`] | — | empirical risk against mean speed (the price of safety) |

mod calibration;
mod fig4;
mod fig5;
mod fig6;
mod fig7;
mod style;
mod sweep;
mod timing;

pub use calibration::{
    CalibrationData, CalibrationPoint, CalibrationSeries, calibration_figure, risk_speed_figure,
};
pub use fig4::{ConfigSpan, Fig4Data, Fig4Series, RunQuartiles, fig4_prediction};
pub use fig5::{Disturbance, Fig5Data, Fig5Series, VertexStat, fig5_lateral_error};
pub use fig6::{Fig6Data, Fig6Series, fig6_rms_per_run};
pub use fig7::{Fig7Data, PathPoint, Traverse, fig7_paths};
pub use sweep::{SweepData, SweepPoint, SweepSeries, sweep_figure};
pub use timing::{TimingData, TimingSeries, timing_figure};

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::atomic::{commit_temp, temp_path_for, write_atomic};
use crate::error::{ExperimentError, Result};

/// The two files a figure function wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FigureFiles {
    /// The raster image (`NAME.png`).
    pub png: PathBuf,
    /// The vector image (`NAME.svg`).
    pub svg: PathBuf,
}

/// Error type of drawing on backend `DB`.
pub(crate) type DrawError<DB> = DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>;

/// A figure that can draw itself on any plotters backend.
///
/// A trait rather than a closure because the same drawing code must run for two backend types.
pub(crate) trait Figure {
    /// Draws the whole figure on `root` (already filled white).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError<DB>>;
}

/// Registers the embedded DejaVu Sans as plotters' `sans-serif` family (once per process).
pub(crate) fn ensure_fonts(figure: &str) -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        let regular = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        )
        .is_ok();
        let bold =
            plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold())
                .is_ok();
        regular && bold
    });
    if ok {
        Ok(())
    } else {
        Err(ExperimentError::Plot {
            figure: figure.to_string(),
            message: "the embedded DejaVu Sans font could not be registered".into(),
        })
    }
}

/// Renders `fig` to `dir/name.png` and `dir/name.svg`, each atomically.
pub(crate) fn render(
    dir: &Path,
    name: &str,
    size: (u32, u32),
    fig: &impl Figure,
) -> Result<FigureFiles> {
    ensure_fonts(name)?;
    std::fs::create_dir_all(dir)
        .map_err(|e| ExperimentError::io("cannot create directory", dir, e))?;
    let plot_err = |message: String| ExperimentError::Plot {
        figure: name.to_string(),
        message,
    };

    // SVG: render into memory, then one atomic write.
    let svg_path = dir.join(format!("{name}.svg"));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(e.to_string()))?;
        fig.draw(&root).map_err(|e| plot_err(e.to_string()))?;
        root.present().map_err(|e| plot_err(e.to_string()))?;
    }
    write_atomic(&svg_path, svg.as_bytes())?;

    // PNG: the encoder writes a path itself, so render to a temporary `.png` beside the target.
    let png_path = dir.join(format!("{name}.png"));
    let temp = temp_path_for(&png_path);
    let drawn = (|| -> std::result::Result<(), String> {
        let root = BitMapBackend::new(&temp, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        fig.draw(&root).map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())
    })();
    if let Err(message) = drawn {
        let _ = std::fs::remove_file(&temp);
        return Err(plot_err(message));
    }
    commit_temp(&temp, &png_path)?;
    Ok(FigureFiles {
        png: png_path,
        svg: svg_path,
    })
}

/// Checks that every value is finite, naming the figure and what is not.
pub(crate) fn check_finite(figure: &str, what: impl Fn() -> String, values: &[f64]) -> Result<()> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(ExperimentError::FigureData {
            figure: figure.to_string(),
            message: format!("{} contains a non-finite value", what()),
        })
    }
}

/// Error for empty inputs.
pub(crate) fn empty(figure: &str, what: &str) -> ExperimentError {
    ExperimentError::FigureData {
        figure: figure.to_string(),
        message: format!("{what} is empty: nothing to draw"),
    }
}

#[cfg(test)]
pub(crate) mod tests;
