//! The latency chart: every histogram's percentile curve on
//! HdrHistogram's 1/(1 - p) axis, with the legend where the lines are not.

use super::*;

// ---------------------------------------------------------------- latency

/// Colours of the latency curves: Tableau 10, starting with [`PALETTE`]
/// (the pale olive and cyan left out).
pub(super) const CURVE_PALETTE: [RGBColor; 8] = [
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
pub(super) const X_DECADES: (i32, i32) = (5, 16);

/// The latency figure: its lines in chart coordinates, x = log₁₀ of
/// 1/(1 − percentile), y = latency or its log₁₀.
pub(super) struct LatencyChart<'a> {
    pub(super) title: &'a str,
    pub(super) lines: Vec<Line>,
    /// The x axis ends at 10^x_decades.
    pub(super) x_decades: i32,
    pub(super) y: LatencyAxis,
}

/// The latency axis: its range, grid and labels in chart coordinates.
pub(super) struct LatencyAxis {
    /// Log₁₀ of the latency is plotted (else the latency).
    pub(super) log: bool,
    pub(super) range: (f64, f64),
    /// Labelled ticks (bold grid lines).
    pub(super) bold: Vec<f64>,
    /// Light grid lines.
    pub(super) light: Vec<f64>,
    /// Labels and title of a linear axis.
    pub(super) format: AxisFormat,
}

impl<'a> LatencyChart<'a> {
    pub(super) fn new(curves: &[(String, Vec<(f64, f64)>)], title: &'a str) -> Self {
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
    pub(super) fn new(lo: f64, hi: f64) -> Self {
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
    pub(super) fn label(&self, v: f64) -> String {
        if self.log {
            log_label(v)
        } else {
            self.format.format(v)
        }
    }

    pub(super) fn desc(&self) -> String {
        if self.log {
            "latency (µs, log scale)".into()
        } else {
            self.format.describe("latency (µs)")
        }
    }
}

/// The tick step of about `n` intervals across `range`: 1, 2, 2.5 or 5
/// times a power of ten.
pub(super) fn nice_step((lo, hi): (f64, f64), n: u32) -> f64 {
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
pub(super) fn ticks_on((lo, hi): (f64, f64), step: f64, skip: i64) -> Vec<f64> {
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (first..=last)
        .filter(|k| skip <= 1 || k % skip != 0)
        .map(|k| k as f64 * step)
        .collect()
}

/// Decimals needed to write multiples of `step` exactly (at most 8).
pub(super) fn decimals_of(step: f64) -> usize {
    (0..8)
        .find(|&d| {
            let scaled = step * 10f64.powi(d as i32);
            (scaled - scaled.round()).abs() < 1e-6 * scaled.abs().max(1.0)
        })
        .unwrap_or(8)
}

/// The label of a log-axis tick at log₁₀ value `v`: plain digits from
/// 0.001 to 100000 ("0.02", "500", "10000"), else "10⁶" or "2·10⁶".
pub(super) fn log_label(v: f64) -> String {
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
pub(super) fn percentile_label(n: i32) -> String {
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
pub(super) const LEGEND_PAD: i32 = 12;
pub(super) const LEGEND_ROW: i32 = 26;
pub(super) const LEGEND_SWATCH: i32 = 40;

/// Width and height of the legend box of `entries`.
pub(super) fn legend_box_size<DB: DrawingBackend>(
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
pub(super) fn quietest_corner(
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
pub(super) struct TickedAxis {
    pub(super) coord: RangedCoordf64,
    pub(super) bold: Vec<f64>,
    pub(super) light: Vec<f64>,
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
pub(super) fn draw_legend_box<DB: DrawingBackend>(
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
