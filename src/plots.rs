//! Figures of one run, after the paper's Figures 2, 3 and 4 (Theodore &
//! Ghosal, "Robust Control of Multilink Flexible Manipulators", section 5),
//! plus the joint torques.
//!
//! [`tracking_figures`] turns the per-period [`Sample`]s of a run into four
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

use std::fs;
use std::io::BufWriter;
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

use flexloop_node::Sample;

mod scaling;
pub use scaling::{SCALING_FIGURE_NAME, ScalingPoint, scaling_figure};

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
pub fn tracking_figures(samples: &[Sample], title: &str, dir: &Path) -> Result<Vec<PathBuf>> {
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

/// DejaVu Sans regular and bold, parsed once; registered with plotters as
/// `sans-serif` (plotters measures text with it) and used by [`Raster`]
/// to draw it.
///
/// DejaVu Sans comes from the `dejavu` crate; its licence (the Bitstream
/// Vera font licence, with DejaVu's changes in the public domain) allows
/// redistribution, embedded or not.
struct Fonts {
    regular: FontRef<'static>,
    bold: FontRef<'static>,
}

fn fonts() -> Result<&'static Fonts> {
    static FONTS: OnceLock<Option<Fonts>> = OnceLock::new();
    FONTS
        .get_or_init(|| {
            let (regular, bold) = (dejavu::sans::regular(), dejavu::sans::bold());
            plotters::style::register_font(FONT, FontStyle::Normal, regular).ok()?;
            plotters::style::register_font(FONT, FontStyle::Bold, bold).ok()?;
            Some(Fonts {
                regular: FontRef::try_from_slice(regular).ok()?,
                bold: FontRef::try_from_slice(bold).ok()?,
            })
        })
        .as_ref()
        .ok_or_else(|| anyhow!("the embedded DejaVu Sans font could not be loaded"))
}

/// Cap height of DejaVu Sans, in em (1493 / 2048 font units).
const CAP_HEIGHT_EM: f32 = 0.729;

/// The bitmap backend, with two of its drawings redone:
/// - text, glyph by glyph with `ab_glyph`, each glyph at its pen position
///   plus its side bearing (plotters 0.3.7's own `ab_glyph` drawing drops
///   the bearing, so letters sit unevenly), digits centred on the anchor of
///   vertically centred labels;
/// - paths wider than a pixel, segment by segment (plotters fills one
///   polygon around the whole path, which leaves holes where a dense,
///   oscillating line overlaps itself).
struct Raster<B> {
    inner: B,
    fonts: &'static Fonts,
}

impl<B: DrawingBackend> DrawingBackend for Raster<B> {
    type ErrorType = B::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.ensure_prepared()
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.present()
    }

    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_pixel(point, color)
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_line(from, to, style)
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let width = style.stroke_width();
        if width <= 1 || style.color().alpha < 1.0 {
            // Thin or translucent (where overlaps would show): as plotters.
            return self.inner.draw_path(path, style);
        }
        let points: Vec<BackendCoord> = path.into_iter().collect();
        for pair in points.windows(2) {
            self.inner.draw_line(pair[0], pair[1], style)?;
        }
        // Round joins, where a miss would show.
        if let (3.., [_, inner @ .., _]) = (width, points.as_slice()) {
            for &p in inner {
                self.inner.draw_circle(p, width / 2, &style.color(), true)?;
            }
        }
        Ok(())
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_circle(center, radius, style, fill)
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.fill_polygon(vert, style)
    }

    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.blit_bitmap(pos, size, src)
    }

    fn draw_text<TStyle: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &TStyle,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        // The box plotters laid the text out with (its width is the sum of
        // the advances and kerning, as below).
        let ((x0, y0), (x1, y1)) = style
            .layout_box(text)
            .map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
        let (w, h) = (x1 - x0, y1 - y0);
        let anchor = style.anchor();
        let dx = match anchor.h_pos {
            HPos::Left => 0,
            HPos::Center => -w / 2,
            HPos::Right => -w,
        };
        let dy = match anchor.v_pos {
            VPos::Top => 0,
            VPos::Center => -h / 2,
            VPos::Bottom => -h,
        };
        let font = match style.style() {
            FontStyle::Bold => &self.fonts.bold,
            _ => &self.fonts.regular,
        };
        let scale = PxScale::from(style.size() as f32);
        let scaled = font.as_scaled(scale);
        let em = scaled.scale_factor().vertical * font.units_per_em().unwrap_or(2048.0);
        // Capitals and digits centred in the box.
        let baseline = (h as f32 + CAP_HEIGHT_EM * em) / 2.0;
        let trans = style.transform();
        let mut pixels = Vec::new();
        let mut pen = 0.0f32;
        let mut prev = None;
        for c in text.chars() {
            let id = scaled.glyph_id(c);
            if let Some(p) = prev {
                pen += scaled.kern(p, id);
            }
            prev = Some(id);
            let glyph = id.with_scale_and_position(scale, ab_glyph::point(pen, baseline));
            pen += scaled.h_advance(id);
            if let Some(outline) = font.outline_glyph(glyph) {
                let b = outline.px_bounds();
                let (gx, gy) = (b.min.x as i32 + dx, b.min.y as i32 + dy);
                outline.draw(|x, y, cover| {
                    if cover > 0.0 {
                        pixels.push((gx + x as i32, gy + y as i32, cover.min(1.0)));
                    }
                });
            }
        }
        for (x, y, cover) in pixels {
            let (rx, ry) = trans.transform(x, y);
            let c = BackendColor {
                alpha: color.alpha * f64::from(cover),
                rgb: color.rgb,
            };
            self.inner.draw_pixel((pos.0 + rx, pos.1 + ry), c)?;
        }
        Ok(())
    }
}

/// A whole figure, drawn the same way into a PNG or an SVG.
trait Drawing {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

/// One of the tracking figures of a run.
struct Tracking<'a> {
    fig: Figure,
    run: &'a Run<'a>,
}

impl Drawing for Tracking<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        self.fig.draw(root, self.run)
    }
}

fn write_png(fig: &impl Drawing, fonts: &'static Fonts, path: &Path) -> Result<PathBuf> {
    let (w, h) = FIGURE_SIZE;
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        let inner = BitMapBackend::with_buffer(&mut rgb, FIGURE_SIZE);
        let root = Raster { inner, fonts }.into_drawing_area();
        fig.draw(&root)
            .and_then(|()| root.present())
            .map_err(|e| anyhow!("drawing {}: {e}", path.display()))?;
    }
    let file = fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut encoder = png::Encoder::new(BufWriter::new(file), w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder
        .write_header()
        .with_context(|| format!("writing {}", path.display()))?;
    writer
        .write_image_data(&rgb)
        .and_then(|()| writer.finish())
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(path.to_path_buf())
}

fn write_svg(fig: &impl Drawing, path: &Path) -> Result<PathBuf> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, FIGURE_SIZE).into_drawing_area();
        fig.draw(&root)
            .and_then(|()| root.present())
            .map_err(|e| anyhow!("drawing {}: {e}", path.display()))?;
    }
    fs::write(path, svg).with_context(|| format!("writing {}", path.display()))?;
    Ok(path.to_path_buf())
}

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;
type Chart2d<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// One of the figures; the discriminant indexes [`FIGURE_NAMES`].
#[derive(Debug, Clone, Copy)]
enum Figure {
    Trajectory,
    Errors,
    Flexible,
    Torques,
}

impl Figure {
    fn stem(self) -> &'static str {
        FIGURE_NAMES[self as usize]
    }

    fn draw<DB: DrawingBackend>(
        self,
        root: &DrawingArea<DB, Shift>,
        run: &Run<'_>,
    ) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        match self {
            Self::Trajectory => draw_trajectory(root, run),
            Self::Errors => draw_errors(root, run),
            Self::Flexible => draw_flexible(root, run),
            Self::Torques => draw_torques(root, run),
        }
    }
}

/// One run, with what every figure needs about its time axis and stages.
struct Run<'a> {
    samples: &'a [Sample],
    title: &'a str,
    /// Time axis range.
    t_range: (f64, f64),
    /// Maximal runs of one controller stage: (start time, end time, stage).
    stages: Vec<(f64, f64, u8)>,
}

impl<'a> Run<'a> {
    fn new(samples: &'a [Sample], title: &'a str) -> Self {
        let times = || samples.iter().map(|s| s.t).filter(|&t| plottable(t));
        let t_range = match (times().reduce(f64::min), times().reduce(f64::max)) {
            // A millisecond (one control period) around a single time.
            (Some(lo), Some(hi)) if hi - lo <= 1e-9 * lo.abs().max(hi.abs()) => {
                data_range([lo - 5e-4, hi + 5e-4].into_iter(), 0.0)
            }
            (Some(lo), Some(hi)) => (lo, hi),
            _ => (-1.0, 1.0),
        };
        let mut stages: Vec<(f64, f64, u8)> = Vec::new();
        for s in samples.iter().filter(|s| plottable(s.t)) {
            match stages.last_mut() {
                Some(last) if last.2 == s.stage => last.1 = s.t,
                Some(last) => {
                    last.1 = s.t;
                    stages.push((s.t, s.t, s.stage));
                }
                None => stages.push((s.t, s.t, s.stage)),
            }
        }
        // The first and last stages reach the ends of the time axis.
        if let Some(first) = stages.first_mut() {
            first.0 = first.0.min(t_range.0);
        }
        if let Some(last) = stages.last_mut() {
            last.1 = last.1.max(t_range.1);
        }
        Self {
            samples,
            title,
            t_range,
            stages,
        }
    }

    /// `(t, f(sample))` for every sample.
    fn series(&self, f: impl Fn(&Sample) -> f64) -> Vec<(f64, f64)> {
        self.samples.iter().map(|s| (s.t, f(s))).collect()
    }

