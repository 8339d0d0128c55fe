//! Figures of one run, after the paper's Figures 2, 3 and 4 (Theodore &
//! Ghosal, "Robust Control of Multilink Flexible Manipulators", section 5),
//! plus the joint torques.
//!
//! [`tracking_figures`] turns the per-period [`PeriodRecord`]s of a run into four
//! figures of [`FIGURE_SIZE`], each written as PNG and SVG:
//!
//! | file stem         | panels                                                          |
//! |-------------------|-----------------------------------------------------------------|
//! | `fig2_trajectory` | tip path, desired and measured (3D view, x–y and x–z projections); desired joint positions (deg) and velocities (deg/s) |
//! | `fig3_errors`     | joint position (deg) and velocity (deg/s) errors; tip position (m) and velocity (m/s) errors per axis |
//! | `fig4_flexible`   | link-2 tip deflection v (m) and its rate (m/s); link-3 tip slope v′ (rad) and its rate (rad/s) |
//! | `torques`         | the three joint torques (N m)                                   |
//!
//! [`latency_figure`] draws the percentile curves of several latency
//! histograms (read from `.hgrm` text with [`hgrm_points`]) on one chart
//! of the same size, `latency_percentiles.png` and `.svg`, on
//! HdrHistogram's usual axis: 1/(1 − percentile), log scale.
//!
//! Errors are measured minus desired, as in the paper's Table 2. Every time
//! axis shades the periods of stage 2 (impedance control) and draws a
//! dashed line where the controller stage changes. Very small or large
//! values get a power of ten in the axis title, e.g. "v (10⁻⁴ m)".
//!
//! Text in the PNGs is drawn with `ab_glyph` from DejaVu Sans, which is
//! compiled into the binary (from the `dejavu` crate): no system font,
//! fontconfig or font directory is needed at run time, and the PNGs are the
//! same on every machine. The SVGs carry `<text>` elements in the generic
//! `sans-serif` family, for the viewer to render.
//!
//! Values that are not finite (NaN, ±inf) or absurdly large (|x| > 1e300)
//! are left out of the lines (a line is broken there) and out of the axis
//! ranges; an axis whose data are constant gets a small range around the
//! constant. Long runs are thinned to about two points per pixel column
//! (keeping each column's extremes), which leaves the picture unchanged.

// The figures' shared prelude: each submodule takes all of it with
// `use super::*`.
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ab_glyph::{Font, FontRef, PxScale, ScaleFont};
use anyhow::{Context, Result, anyhow, bail};
use plotters::coord::Shift;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind,
};

use flexloop_node::PeriodRecord;

mod axes;
mod heatmap;
mod latency;
mod over_time;
mod panels;
mod raster;
mod scaling;
#[cfg(test)]
mod tests;
mod tracking;

use axes::*;
use latency::*;
use panels::*;
use raster::*;
// Named, not only globbed: plotters's prelude has a `DrawResult` of its own.
pub use heatmap::{Heatmap, Marker, heatmap_figure};
pub use over_time::{OVER_TIME_FIGURE_NAME, latency_over_time_figure};
use raster::{Chart2d, DrawResult};
pub use scaling::{SCALING_FIGURE_NAME, ScalingPoint, scaling_figure};
use tracking::*;

/// Size of every figure in pixels (PNG) or user units (SVG).
pub const FIGURE_SIZE: (u32, u32) = (1600, 1000);

/// The font family every text of the figures is drawn in.
const FONT: &str = "sans-serif";

/// Largest magnitude that is still plotted; beyond it a value counts as
/// missing (it would overflow the axis arithmetic).
const MAX_PLOTTED: f64 = 1e300;

const RAD_TO_DEG: f64 = 180.0 / std::f64::consts::PI;

/// Line colours: joints 1, 2, 3 and axes x, y, z share the first three
/// (Tableau 10 blue, orange, green); the desired path is drawn in black.
const PALETTE: [RGBColor; 3] = [
    RGBColor(31, 119, 180),
    RGBColor(230, 110, 0),
    RGBColor(44, 160, 44),
];
const DESIRED: RGBColor = RGBColor(20, 20, 20);
const GRID_LIGHT: RGBColor = RGBColor(238, 238, 238);
const GRID_BOLD: RGBColor = RGBColor(212, 212, 212);
const STAGE2_FILL: RGBColor = RGBColor(255, 236, 200);
const SWITCH_LINE: RGBColor = RGBColor(150, 90, 0);
const TEXT_GREY: RGBColor = RGBColor(90, 90, 90);

/// The file stems of the figures [`tracking_figures`] writes, in order;
/// each is written as `<stem>.png` and `<stem>.svg`.
pub const FIGURE_NAMES: [&str; 4] = ["fig2_trajectory", "fig3_errors", "fig4_flexible", "torques"];

/// The figures [`tracking_figures`] writes, in the order of [`FIGURE_NAMES`].
const FIGURES: [Figure; 4] = [
    Figure::Trajectory,
    Figure::Errors,
    Figure::Flexible,
    Figure::Torques,
];