    /// Times at which the stage changes, with the new stage.
    fn switches(&self) -> impl Iterator<Item = (f64, u8)> + '_ {
        self.stages.iter().skip(1).map(|&(t, _, stage)| (t, stage))
    }

    /// A sentence on the stages for the figure's subtitle.
    fn stage_note(&self) -> String {
        let mut switches = self.switches();
        match (switches.next(), switches.next()) {
            (None, _) => match self.stages.first() {
                Some(&(_, _, st)) => format!("The whole run is in {}.", stage_name(st)),
                None => String::new(),
            },
            (Some((t, st)), None) => format!(
                "{} until the dashed line at t = {t:.3} s, then {}{}.",
                capitalised(&stage_name(self.stages[0].2)),
                stage_name(st),
                if st == 2 { ", shaded" } else { "" }
            ),
            (Some(_), Some(_)) => {
                format!("Dashed lines: stage switches; {} shaded.", stage_name(2))
            }
        }
    }
}

/// The controller stage `st`, named as in the paper.
fn stage_name(st: u8) -> String {
    match st {
        1 => "stage 1 (model-based joint tracking, eq. 3/12)".into(),
        2 => "stage 2 (impedance control, eq. 5)".into(),
        _ => format!("stage {st}"),
    }
}

fn capitalised(s: &str) -> String {
    let mut chars = s.chars();
    chars
        .next()
        .map(|c| c.to_uppercase().chain(chars).collect())
        .unwrap_or_default()
}

/// One line of a panel.
struct Line {
    label: String,
    color: RGBColor,
    dash: Dash,
    points: Vec<(f64, f64)>,
}

#[derive(Debug, Clone, Copy)]
enum Dash {
    Solid,
    Dashed,
    Dotted,
}

impl Dash {
    /// The paper's convention: joint / axis 1 solid, 2 dashed, 3 finer.
    fn nth(i: usize) -> Self {
        match i {
            0 => Self::Solid,
            1 => Self::Dashed,
            _ => Self::Dotted,
        }
    }

    /// Dash and gap lengths in pixels.
    fn pattern(self) -> Option<(i32, i32)> {
        match self {
            Self::Solid => None,
            Self::Dashed => Some((12, 6)),
            Self::Dotted => Some((4, 4)),
        }
    }
}

/// A legend entry: a swatch and its label.
struct Entry {
    swatch: Swatch,
    label: String,
}

#[derive(Debug, Clone, Copy)]
enum Swatch {
    Line(RGBColor, Dash),
    Circle(RGBColor),
    Square(RGBColor),
    Fill(RGBColor),
}

impl Entry {
    fn of(line: &Line) -> Self {
        Self {
            swatch: Swatch::Line(line.color, line.dash),
            label: line.label.clone(),
        }
    }
}

/// The legend entry for stage-2 shading, if the run has any.
fn stage_entry(run: &Run<'_>) -> Option<Entry> {
    run.stages.iter().any(|s| s.2 == 2).then(|| Entry {
        swatch: Swatch::Fill(STAGE2_FILL),
        label: "stage 2".into(),
    })
}

/// A panel of lines against time.
struct TimePanel {
    caption: String,
    y_desc: String,
    lines: Vec<Line>,
}

/// Three lines `f(sample)[i] * scale`, labelled by `labels`.
fn three_lines(
    run: &Run<'_>,
    labels: [&str; 3],
    scale: f64,
    f: impl Fn(&Sample) -> [f64; 3],
) -> Vec<Line> {
    (0..3)
        .map(|i| Line {
            label: labels[i].to_string(),
            color: PALETTE[i],
            dash: Dash::nth(i),
            points: run.series(|s| f(s)[i] * scale),
        })
        .collect()
}

fn single_line(run: &Run<'_>, label: &str, f: impl Fn(&Sample) -> f64) -> Vec<Line> {
    vec![Line {
        label: label.to_string(),
        color: PALETTE[0],
        dash: Dash::Solid,
        points: run.series(f),
    }]
}

fn diff3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

const AXIS_LABELS: [&str; 3] = ["x", "y", "z"];

// ---------------------------------------------------------------- figures

/// Draws the figure title and two subtitle lines at the top of `root`;
/// returns the area below.
fn titled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    subtitle: [&str; 2],
) -> Result<DrawingArea<DB, Shift>, DrawingAreaErrorKind<DB::ErrorType>> {
    let (head, body) = root.split_vertically(104);
    let (w, _) = head.dim_in_pixel();
    let centre = (w / 2) as i32;
    let fitted = |text: &str, size: f64, style: FontStyle| {
        fitted_font(&head, text, size, style, w.saturating_sub(40))
    };
    let title_style = TextStyle::from(fitted(title, 30.0, FontStyle::Bold)?)
        .pos(Pos::new(HPos::Center, VPos::Top));
    head.draw(&Text::new(title.to_string(), (centre, 14), title_style))?;
    for (line, y) in subtitle.iter().zip([56, 79]) {
        let style = TextStyle::from(fitted(line, 18.0, FontStyle::Normal)?)
            .color(&TEXT_GREY)
            .pos(Pos::new(HPos::Center, VPos::Top));
        head.draw(&Text::new(line.to_string(), (centre, y), style))?;
    }
    Ok(body.margin(0, 10, 14, 14))
}

/// The font of `size` in which `text` fits in `width` pixels: `size`, or
/// smaller (down to 10 px; a longer text is cut off at the edges).
fn fitted_font<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    size: f64,
    style: FontStyle,
    width: u32,
) -> Result<FontDesc<'static>, DrawingAreaErrorKind<DB::ErrorType>> {
    let font = FontDesc::new(FontFamily::Name(FONT), size, style);
    let text_w = area
        .estimate_text_size(text, &TextStyle::from(font.clone()))?
        .0;
    if text_w <= width || text_w == 0 {
        return Ok(font);
    }
    let smaller = (size * f64::from(width) / f64::from(text_w))
        .floor()
        .max(10.0);
    Ok(font.resize(smaller))
}

fn draw_trajectory<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    run: &Run<'_>,
) -> DrawResult<DB> {
    let body = titled(
        root,
        &format!("Desired trajectory and tip path — {}", run.title),
        [
            "After the paper's Fig. 2: desired tip path zₙᵈ (helix) and measured tip \
             path zₙ; desired joint positions and rates (rigid inverse kinematics).",
            &run.stage_note(),
        ],
    )?;
    let (_, h) = body.dim_in_pixel();
    let (top, bottom) = body.split_vertically(h * 53 / 100);
    // One legend for the three tip-path panels.
    let (legend, top) = top.split_vertically(30);
    let entries = [
        Entry {
            swatch: Swatch::Line(DESIRED, Dash::Dashed),
            label: "desired tip path".into(),
        },
        Entry {
            swatch: Swatch::Line(PALETTE[0], Dash::Solid),
            label: "measured tip path".into(),
        },
        Entry {
            swatch: Swatch::Circle(DESIRED),
            label: "start (desired)".into(),
        },
        Entry {
            swatch: Swatch::Square(DESIRED),
            label: "end (desired)".into(),
        },
    ];
    draw_legend(&legend, &entries, HPos::Center)?;
    let top_panels = top.split_evenly((1, 3));
    draw_tip_3d(&top_panels[0], run)?;
    draw_tip_projection(&top_panels[1], run, (0, 1), true)?;
    draw_tip_projection(&top_panels[2], run, (0, 2), false)?;
    let bottom_panels = bottom.split_evenly((1, 2));
    draw_time_panel(
        &bottom_panels[0],
        run,
        &TimePanel {
            caption: "Desired joint positions qᵈ".into(),
            y_desc: "qᵈ (deg)".into(),
            lines: three_lines(run, ["q₁ᵈ", "q₂ᵈ", "q₃ᵈ"], RAD_TO_DEG, |s| {
                s.q_des
            }),
        },
    )?;
    draw_time_panel(
        &bottom_panels[1],
        run,
        &TimePanel {
            caption: "Desired joint velocities dqᵈ/dt".into(),
            y_desc: "dqᵈ/dt (deg/s)".into(),
            lines: three_lines(
                run,
                ["dq₁ᵈ/dt", "dq₂ᵈ/dt", "dq₃ᵈ/dt"],
                RAD_TO_DEG,
                |s| s.qd_des,
            ),
        },
    )
}

fn draw_errors<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &Run<'_>) -> DrawResult<DB> {
    let body = titled(
        root,
        &format!("Joint and tip tracking errors — {}", run.title),
        [
            "After the paper's Fig. 3: errors are measured minus desired, e = q − qᵈ for the \
             joints and zₙ − zₙᵈ for the tip, per axis.",
            &run.stage_note(),
        ],
    )?;
    let panels = body.split_evenly((2, 2));
    let specs = [
        TimePanel {
            caption: "Joint position errors e = q − qᵈ".into(),
            y_desc: "e (deg)".into(),
            lines: three_lines(run, ["e₁", "e₂", "e₃"], RAD_TO_DEG, |s| {
                diff3(s.q, s.q_des)
            }),
        },
        TimePanel {
            caption: "Joint velocity errors ė = dq/dt − dqᵈ/dt".into(),
            y_desc: "ė (deg/s)".into(),
            lines: three_lines(run, ["ė₁", "ė₂", "ė₃"], RAD_TO_DEG, |s| {
                diff3(s.qd, s.qd_des)
            }),
        },
        TimePanel {
            caption: "Tip position errors zₙ − zₙᵈ".into(),
            y_desc: "tip position error (m)".into(),
            lines: three_lines(run, AXIS_LABELS, 1.0, |s| diff3(s.tip, s.tip_des)),
        },
        TimePanel {
            caption: "Tip velocity errors żₙ − żₙᵈ".into(),
            y_desc: "tip velocity error (m/s)".into(),
            lines: three_lines(run, AXIS_LABELS, 1.0, |s| diff3(s.tip_vel, s.tip_vel_des)),
        },
    ];
    for (area, spec) in panels.iter().zip(&specs) {
        draw_time_panel(area, run, spec)?;
    }
    Ok(())
}

fn draw_flexible<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    run: &Run<'_>,
) -> DrawResult<DB> {
    let body = titled(
        root,
        &format!("Flexible variables — {}", run.title),
        [
            "After the paper's Fig. 4: its \"flexible link 1\" is link 2 here, its \"flexible \
             link 2\" is link 3.",
            &run.stage_note(),
        ],
    )?;
    let panels = body.split_evenly((2, 2));
    let specs = [
        TimePanel {
            caption: "Link-2 tip deflection v (in plane, Y direction)".into(),
            y_desc: "v (m)".into(),
            lines: single_line(run, "v", |s| s.link2_tip_v),
        },
        TimePanel {
            caption: "Link-2 tip deflection rate dv/dt".into(),
            y_desc: "dv/dt (m/s)".into(),
            lines: single_line(run, "dv/dt", |s| s.link2_tip_v_rate),
        },
        TimePanel {
            caption: "Link-3 tip slope v′ (rotation about Z)".into(),
            y_desc: "v′ (rad)".into(),
            lines: single_line(run, "v′", |s| s.link3_tip_slope),
        },
        TimePanel {
            caption: "Link-3 tip slope rate dv′/dt".into(),
            y_desc: "dv′/dt (rad/s)".into(),
            lines: single_line(run, "dv′/dt", |s| s.link3_tip_slope_rate),
        },
    ];
    for (area, spec) in panels.iter().zip(&specs) {
        draw_time_panel(area, run, spec)?;
    }
    Ok(())
}

fn draw_torques<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    run: &Run<'_>,
) -> DrawResult<DB> {
    let body = titled(
        root,
        &format!("Joint torques — {}", run.title),
        [
            "Torque τ applied by each joint motor over each control period.",
            &run.stage_note(),
        ],
    )?;
    let panels = body.split_evenly((3, 1));
    for (i, area) in panels.iter().enumerate() {
        draw_time_panel(
            area,
            run,
            &TimePanel {
                caption: format!("Joint {} torque", i + 1),
                y_desc: format!(
                    "τ{} (N m)",
                    char::from_u32(0x2081 + i as u32).unwrap_or(' ')
                ),
                lines: vec![Line {
                    label: format!("τ{}", char::from_u32(0x2081 + i as u32).unwrap_or(' ')),
                    color: PALETTE[i],
                    dash: Dash::Solid,
                    points: run.series(|s| s.torque[i]),
                }],
            },
        )?;
    }
    Ok(())
}

// ----------------------------------------------------------------- panels

fn caption_style() -> TextStyle<'static> {
    (FONT, 20).into_font().into()
}

fn label_style() -> TextStyle<'static> {
    (FONT, 15).into_font().into()
}

fn legend_style() -> TextStyle<'static> {
    (FONT, 16).into_font().into()
}

fn axis_desc_style() -> TextStyle<'static> {
    (FONT, 17).into_font().into()
}

/// Space for the y tick labels and description.
const Y_LABEL_AREA: u32 = 88;
/// Space for the x tick labels and description.
const X_LABEL_AREA: u32 = 46;
/// Margin around each chart.
const CHART_MARGIN: u32 = 8;
/// Height of a panel's caption line.
const HEADER: u32 = 32;

/// Draws `caption` (left, over the plotting area) and the legend `entries`
/// (right) in a header line of `area`; returns the area below.
fn panel_header<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    entries: &[Entry],
) -> Result<DrawingArea<DB, Shift>, DrawingAreaErrorKind<DB::ErrorType>> {
    let (head, body) = area.split_vertically(HEADER);
    let x = (CHART_MARGIN + Y_LABEL_AREA) as i32;
    let style = caption_style().pos(Pos::new(HPos::Left, VPos::Center));
    head.draw(&Text::new(
        caption.to_string(),
        (x, HEADER as i32 / 2 + 2),
        style,
    ))?;
    let (head_w, _) = head.dim_in_pixel();
    let caption_w = head.estimate_text_size(caption, &caption_style())?.0;
    let legend_w = legend_width(&head, entries)?;
    if x as u32 + caption_w + 24 + legend_w <= head_w {
        draw_legend(&head, entries, HPos::Right)?;
        Ok(body)
    } else {
        // Too wide for one line: the legend gets a line of its own.
        let (legend, body) = body.split_vertically(HEADER - 6);
        draw_legend(&legend, entries, HPos::Right)?;
        Ok(body)
    }
}

const SWATCH_W: i32 = 28;
const SWATCH_GAP: i32 = 7;
const ENTRY_GAP: i32 = 20;

fn legend_width<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[Entry],
) -> Result<u32, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut w = 0;
    for (i, e) in entries.iter().enumerate() {
        let text_w = area.estimate_text_size(&e.label, &legend_style())?.0 as i32;
        w += SWATCH_W + SWATCH_GAP + text_w + if i > 0 { ENTRY_GAP } else { 0 };
    }
    Ok(w.max(0) as u32)
}

/// Draws the legend `entries` in one line across the middle of `area`,
/// aligned right (with the chart's right margin) or centred.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[Entry],
    align: HPos,
) -> DrawResult<DB> {
    let (w, h) = area.dim_in_pixel();
    let total = legend_width(area, entries)? as i32;
    let mut x = match align {
        HPos::Right => w as i32 - 18 - total,
        HPos::Center => (w as i32 - total) / 2,
        HPos::Left => (CHART_MARGIN + Y_LABEL_AREA) as i32,
    };
    let y = h as i32 / 2 + 2;
    let text_style = legend_style().pos(Pos::new(HPos::Left, VPos::Center));
    for e in entries {
        let (x0, x1) = (x, x + SWATCH_W);
        draw_swatch(area, e.swatch, (x0, x1), y)?;
        x = x1 + SWATCH_GAP;
        area.draw(&Text::new(e.label.clone(), (x, y), text_style.clone()))?;
        x += area.estimate_text_size(&e.label, &legend_style())?.0 as i32 + ENTRY_GAP;
    }
    Ok(())
}

/// Draws `swatch` between `x0` and `x1`, centred on `y`.
fn draw_swatch<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    swatch: Swatch,
    (x0, x1): (i32, i32),
    y: i32,
) -> DrawResult<DB> {
    match swatch {
        Swatch::Line(color, dash) => {
            let style = ShapeStyle::from(&color).stroke_width(2);
            match dash.pattern() {
                None => area.draw(&PathElement::new([(x0, y), (x1, y)], style))?,
                Some((on, off)) => {
                    area.draw(&DashedPathElement::new([(x0, y), (x1, y)], on, off, style))?
                }
            }
        }
        Swatch::Circle(color) => {
            let style = ShapeStyle::from(&color).stroke_width(2);
            area.draw(&Circle::new(((x0 + x1) / 2, y), 6, style))?;
        }
        Swatch::Square(color) => {
            let style = ShapeStyle::from(&color).stroke_width(2);
            let c = (x0 + x1) / 2;
            area.draw(&Rectangle::new([(c - 5, y - 5), (c + 5, y + 5)], style))?;
        }
        Swatch::Fill(color) => {
            area.draw(&Rectangle::new([(x0, y - 8), (x1, y + 8)], color.filled()))?;
            area.draw(&Rectangle::new(
                [(x0, y - 8), (x1, y + 8)],
                SWITCH_LINE.mix(0.5),
            ))?;
        }
    }
    Ok(())
}

/// The 2D chart of a panel body, with its mesh drawn.
fn chart_2d<'a, DB: DrawingBackend>(
    body: &'a DrawingArea<DB, Shift>,
    xr: (f64, f64),
    yr: (f64, f64),
    x_desc: &str,
    y_desc: &str,
    n_labels: (usize, usize),
) -> Result<Chart2d<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let x_axis = AxisFormat::new(xr.0, xr.1);
    let y_axis = AxisFormat::new(yr.0, yr.1);
    let mut chart = ChartBuilder::on(body)
        .margin(CHART_MARGIN)
        .margin_top(2)
        .margin_right(18)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
    let x_fmt = |v: &f64| x_axis.format(*v);
    let y_fmt = |v: &f64| y_axis.format(*v);
    chart
        .configure_mesh()
        .light_line_style(GRID_LIGHT)
        .bold_line_style(GRID_BOLD)
        .axis_style(TEXT_GREY)
        .x_labels(n_labels.0)
        .y_labels(n_labels.1)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .x_desc(x_axis.describe(x_desc))
        .y_desc(y_axis.describe(y_desc))
        .label_style(label_style())
        .axis_desc_style(axis_desc_style())
        .draw()?;
    Ok(chart)
}

/// A panel of lines against time, with the stages marked.
fn draw_time_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    run: &Run<'_>,
    spec: &TimePanel,
) -> DrawResult<DB> {
    let mut entries: Vec<Entry> = spec.lines.iter().map(Entry::of).collect();
    entries.extend(stage_entry(run));
    let body = panel_header(area, &spec.caption, &entries)?;
    let (t0, t1) = run.t_range;
    let ys = spec.lines.iter().flat_map(|l| l.points.iter().map(|p| p.1));
    let (y0, y1) = data_range(ys, 0.06);
    let mut chart = chart_2d(
        &body,
        (t0, t1),
        (y0, y1),
        "time t (s)",
        &spec.y_desc,
        (12, 8),
    )?;
    draw_stages(&mut chart, run, (y0, y1))?;
    for line in &spec.lines {
        draw_line(&mut chart, line, Some(run.t_range))?;
    }
    // The frame, over the shading.
    chart.plotting_area().draw(&Rectangle::new(
        [(t0, y0), (t1, y1)],
        ShapeStyle::from(&GRID_BOLD).stroke_width(1),
    ))?;
    Ok(())
}