/// Writes the tracking figures of one run into `dir`, as both PNG and SVG;
/// returns the paths written.
///
/// The figures are those of [`FIGURE_NAMES`] (see the [module docs](self)),
/// each as `<name>.png` then `<name>.svg`; `title` names the run in every
/// figure's title. `dir` is created if missing; existing files are
/// overwritten.
///
/// # Errors
/// If `samples` is empty, or a directory or file cannot be written (the
/// error names the path).
pub fn tracking_figures(samples: &[PeriodRecord], title: &str, dir: &Path) -> Result<Vec<PathBuf>> {
    if samples.is_empty() {
        bail!("no samples to plot for {title:?}");
    }
    let fonts = fonts()?;
    fs::create_dir_all(dir)
        .with_context(|| format!("creating the plot directory {}", dir.display()))?;
    let run = Run::new(samples, title);
    let mut written = Vec::with_capacity(2 * FIGURES.len());
    for fig in FIGURES {
        let tracking = Tracking { fig, run: &run };
        written.push(write_png(
            &tracking,
            fonts,
            &dir.join(format!("{}.png", fig.stem())),
        )?);
        written.push(write_svg(
            &tracking,
            &dir.join(format!("{}.svg", fig.stem())),
        )?);
    }
    Ok(written)
}

/// File stem of the figure [`latency_figure`] writes, as `<stem>.png` and
/// `<stem>.svg`.
pub const LATENCY_FIGURE_NAME: &str = "latency_percentiles";

/// Latency percentile curves of several histograms on one chart, on the usual HdrHistogram axis.
///
/// Each curve is `(name, points)`, the points `(percentile, latency in µs)`
/// in ascending percentile with the percentile in [0, 1), as
/// [`hgrm_points`] reads them from a `.hgrm` file. The x axis is
/// 1/(1 − percentile) on a log scale, from 0 % (x = 1) to at least
/// 99.999 % (x = 10⁵), further when the data go further; the y axis is
/// the latency in µs, on a log scale when the plotted values span more
/// than two decades and linear otherwise. Points at or above the 100th
/// percentile, and points with a value that is not finite (or not
/// positive, on a log axis), are left out. Every curve gets its own
/// colour and dash style and a legend entry; a dot marks its last point.
/// `title` names the histograms' run in the figure title.
///
/// Writes [`LATENCY_FIGURE_NAME`]`.png` and `.svg` into `dir` (created if
/// missing; existing files are overwritten) and returns both paths.
///
/// # Errors
/// If there are no curves or no curve has a point to plot (then nothing is
/// written), or a directory or file cannot be written (the error names the
/// path).
pub fn latency_figure(
    curves: &[(String, Vec<(f64, f64)>)],
    title: &str,
    dir: &Path,
) -> Result<Vec<PathBuf>> {
    if curves.is_empty() {
        bail!("no latency curves to plot for {title:?}");
    }
    let chart = LatencyChart::new(curves, title);
    if chart.lines.iter().all(|l| l.points.is_empty()) {
        bail!(
            "no latency points to plot for {title:?}: every point is at or above the \
             100th percentile or has a value that is not finite"
        );
    }
    let fonts = fonts()?;
    fs::create_dir_all(dir)
        .with_context(|| format!("creating the plot directory {}", dir.display()))?;
    Ok(vec![
        write_png(
            &chart,
            fonts,
            &dir.join(format!("{LATENCY_FIGURE_NAME}.png")),
        )?,
        write_svg(&chart, &dir.join(format!("{LATENCY_FIGURE_NAME}.svg")))?,
    ])
}

/// The `(percentile, value)` rows of HdrHistogram percentile-distribution
/// text (`.hgrm`, as [`flexloop_rt::LatencyHistogram::to_hgrm`] and
/// HistogramLogProcessor write it), in file order: percentile as a
/// fraction in [0, 1], value in the file's unit (µs for ours).
///
/// A row is a line whose first three fields are numbers: Value,
/// Percentile, TotalCount (the fourth, 1/(1 − Percentile), is missing on
/// the 100 % row and is not read). Other lines (the column header, blank
/// lines, anything unparsable, values that are not finite, percentiles
/// outside [0, 1]) are skipped; the first line starting with `#` after a
/// row (the `#[Mean = …]` footer) ends the table.
pub fn hgrm_points(text: &str) -> Vec<(f64, f64)> {
    let mut points = Vec::new();
    for line in text.lines() {
        let line = line.trim_start();
        if line.starts_with('#') {
            if points.is_empty() {
                continue;
            }
            break;
        }
        let mut fields = line.split_whitespace().map(str::parse::<f64>);
        let (Some(Ok(value)), Some(Ok(p)), Some(Ok(_count))) =
            (fields.next(), fields.next(), fields.next())
        else {
            continue;
        };
        if value.is_finite() && (0.0..=1.0).contains(&p) {
            points.push((p, value));
        }
    }
    points
}