/// Shades the stage-2 periods and marks each stage switch.
fn draw_stages<DB: DrawingBackend>(
    chart: &mut Chart2d<'_, DB>,
    run: &Run<'_>,
    (y0, y1): (f64, f64),
) -> DrawResult<DB> {
    let shaded = run.stages.iter().filter(|s| s.2 == 2);
    chart.draw_series(
        shaded.map(|&(a, b, _)| Rectangle::new([(a, y0), (b, y1)], STAGE2_FILL.filled())),
    )?;
    let style = ShapeStyle::from(&SWITCH_LINE).stroke_width(2);
    for (t, stage) in run.switches() {
        chart.draw_series(DashedLineSeries::new([(t, y0), (t, y1)], 8, 5, style))?;
        let note = TextStyle::from((FONT, 14).into_font()).color(&SWITCH_LINE);
        chart.draw_series(std::iter::once(
            EmptyElement::at((t, y1)) + Text::new(format!("stage {stage}"), (6, 4), note),
        ))?;
    }
    Ok(())
}

/// Draws one line, broken where its points are not plottable; a time
/// series (`time` is its time range; or any line sorted by x, with its x
/// range) is decimated first.
fn draw_line<DB: DrawingBackend, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    line: &Line,
    time: Option<(f64, f64)>,
) -> DrawResult<DB>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let style = ShapeStyle::from(&line.color).stroke_width(2);
    let runs = line.points.split(|&(x, y)| !(plottable(x) && plottable(y)));
    for run in runs.filter(|r| !r.is_empty()) {
        let decimated;
        let run = match time {
            Some(range) => {
                decimated = decimate(run, range, TIME_BUCKETS);
                decimated.as_slice()
            }
            None => run,
        };
        if let [p] = run {
            chart.draw_series(std::iter::once(Circle::new(*p, 2, style.filled())))?;
        } else if let Some((on, off)) = line.dash.pattern() {
            chart.draw_series(DashedLineSeries::new(run.iter().copied(), on, off, style))?;
        } else {
            chart.draw_series(LineSeries::new(run.iter().copied(), style))?;
        }
    }
    Ok(())
}

/// The tip path, desired and measured, projected on the plane of axes
/// `a`, `b`; with `equal`, one metre is as long on both axes.
fn draw_tip_projection<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    run: &Run<'_>,
    (a, b): (usize, usize),
    equal: bool,
) -> DrawResult<DB> {
    let names = AXIS_LABELS;
    let caption = format!(
        "{}–{} projection{}",
        names[a],
        names[b],
        if equal { " (equal scales)" } else { "" }
    );
    let body = panel_header(area, &caption, &[])?;
    let measured: Vec<(f64, f64)> = run.samples.iter().map(|s| (s.tip[a], s.tip[b])).collect();
    let desired: Vec<(f64, f64)> = run
        .samples
        .iter()
        .map(|s| (s.tip_des[a], s.tip_des[b]))
        .collect();
    let all = || measured.iter().chain(&desired);
    let mut xr = data_range(all().map(|p| p.0), 0.06);
    let mut yr = data_range(all().map(|p| p.1), 0.06);
    if equal {
        let (w, h) = body.dim_in_pixel();
        let pw = w as f64 - f64::from(Y_LABEL_AREA + CHART_MARGIN + 18);
        let ph = h as f64 - f64::from(X_LABEL_AREA + CHART_MARGIN + 2);
        equalise(&mut xr, &mut yr, pw.max(1.0) / ph.max(1.0));
    }
    let x_desc = format!("{} (m)", names[a]);
    let y_desc = format!("{} (m)", names[b]);
    let mut chart = chart_2d(&body, xr, yr, &x_desc, &y_desc, (6, 6))?;
    draw_line(
        &mut chart,
        &Line {
            label: String::new(),
            color: DESIRED,
            dash: Dash::Dashed,
            points: desired,
        },
        None,
    )?;
    draw_line(
        &mut chart,
        &Line {
            label: String::new(),
            color: PALETTE[0],
            dash: Dash::Solid,
            points: measured,
        },
        None,
    )?;
    draw_endpoints(&mut chart, run, a, b)
}

/// Marks the desired path's start (circle) and end (square).
fn draw_endpoints<DB: DrawingBackend>(
    chart: &mut Chart2d<'_, DB>,
    run: &Run<'_>,
    a: usize,
    b: usize,
) -> DrawResult<DB> {
    let ok = |p: &(f64, f64)| plottable(p.0) && plottable(p.1);
    let pts = run.samples.iter().map(|s| (s.tip_des[a], s.tip_des[b]));
    let style = ShapeStyle::from(&DESIRED).stroke_width(2);
    if let Some(start) = pts.clone().find(ok) {
        chart.draw_series(std::iter::once(Circle::new(start, 6, style)))?;
    }
    if let Some(end) = pts.rev().find(ok) {
        chart.draw_series(std::iter::once(
            EmptyElement::at(end) + Rectangle::new([(-5, -5), (5, 5)], style),
        ))?;
    }
    Ok(())
}

/// The tip path, desired and measured, in a 3D view (z up).
fn draw_tip_3d<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, run: &Run<'_>) -> DrawResult<DB> {
    let body = panel_header(area, "3D view (z up)", &[])?;
    let pts = || run.samples.iter().flat_map(|s| [s.tip, s.tip_des]);
    let xr = data_range(pts().map(|p| p[0]), 0.04);
    let yr = data_range(pts().map(|p| p[1]), 0.04);
    let zr = data_range(pts().map(|p| p[2]), 0.04);
    let (xa, ya, za) = (
        AxisFormat::new(xr.0, xr.1),
        AxisFormat::new(yr.0, yr.1),
        AxisFormat::new(zr.0, zr.1),
    );
    // Plotters' 3D charts put their second coordinate up: (x, z, y).
    let mut chart = ChartBuilder::on(&body)
        .margin(CHART_MARGIN)
        .build_cartesian_3d(xr.0..xr.1, zr.0..zr.1, yr.0..yr.1)?;
    chart.with_projection(|mut p| {
        p.yaw = 0.75;
        p.pitch = 0.35;
        p.scale = 0.8;
        p.into_matrix()
    });
    let x_fmt = |v: &f64| xa.format(*v);
    let y_fmt = |v: &f64| ya.format(*v);
    let z_fmt = |v: &f64| za.format(*v);
    chart
        .configure_axes()
        .light_grid_style(GRID_LIGHT)
        .bold_grid_style(GRID_BOLD)
        .max_light_lines(2)
        .x_labels(4)
        .y_labels(4)
        .z_labels(4)
        .x_formatter(&x_fmt)
        .y_formatter(&z_fmt)
        .z_formatter(&y_fmt)
        .label_style(TextStyle::from((FONT, 13).into_font()))
        .draw()?;
    // Axis names beyond the tick labels.
    let name_style = TextStyle::from((FONT, 16).into_font());
    let (dx, dy, dz) = (xr.1 - xr.0, yr.1 - yr.0, zr.1 - zr.0);
    chart.draw_series([
        Text::new(
            xa.describe("x (m)"),
            ((xr.0 + xr.1) / 2.0, zr.0, yr.1 + 0.25 * dy),
            name_style.clone(),
        ),
        Text::new(
            ya.describe("y (m)"),
            (xr.1 + 0.18 * dx, zr.0, (yr.0 + yr.1) / 2.0),
            name_style.clone(),
        ),
        Text::new(
            za.describe("z (m)"),
            (xr.0, zr.1 + 0.1 * dz, yr.1),
            name_style,
        ),
    ])?;
    let as3 = |p: [f64; 3]| (p[0], p[2], p[1]);
    let ok = |p: &[f64; 3]| p.iter().all(|&v| plottable(v));
    let paths = [
        (
            run.samples.iter().map(|s| s.tip_des).collect::<Vec<_>>(),
            DESIRED,
            true,
        ),
        (
            run.samples.iter().map(|s| s.tip).collect::<Vec<_>>(),
            PALETTE[0],
            false,
        ),
    ];
    for (pts, color, dashed) in paths {
        let style = ShapeStyle::from(&color).stroke_width(2);
        for seg in pts.split(|p| !ok(p)).filter(|r| !r.is_empty()) {
            let seg = seg.iter().map(|&p| as3(p));
            if dashed {
                chart.draw_series(DashedLineSeries::new(seg, 12, 6, style))?;
            } else {
                chart.draw_series(LineSeries::new(seg, style))?;
            }
        }
    }
    Ok(())
}

// ---------------------------------------------------------------- latency

/// Colours of the latency curves: Tableau 10, starting with [`PALETTE`]
/// (the pale olive and cyan left out).
const CURVE_PALETTE: [RGBColor; 8] = [
    PALETTE[0],
    PALETTE[1],
    PALETTE[2],
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// Decades of 1/(1 − percentile) the x axis spans at least (0 % to
/// 99.999 %) and at most (where 1 − percentile reaches f64's resolution).
const X_DECADES: (i32, i32) = (5, 16);

/// The latency figure: its lines in chart coordinates, x = log₁₀ of
/// 1/(1 − percentile), y = latency or its log₁₀.
struct LatencyChart<'a> {
    title: &'a str,
    lines: Vec<Line>,
    /// The x axis ends at 10^x_decades.
    x_decades: i32,
    y: LatencyAxis,
}

/// The latency axis: its range, grid and labels in chart coordinates.
struct LatencyAxis {
    /// Log₁₀ of the latency is plotted (else the latency).
    log: bool,
    range: (f64, f64),
    /// Labelled ticks (bold grid lines).
    bold: Vec<f64>,
    /// Light grid lines.
    light: Vec<f64>,
    /// Labels and title of a linear axis.
    format: AxisFormat,
}

impl<'a> LatencyChart<'a> {
    fn new(curves: &[(String, Vec<(f64, f64)>)], title: &'a str) -> Self {
        let usable = |&(p, v): &(f64, f64)| (0.0..1.0).contains(&p) && plottable(v);
        let values = || curves.iter().flat_map(|c| c.1.iter().filter(|q| usable(q)));
        let (lo, hi) = values().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
            (lo.min(q.1), hi.max(q.1))
        });
        let y = LatencyAxis::new(lo, hi);
        let lines: Vec<Line> = curves
            .iter()
            .enumerate()
            .map(|(i, (name, points))| {
                let points: Vec<(f64, f64)> = points
                    .iter()
                    .filter(|q| usable(q) && (!y.log || q.1 > 0.0))
                    .map(|&(p, v)| (-(1.0 - p).log10(), if y.log { v.log10() } else { v }))
                    .collect();
                Line {
                    label: if points.is_empty() {
                        format!("{name} (no data)")
                    } else {
                        name.clone()
                    },
                    color: CURVE_PALETTE[i % CURVE_PALETTE.len()],
                    dash: Dash::nth(i % 3),
                    points,
                }
            })
            .collect();
        let max_x = lines
            .iter()
            .flat_map(|l| l.points.iter().map(|p| p.0))
            .fold(0.0, f64::max);
        // A hair of slack: 99.999 % is 5 decades, not 6, after rounding.
        let x_decades = ((max_x - 1e-6).ceil() as i32).clamp(X_DECADES.0, X_DECADES.1);
        Self {
            title,
            lines,
            x_decades,
            y,
        }
    }
}

impl LatencyAxis {
    /// The axis for latencies from `lo` to `hi` (µs): logarithmic when they
    /// are positive and span more than two decades, else linear.
    fn new(lo: f64, hi: f64) -> Self {
        if lo > 0.0 && hi / lo > 100.0 {
            // Whole decades; 2 and 5 labelled too when there are few.
            let d0 = (lo.log10() + 1e-9).floor();
            let d1 = (hi.log10() - 1e-9).ceil();
            let few = d1 - d0 <= 4.0;
            let (mut bold, mut light) = (Vec::new(), Vec::new());
            let mut d = d0;
            while d <= d1 {
                bold.push(d);
                for k in 2..=9 {
                    let v = d + f64::from(k).log10();
                    if v < d1 {
                        if few && (k == 2 || k == 5) {
                            bold.push(v);
                        } else {
                            light.push(v);
                        }
                    }
                }
                d += 1.0;
            }
            return Self {
                log: true,
                range: (d0, d1),
                bold,
                light,
                format: AxisFormat {
                    exp: 0,
                    decimals: 0,
                },
            };
        }
        // From zero (up to a tick) when the data are well away from it,
        // else around them.
        let (range, step) = if hi > 0.0 && lo >= 0.0 && lo <= 0.5 * hi {
            let step = nice_step((0.0, 1.06 * hi), 8);
            ((0.0, (1.06 * hi / step - 1e-9).ceil() * step), step)
        } else {
            let range = data_range([lo, hi].into_iter(), 0.06);
            (range, nice_step(range, 8))
        };
        let bold = ticks_on(range, step, 1);
        // Five light intervals per tick, off the ticks.
        let light = ticks_on(range, step / 5.0, 5);
        let mut format = AxisFormat::new(range.0, range.1);
        format.decimals = decimals_of(step / 10f64.powi(format.exp));
        Self {
            log: false,
            range,
            bold,
            light,
            format,
        }
    }

    /// The tick label at `v` (chart coordinate).
    fn label(&self, v: f64) -> String {
        if self.log {
            log_label(v)
        } else {
            self.format.format(v)
        }
    }

    fn desc(&self) -> String {
        if self.log {
            "latency (µs, log scale)".into()
        } else {
            self.format.describe("latency (µs)")
        }
    }
}

/// The tick step of about `n` intervals across `range`: 1, 2, 2.5 or 5
/// times a power of ten.
fn nice_step((lo, hi): (f64, f64), n: u32) -> f64 {
    let raw = (hi - lo) / f64::from(n);
    if !(raw > 0.0 && raw.is_finite()) {
        return 1.0;
    }
    let mag = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 2.5, 5.0]
        .into_iter()
        .map(|m| m * mag)
        .find(|&s| s >= raw * (1.0 - 1e-9))
        .unwrap_or(10.0 * mag)
}

/// The multiples of `step` in `range` (with a rounding tolerance), but
/// those of `step * skip` when `skip` > 1.
fn ticks_on((lo, hi): (f64, f64), step: f64, skip: i64) -> Vec<f64> {
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (first..=last)
        .filter(|k| skip <= 1 || k % skip != 0)
        .map(|k| k as f64 * step)
        .collect()
}

/// Decimals needed to write multiples of `step` exactly (at most 8).
fn decimals_of(step: f64) -> usize {
    (0..8)
        .find(|&d| {
            let scaled = step * 10f64.powi(d as i32);
            (scaled - scaled.round()).abs() < 1e-6 * scaled.abs().max(1.0)
        })
        .unwrap_or(8)
}

/// The label of a log-axis tick at log₁₀ value `v`: plain digits from
/// 0.001 to 100000 ("0.02", "500", "10000"), else "10⁶" or "2·10⁶".
fn log_label(v: f64) -> String {
    let d = (v + 1e-9).floor();
    let mantissa = 10f64.powf(v - d).round();
    if (-3.0..6.0).contains(&d) {
        let value = mantissa * 10f64.powf(d);
        format!("{value:.*}", (-d).max(0.0) as usize)
    } else if mantissa == 1.0 {
        format!("10{}", superscript(d as i32))
    } else {
        format!("{mantissa}·10{}", superscript(d as i32))
    }
}

/// The label of the x tick at 10ⁿ = 1/(1 − percentile): "0%", "90%",
/// "99%", "99.9%", …
fn percentile_label(n: i32) -> String {
    match n {
        ..=0 => "0%".into(),
        1 => "90%".into(),
        2 => "99%".into(),
        _ => format!("99.{}%", "9".repeat((n - 2) as usize)),
    }
}

impl Drawing for LatencyChart<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let heading = if self.title.trim().is_empty() {
            "Latency by percentile".to_string()
        } else {
            format!("Latency by percentile — {}", self.title)
        };
        let scale = if self.y.log {
            "Latency on a log scale."
        } else {
            "Latency on a linear scale."
        };
        let body = titled(
            root,
            &heading,
            [
                "HdrHistogram percentile distribution: x = 1/(1 − percentile) on a log scale, \
                 so at 99.9 % one sample in 1000 took longer than the curve.",
                &format!("{scale} A dot ends each curve at its highest percentile below 100 %."),
            ],
        )?;
        let xr = (0.0, f64::from(self.x_decades));
        let yr = self.y.range;
        let x_axis = TickedAxis {
            coord: (xr.0..xr.1).into(),
            bold: (0..=self.x_decades).map(f64::from).collect(),
            light: (0..self.x_decades)
                .flat_map(|n| (2..=9).map(move |k| f64::from(n) + f64::from(k).log10()))
                .collect(),
        };
        let y_axis = TickedAxis {
            coord: (yr.0..yr.1).into(),
            bold: self.y.bold.clone(),
            light: self.y.light.clone(),
        };
        let mut chart = ChartBuilder::on(&body)
            .margin(CHART_MARGIN)
            .margin_top(14)
            .margin_right(44)
            .x_label_area_size(X_LABEL_AREA + 6)
            .y_label_area_size(Y_LABEL_AREA)
            .build_cartesian_2d(x_axis, y_axis)?;
        let x_fmt = |v: &f64| percentile_label(v.round() as i32);
        let y_fmt = |v: &f64| self.y.label(*v);
        chart
            .configure_mesh()
            .light_line_style(GRID_LIGHT)
            .bold_line_style(GRID_BOLD)
            .axis_style(TEXT_GREY)
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .x_desc("percentile (axis: 1/(1 − percentile), log scale)")
            .y_desc(self.y.desc())
            .label_style(label_style())
            .axis_desc_style(axis_desc_style())
            .draw()?;
        for line in &self.lines {
            draw_line(&mut chart, line, Some(xr))?;
        }
        let ends = self.lines.iter().filter_map(|l| {
            let style = ShapeStyle::from(&l.color).filled();
            l.points.last().map(|&p| Circle::new(p, 4, style))
        });
        chart.draw_series(ends)?;
        chart.plotting_area().draw(&Rectangle::new(
            [(xr.0, yr.0), (xr.1, yr.1)],
            ShapeStyle::from(&GRID_BOLD).stroke_width(1),
        ))?;
        let entries: Vec<Entry> = self.lines.iter().map(Entry::of).collect();
        // The legend in the corner where it hides least of the lines.
        let area = chart.plotting_area().strip_coord_spec();
        let size = legend_box_size(&area, &entries)?;
        let base = chart.plotting_area().get_base_pixel();
        let pixels: Vec<Vec<BackendCoord>> = self
            .lines
            .iter()
            .map(|l| {
                l.points
                    .iter()
                    .map(|p| {
                        let (x, y) = chart.backend_coord(p);
                        (x - base.0, y - base.1)
                    })
                    .collect()
            })
            .collect();
        let corner = quietest_corner(area.dim_in_pixel(), size, &pixels);
        draw_legend_box(&area, &entries, corner)
    }
}

/// Layout of the legend box of [`draw_legend_box`].
const LEGEND_PAD: i32 = 12;
const LEGEND_ROW: i32 = 26;
const LEGEND_SWATCH: i32 = 40;

/// Width and height of the legend box of `entries`.
fn legend_box_size<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[Entry],
) -> Result<(i32, i32), DrawingAreaErrorKind<DB::ErrorType>> {
    let mut text_w = 0;
    for e in entries {
        text_w = text_w.max(area.estimate_text_size(&e.label, &legend_style())?.0 as i32);
    }
    Ok((
        2 * LEGEND_PAD + LEGEND_SWATCH + SWATCH_GAP + text_w,
        2 * (LEGEND_PAD - 4) + LEGEND_ROW * entries.len() as i32,
    ))
}

/// The top-left position of a box of `size` in a corner of an area of
/// `dim` pixels that covers the fewest pixels of the `lines` (polylines in
/// pixels of that area); top left, bottom right, top right, bottom left in
/// that order on ties.
fn quietest_corner(
    dim: (u32, u32),
    (w, h): (i32, i32),
    lines: &[Vec<BackendCoord>],
) -> BackendCoord {
    let (aw, ah) = (dim.0 as i32, dim.1 as i32);
    let (left, top) = (16, 14);
    let (right, bottom) = ((aw - 16 - w).max(left), (ah - 14 - h).max(top));
    let corners = [(left, top), (right, bottom), (right, top), (left, bottom)];
    // Points every few pixels along the lines, and a margin around the box.
    let mut samples = Vec::new();
    for line in lines {
        samples.extend(line.first().copied());
        for pair in line.windows(2) {
            let ((x0, y0), (x1, y1)) = (pair[0], pair[1]);
            let n = ((x1 - x0).abs().max((y1 - y0).abs()) / 3).clamp(1, 2000);
            samples.extend((1..=n).map(|k| (x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n)));
        }
    }
    let covered = |&(cx, cy): &BackendCoord| {
        let m = 6;
        samples
            .iter()
            .filter(|&&(x, y)| x >= cx - m && x <= cx + w + m && y >= cy - m && y <= cy + h + m)
            .count()
    };
    corners
        .iter()
        .min_by_key(|c| covered(c))
        .copied()
        .unwrap_or((left, top))
}

/// An axis with the grid given: labelled ticks on bold lines, light lines.
struct TickedAxis {
    coord: RangedCoordf64,
    bold: Vec<f64>,
    light: Vec<f64>,
}

impl Ranged for TickedAxis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.coord.map(value, limit)
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.light.clone()
        } else {
            self.bold.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.coord.range()
    }
}

/// Draws the legend `entries` one under the other in a framed box with its
/// top left at `(x0, y0)` in `area`.
fn draw_legend_box<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[Entry],
    (x0, y0): BackendCoord,
) -> DrawResult<DB> {
    let (w, h) = legend_box_size(area, entries)?;
    let corners = [(x0, y0), (x0 + w, y0 + h)];
    area.draw(&Rectangle::new(corners, WHITE.mix(0.92).filled()))?;
    area.draw(&Rectangle::new(
        corners,
        ShapeStyle::from(&GRID_BOLD).stroke_width(1),
    ))?;
    let text_style = legend_style().pos(Pos::new(HPos::Left, VPos::Center));
    for (i, e) in entries.iter().enumerate() {
        let y = y0 + LEGEND_PAD - 4 + LEGEND_ROW / 2 + LEGEND_ROW * i as i32;
        let x = x0 + LEGEND_PAD;
        draw_swatch(area, e.swatch, (x, x + LEGEND_SWATCH), y)?;
        area.draw(&Text::new(
            e.label.clone(),
            (x + LEGEND_SWATCH + SWATCH_GAP, y),
            text_style.clone(),
        ))?;
    }
    Ok(())
}

// ------------------------------------------------------------------- axes

/// Whether `v` can be drawn.
fn plottable(v: f64) -> bool {
    v.is_finite() && v.abs() <= MAX_PLOTTED
}

/// The range of the plottable `values`, widened by `pad` of its span on
/// each side; a sensible range when they are constant or there are none.
fn data_range(values: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|&v| plottable(v))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return (-1.0, 1.0);
    }
    let mag = lo.abs().max(hi.abs());
    if mag < 1e-200 {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    if span <= 1e-9 * mag {
        // Constant (to rounding): a range of ±5 % around it.
        let half = 0.05 * mag;
        return (lo - half, hi + half);
    }
    (lo - pad * span, hi + pad * span)
}

/// Widens one of the two ranges so that `x span / y span == aspect`.
fn equalise(xr: &mut (f64, f64), yr: &mut (f64, f64), aspect: f64) {
    let (dx, dy) = (xr.1 - xr.0, yr.1 - yr.0);
    if dx / dy < aspect {
        let grow = (dy * aspect - dx) / 2.0;
        *xr = (xr.0 - grow, xr.1 + grow);
    } else {
        let grow = (dx / aspect - dy) / 2.0;
        *yr = (yr.0 - grow, yr.1 + grow);
    }
}

/// How tick labels of one axis are written: a common power of ten moved
/// into the axis title when the values are very small or large, and enough
/// decimals to tell ticks apart.
struct AxisFormat {
    /// Power of ten moved into the axis description (0: none).
    exp: i32,
    /// Decimals of the scaled tick labels.
    decimals: usize,
}

impl AxisFormat {
    fn new(lo: f64, hi: f64) -> Self {
        let mag = lo.abs().max(hi.abs());
        let exp = if mag > 0.0 && !(1e-2..1e4).contains(&mag) {
            mag.log10().floor() as i32
        } else {
            0
        };
        let scale = 10f64.powi(exp);
        // Ticks are about a tenth of the span apart.
        let step = (hi - lo) / scale / 10.0;
        let decimals = if step > 0.0 && step.is_finite() {
            (-step.log10().floor()).clamp(0.0, 8.0) as usize
        } else {
            2
        };
        Self { exp, decimals }
    }

    fn format(&self, v: f64) -> String {
        let scaled = v / 10f64.powi(self.exp);
        let text = format!("{scaled:.*}", self.decimals);
        // No "-0.00".
        if text
            .trim_start_matches('-')
            .chars()
            .all(|c| c == '0' || c == '.')
        {
            text.trim_start_matches('-').to_string()
        } else {
            text
        }
    }

    /// `desc` with the common factor in its unit, e.g. "v (m)" →
    /// "v (10⁻⁴ m)" (or appended when `desc` has no unit in parentheses).
    fn describe(&self, desc: &str) -> String {
        if self.exp == 0 {
            return desc.to_string();
        }
        let power = format!("10{}", superscript(self.exp));
        match (desc.rfind('('), desc.ends_with(')')) {
            (Some(open), true) => {
                format!("{}{power} {}", &desc[..=open], &desc[open + 1..])
            }
            _ => format!("{desc} (×{power})"),
        }
    }
}

/// `n` in superscript digits, e.g. -4 → "⁻⁴".
fn superscript(n: i32) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let sign = if n < 0 { "⁻" } else { "" };
    let digits: String = n
        .unsigned_abs()
        .to_string()
        .bytes()
        .map(|b| DIGITS[usize::from(b - b'0')])
        .collect();
    format!("{sign}{digits}")
}

/// Cuts a time series down to at most four points (first, lowest, highest,
/// last) per `buckets`-th of the time range: the same picture at that
/// resolution, with far fewer points for long runs.
fn decimate(points: &[(f64, f64)], (t0, t1): (f64, f64), buckets: usize) -> Vec<(f64, f64)> {
    let width = (t1 - t0) / buckets as f64;
    if points.len() <= 2 * buckets || !width.is_finite() || width <= 0.0 {
        return points.to_vec();
    }
    let bucket = |t: f64| ((t - t0) / width).floor() as i64;
    let mut out = Vec::with_capacity(4 * buckets);
    let mut i = 0;
    while i < points.len() {
        let b = bucket(points[i].0);
        let (start, mut lo, mut hi) = (i, i, i);
        while i < points.len() && bucket(points[i].0) == b {
            if points[i].1 < points[lo].1 {
                lo = i;
            }
            if points[i].1 > points[hi].1 {
                hi = i;
            }
            i += 1;
        }
        let mut keep = [start, lo, hi, i - 1];
        keep.sort_unstable();
        let mut last = None;
        for k in keep {
            if last != Some(k) {
                out.push(points[k]);
                last = Some(k);
            }
        }
    }
    out
}

/// Time buckets for [`decimate`]: about two per pixel column.
const TIME_BUCKETS: usize = 3000;

#[cfg(test)]
mod tests {
    use super::*;

    /// A unique, empty temporary directory, removed on drop.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(tag: &str) -> Self {
            use std::sync::atomic::{AtomicU32, Ordering};
            static N: AtomicU32 = AtomicU32::new(0);
            let nanos = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos());
            let dir = std::env::temp_dir().join(format!(
                "flexloop-plots-{tag}-{}-{nanos}-{}",
                std::process::id(),
                N.fetch_add(1, Ordering::Relaxed)
            ));
            Self(dir)
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = fs::remove_dir_all(&self.0);
        }
    }

    /// `n` samples 1 ms apart: the paper's helix for the first half, its end
    /// point after; a stage switch halfway; sine-wave errors and vibrations.
    fn synthetic(n: usize) -> Vec<Sample> {
        let half = n / 2;
        (0..n)
            .map(|k| {
                let t = k as f64 * 1e-3;
                let u = (k.min(half) as f64 / half as f64).min(1.0);
                let th = 3.0
                    * std::f64::consts::PI
                    * (u - (2.0 * std::f64::consts::PI * u).sin() / (2.0 * std::f64::consts::PI));
                let tip_des = [
                    0.68315 + 0.25 * th.cos(),
                    0.25 * th.sin(),
                    0.04453 + 0.025 * th / std::f64::consts::TAU,
                ];
                let w = 2.0 * std::f64::consts::PI * 5.0;
                let decay = (-2.0 * t).exp();
                let e = 0.01 * decay * (w * t).sin();
                Sample {
                    t,
                    q: [th * 0.3 + e, 1.0 + e * 2.0, -2.0 + e * 3.0],
                    qd: [0.3, 0.0, e * w],
                    q_des: [th * 0.3, 1.0, -2.0],
                    qd_des: [0.3, 0.0, 0.0],
                    tip: [tip_des[0] + e, tip_des[1] - e, tip_des[2] + 0.5 * e],
                    tip_vel: [e * w, 0.0, 0.0],
                    tip_des,
                    tip_vel_des: [0.0; 3],
                    torque: [10.0 * (w * t).sin(), 40.0 + 5.0 * (w * t).cos(), 3.0],
                    stage: if k < half { 1 } else { 2 },
                    link2_tip_v: 1e-4 * decay * (w * t).sin(),
                    link2_tip_v_rate: 1e-4 * w * decay * (w * t).cos(),
                    link3_tip_slope: 2e-3 * decay * (3.0 * w * t).sin(),
                    link3_tip_slope_rate: 0.5 * decay * (3.0 * w * t).cos(),
                    ..Sample::default()
                }
            })
            .collect()
    }

    fn check_files(paths: &[PathBuf], dir: &Path) {
        assert_eq!(paths.len(), 2 * FIGURE_NAMES.len());
        for stem in FIGURE_NAMES {
            for ext in ["png", "svg"] {
                let path = dir.join(format!("{stem}.{ext}"));
                assert!(paths.contains(&path), "{} not returned", path.display());
                let bytes = fs::read(&path).unwrap();
                assert!(
                    bytes.len() > 10_000,
                    "{} is only {} bytes",
                    path.display(),
                    bytes.len()
                );
                if ext == "png" {
                    assert!(
                        bytes.starts_with(b"\x89PNG\r\n\x1a\n"),
                        "{} is not a PNG",
                        path.display()
                    );
                } else {
                    let text = String::from_utf8(bytes).unwrap();
                    assert!(text.contains("<svg"), "{} is not an SVG", path.display());
                    assert!(
                        text.contains("Joint")
                            || text.contains("Desired")
                            || text.contains("Flexible")
                    );
                }
            }
        }
    }

    #[test]
    fn writes_every_figure_as_png_and_svg() {
        let tmp = TempDir::new("all");
        let dir = tmp.0.join("nested/out");
        let paths = tracking_figures(&synthetic(600), "synthetic case", &dir).unwrap();
        check_files(&paths, &dir);
    }

    /// `FLEXLOOP_PLOT_DIR=/some/dir cargo test -p flexloop --lib -- --ignored
    /// plots::tests::figures_for_inspection` keeps the figures of the
    /// synthetic, the odd and the one-sample data there, in subdirectories.
    #[test]
    #[ignore = "writes into FLEXLOOP_PLOT_DIR for a person to look at"]
    fn figures_for_inspection() {
        let dir =
            PathBuf::from(std::env::var_os("FLEXLOOP_PLOT_DIR").expect("set FLEXLOOP_PLOT_DIR"));
        tracking_figures(&synthetic(3000), "synthetic case", &dir.join("synthetic")).unwrap();
        tracking_figures(&odd_samples(), LONG_TITLE, &dir.join("odd")).unwrap();
        tracking_figures(&synthetic(1), "one sample", &dir.join("one")).unwrap();
    }

    #[test]
    fn empty_input_is_an_error() {
        let tmp = TempDir::new("empty");
        let err = tracking_figures(&[], "empty", &tmp.0).unwrap_err();
        assert!(err.to_string().contains("no samples"), "{err}");
        assert!(!tmp.0.exists(), "nothing should be written");
    }

    #[test]
    fn odd_data_does_not_panic() {
        let samples = odd_samples();
        let tmp = TempDir::new("odd");
        let paths = tracking_figures(&samples, LONG_TITLE, &tmp.0).unwrap();
        check_files(&paths, &tmp.0);
        // A single sample, too.
        let tmp1 = TempDir::new("one");
        let paths = tracking_figures(&samples[..1], "one sample", &tmp1.0).unwrap();
        assert_eq!(paths.len(), 8);
    }

    const LONG_TITLE: &str = "odd data: NaN, ±inf, constant, tiny and huge values, all in \
        stage 2, under a title far too long for one line at the figure title's usual size";

    /// Synthetic samples spoilt with NaN, infinite, constant, tiny and huge
    /// values, all in stage 2.
    fn odd_samples() -> Vec<Sample> {
        let mut samples = synthetic(300);
        for (k, s) in samples.iter_mut().enumerate() {
            // NaN and infinite stretches, constant and huge series.
            if k % 37 == 0 {
                s.q[0] = f64::NAN;
                s.tip[1] = f64::INFINITY;
                s.link2_tip_v = f64::NEG_INFINITY;
            }
            s.torque = [5.0, 0.0, 1e-250];
            s.link3_tip_slope = 1e200;
            s.link3_tip_slope_rate = f64::NAN;
            s.stage = 2;
        }
        samples[10].t = f64::NAN;
        samples
    }

    #[test]
    fn unwritable_directory_is_an_error_naming_it() {
        let tmp = TempDir::new("blocked");
        fs::create_dir_all(&tmp.0).unwrap();
        let file = tmp.0.join("not-a-dir");
        fs::write(&file, b"x").unwrap();
        let err = tracking_figures(&synthetic(50), "blocked", &file.join("sub")).unwrap_err();
        assert!(format!("{err:#}").contains("not-a-dir"), "{err:#}");
    }

    #[test]
    fn decimation_keeps_the_extremes_and_ends() {
        let pts: Vec<(f64, f64)> = (0..20_000)
            .map(|k| {
                let t = k as f64 * 1e-3;
                (t, (37.0 * t).sin() + if k == 12_345 { 5.0 } else { 0.0 })
            })
            .collect();
        let out = decimate(&pts, (0.0, 20.0), 1000);
        assert!(out.len() <= 4000, "{}", out.len());
        assert_eq!(out.first(), pts.first());
        assert_eq!(out.last(), pts.last());
        assert!(out.contains(&pts[12_345]));
        assert!(out.windows(2).all(|w| w[0].0 < w[1].0));
        // Short series are left alone.
        assert_eq!(decimate(&pts[..100], (0.0, 0.1), 1000), pts[..100].to_vec());
    }

    #[test]
    fn ranges_are_sensible() {
        assert_eq!(data_range([].into_iter(), 0.1), (-1.0, 1.0));
        assert_eq!(
            data_range([f64::NAN, f64::INFINITY].into_iter(), 0.1),
            (-1.0, 1.0)
        );
        assert_eq!(data_range([0.0, 0.0].into_iter(), 0.1), (-1.0, 1.0));
        let (lo, hi) = data_range([2.0, 2.0].into_iter(), 0.1);
        assert!(lo < 2.0 && hi > 2.0);
        assert_eq!(
            data_range([0.0, 1.0, f64::NAN].into_iter(), 0.0),
            (0.0, 1.0)
        );
        let f = AxisFormat::new(-2e-4, 2e-4);
        assert_eq!(f.exp, -4);
        assert_eq!(f.format(1e-4), "1.0");
        assert_eq!(f.describe("v (m)"), "v (10⁻⁴ m)");
        assert_eq!(f.describe("v"), "v (×10⁻⁴)");
        assert_eq!(AxisFormat::new(0.0, 2e5).describe("τ (N m)"), "τ (10⁵ N m)");
        assert_eq!(AxisFormat::new(0.0, 3.0).format(-0.0001), "0.0");
    }

    /// Three histograms of a few thousand synthetic latencies each (a base,
    /// an exponential body and rare spikes), as `.hgrm` text.
    fn synthetic_hgrms() -> Vec<(String, String)> {
        // (name, base µs, body mean µs, spike every n samples, spike µs)
        let specs = [
            ("plant_wakeup", 4.0, 3.0, 400, 180.0),
            ("round_trip", 22.0, 9.0, 250, 650.0),
            ("control_law", 1.5, 0.4, 900, 35.0),
        ];
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut uniform = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        specs
            .iter()
            .enumerate()
            .map(|(i, &(name, base, mean, every, spike))| {
                let mut h = flexloop_rt::LatencyHistogram::new(name);
                for k in 0..3000 + 1000 * i {
                    let mut us = base - mean * (1.0 - uniform()).ln();
                    if k % every == every / 2 {
                        us += spike * (0.5 + uniform());
                    }
                    h.record((us * 1e3) as u64);
                }
                (name.to_string(), h.to_hgrm())
            })
            .collect()
    }

    fn synthetic_curves() -> Vec<(String, Vec<(f64, f64)>)> {
        synthetic_hgrms()
            .into_iter()
            .map(|(name, text)| (name, hgrm_points(&text)))
            .collect()
    }

    fn check_latency_files(paths: &[PathBuf], dir: &Path, names: &[&str]) {
        let expected: Vec<PathBuf> = ["png", "svg"]
            .iter()
            .map(|ext| dir.join(format!("{LATENCY_FIGURE_NAME}.{ext}")))
            .collect();
        assert_eq!(paths, expected.as_slice());
        let png = fs::read(&paths[0]).unwrap();
        assert!(png.len() > 10_000, "the PNG is only {} bytes", png.len());
        assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "not a PNG");
        let svg = fs::read_to_string(&paths[1]).unwrap();
        assert!(svg.len() > 10_000, "the SVG is only {} bytes", svg.len());
        assert!(svg.contains("<svg"), "not an SVG");
        for label in ["0%", "90%", "99%", "99.9%", "99.99%", "99.999%"] {
            assert!(
                svg.lines().any(|l| l.trim() == label),
                "no tick label {label}"
            );
        }
        for name in names {
            assert!(svg.contains(name), "no legend entry {name}");
        }
    }

    #[test]
    fn latency_figure_writes_png_and_svg() {
        let curves = synthetic_curves();
        let tmp = TempDir::new("latency");
        let dir = tmp.0.join("nested/out");
        let paths = latency_figure(&curves, "synthetic histograms", &dir).unwrap();
        check_latency_files(&paths, &dir, &["plant_wakeup", "round_trip", "control_law"]);
        // Their values span more than two decades: a log latency axis.
        let chart = LatencyChart::new(&curves, "t");
        assert!(chart.y.log);
        assert_eq!(chart.x_decades, 5);
        assert!(chart.lines.iter().all(|l| !l.points.is_empty()));
    }

    #[test]
    fn latency_figure_odd_curves() {
        // A narrow range (linear axis), a curve with nothing usable, a
        // single point, NaN, ±inf and percentiles at or above 1, a curve
        // reaching 99.99999 %.
        let curves = vec![
            (
                "narrow".to_string(),
                vec![(0.0, 20.0), (0.5, 21.0), (0.9, 25.0), (0.999, 40.0)],
            ),
            ("unusable".to_string(), vec![(1.0, 5.0), (0.5, f64::NAN)]),
            ("one point".to_string(), vec![(0.99, 30.0)]),
            ("zero".to_string(), vec![(0.0, 0.0), (0.5, 0.0)]),
            (
                "spoilt".to_string(),
                vec![
                    (0.0, 22.0),
                    (f64::NAN, 23.0),
                    (0.9, f64::INFINITY),
                    (0.99, 28.0),
                    (0.999_999_9, 55.0),
                    (1.0, 60.0),
                    (1.5, 70.0),
                ],
            ),
        ];
        let chart = LatencyChart::new(&curves, "odd");
        assert!(!chart.y.log, "20..55 µs is under two decades");
        assert_eq!(chart.x_decades, 7);
        assert_eq!(chart.lines[1].label, "unusable (no data)");
        assert_eq!(chart.lines[4].points.len(), 3);
        let tmp = TempDir::new("latency-odd");
        let paths = latency_figure(&curves, LONG_TITLE, &tmp.0).unwrap();
        check_latency_files(&paths, &tmp.0, &["narrow", "unusable", "one point"]);
    }

    #[test]
    fn latency_figure_without_data_is_an_error() {
        let tmp = TempDir::new("latency-empty");
        let err = latency_figure(&[], "empty", &tmp.0).unwrap_err();
        assert!(err.to_string().contains("no latency curves"), "{err}");
        let useless = vec![
            ("none".to_string(), vec![]),
            (
                "at 100 %".to_string(),
                vec![(1.0, 3.0), (0.5, f64::NAN), (0.9, f64::NEG_INFINITY)],
            ),
        ];
        let err = latency_figure(&useless, "useless", &tmp.0).unwrap_err();
        assert!(err.to_string().contains("no latency points"), "{err}");
        assert!(!tmp.0.exists(), "nothing should be written");
    }

    #[test]
    fn hgrm_points_reads_the_rows() {
        for (name, text) in synthetic_hgrms() {
            let points = hgrm_points(&text);
            // One point per row: the lines between the header and the footer.
            let rows = text
                .lines()
                .skip(1)
                .take_while(|l| !l.starts_with('#'))
                .filter(|l| !l.trim().is_empty())
                .count();
            assert_eq!(points.len(), rows, "{name}");
            assert!(points.len() > 50, "{name}: {}", points.len());
            assert!(
                points
                    .windows(2)
                    .all(|w| w[0].0 <= w[1].0 && w[0].1 <= w[1].1),
                "{name}: percentiles and values ascend"
            );
            let (first, last) = (points[0], points[points.len() - 1]);
            assert!(first.0 < 0.01 && first.1 > 0.0, "{name}: {first:?}");
            assert_eq!(last.0, 1.0, "{name}: the 100 % row");
            assert!(points[..points.len() - 1].iter().all(|p| p.0 < 1.0));
            // The values are those of the rows' first column.
            let max: f64 = text
                .lines()
                .find_map(|l| l.strip_prefix("#[Max     ="))
                .and_then(|l| l.split(',').next())
                .map(|v| v.trim().parse().unwrap())
                .unwrap();
            assert!(
                (last.1 - max).abs() <= 1e-3 * max,
                "{name}: {last:?} vs {max}"
            );
            // Junk, blank and comment lines before the table, and anything
            // after its footer, change nothing.
            let noisy = format!(
                "# a comment\nnot a row\n1.0 x 3\n\n{text}\n  Value Percentile\n1.0 0.5 3 2.0\n"
            );
            assert_eq!(hgrm_points(&noisy), points, "{name}");
        }
        assert!(hgrm_points("").is_empty());
        assert_eq!(
            hgrm_points("1.5 0.25 3 1.33\n2 NaN 4\ninf 0.5 5\n3 1.5 6\n4 0.75 7 4.00\n"),
            vec![(0.25, 1.5), (0.75, 4.0)]
        );
    }

    #[test]
    fn latency_axis_ticks_and_labels() {
        assert_eq!(
            (0..=6).map(percentile_label).collect::<Vec<_>>(),
            ["0%", "90%", "99%", "99.9%", "99.99%", "99.999%", "99.9999%"]
        );
        assert_eq!(log_label(0.0), "1");
        assert_eq!(log_label(2f64.log10() - 2.0), "0.02");
        assert_eq!(log_label(5f64.log10() + 2.0), "500");
        assert_eq!(log_label(4.0), "10000");
        assert_eq!(log_label(7.0), "10⁷");
        assert_eq!(log_label(2f64.log10() - 5.0), "2·10⁻⁵");
        let log = LatencyAxis::new(1.5, 900.0);
        assert!(log.log);
        assert_eq!(log.range, (0.0, 3.0));
        assert_eq!(log.bold.len(), 3 * 3 + 1);
        let lin = LatencyAxis::new(20.0, 55.0);
        assert!(!lin.log);
        assert_eq!(lin.range.0, 0.0);
        assert!(
            lin.bold.len() >= 5 && lin.bold.len() <= 12,
            "{:?}",
            lin.bold
        );
        assert_eq!(lin.label(lin.bold[1]), "10");
        let zero = LatencyAxis::new(0.0, 0.0);
        assert!(zero.range.0 < 0.0 && zero.range.1 > 0.0, "{:?}", zero.range);
        let negative = LatencyAxis::new(-5.0, -1.0);
        assert!(!negative.log && negative.range.0 < -5.0 && negative.range.1 > -1.0);
        let tight = LatencyAxis::new(1000.0, 1010.0);
        assert!(tight.range.0 > 990.0 && tight.range.1 < 1020.0);
        assert_eq!(tight.format.decimals, 0, "{:?}", tight.bold);
        assert_eq!(tight.label(1002.0), "1002");
        let quarters = LatencyAxis::new(0.5, 1.8);
        assert!(quarters.bold.contains(&0.25), "{:?}", quarters.bold);
        assert_eq!(quarters.label(0.25), "0.25");
        assert_eq!(quarters.label(1.0), "1.00");
    }

    #[test]
    fn legend_goes_where_the_lines_are_not() {
        let dim = (1000, 600);
        let size = (200, 100);
        // Nothing, or a line along the bottom: top left.
        assert_eq!(quietest_corner(dim, size, &[]), (16, 14));
        assert_eq!(
            quietest_corner(dim, size, &[vec![(0, 590), (1000, 590)]]),
            (16, 14)
        );
        // A line from the top left down to the bottom right, then a line
        // across the top: the other corners in turn.
        let diagonal = vec![(0, 0), (1000, 600)];
        assert_eq!(
            quietest_corner(dim, size, std::slice::from_ref(&diagonal)),
            (784, 14)
        );
        let top = vec![(0, 20), (1000, 20)];
        assert_eq!(quietest_corner(dim, size, &[diagonal, top]), (16, 486));
    }

    /// `FLEXLOOP_PLOT_DIR=/some/dir cargo test -p flexloop --lib -- --ignored
    /// plots::tests::latency_figures_for_inspection` keeps the latency
    /// figures of the synthetic and the odd curves there.
    #[test]
    #[ignore = "writes into FLEXLOOP_PLOT_DIR for a person to look at"]
    fn latency_figures_for_inspection() {
        let dir =
            PathBuf::from(std::env::var_os("FLEXLOOP_PLOT_DIR").expect("set FLEXLOOP_PLOT_DIR"));
        latency_figure(
            &synthetic_curves(),
            "synthetic histograms",
            &dir.join("latency"),
        )
        .unwrap();
        let narrow = vec![
            (
                "narrow".to_string(),
                vec![(0.0, 20.0), (0.5, 21.0), (0.9, 25.0), (0.999, 40.0)],
            ),
            ("unusable".to_string(), vec![(1.0, 5.0)]),
            ("one point".to_string(), vec![(0.99, 30.0)]),
            (
                "deep tail".to_string(),
                vec![(0.0, 22.0), (0.99, 28.0), (0.999_999_9, 55.0)],
            ),
        ];
        latency_figure(&narrow, LONG_TITLE, &dir.join("latency_odd")).unwrap();
        // Six curves with the process's histogram names, over eight decades.
        let names = [
            "plant_wakeup",
            "round_trip",
            "plant_integration",
            "controller_state_latency",
            "control_law",
            "controller_total",
        ];
        let base = synthetic_curves();
        let six: Vec<(String, Vec<(f64, f64)>)> = names
            .iter()
            .enumerate()
            .map(|(i, name)| {
                let scale = 10f64.powi(i as i32 - 2);
                let points = base[i % 3].1.iter().map(|&(p, v)| (p, v * scale)).collect();
                (name.to_string(), points)
            })
            .collect();
        latency_figure(&six, "six histograms", &dir.join("latency_six")).unwrap();
    }
}
