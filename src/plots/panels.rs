//! The pieces the tracking figures are made of: text styles, panel
//! headers and legends, time panels with the stage shading, the tip's
//! projections and 3D view.

use super::*;

// ----------------------------------------------------------------- panels

pub(super) fn caption_style() -> TextStyle<'static> {
    (FONT, 20).into_font().into()
}

pub(super) fn label_style() -> TextStyle<'static> {
    (FONT, 15).into_font().into()
}

pub(super) fn legend_style() -> TextStyle<'static> {
    (FONT, 16).into_font().into()
}

pub(super) fn axis_desc_style() -> TextStyle<'static> {
    (FONT, 17).into_font().into()
}

/// Space for the y tick labels and description.
pub(super) const Y_LABEL_AREA: u32 = 88;
/// Space for the x tick labels and description.
pub(super) const X_LABEL_AREA: u32 = 46;
/// Margin around each chart.
pub(super) const CHART_MARGIN: u32 = 8;
/// Height of a panel's caption line.
pub(super) const HEADER: u32 = 32;

/// Draws `caption` (left, over the plotting area) and the legend `entries`
/// (right) in a header line of `area`; returns the area below.
pub(super) fn panel_header<DB: DrawingBackend>(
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

pub(super) const SWATCH_W: i32 = 28;
pub(super) const SWATCH_GAP: i32 = 7;
pub(super) const ENTRY_GAP: i32 = 20;

pub(super) fn legend_width<DB: DrawingBackend>(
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
pub(super) fn draw_legend<DB: DrawingBackend>(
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
pub(super) fn draw_swatch<DB: DrawingBackend>(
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
        Swatch::Dot(color) => {
            let c = ((x0 + x1) / 2, y);
            area.draw(&Circle::new(c, 4, color.filled()))?;
            area.draw(&Circle::new(
                c,
                4,
                ShapeStyle::from(&DESIRED).stroke_width(1),
            ))?;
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
pub(super) fn chart_2d<'a, DB: DrawingBackend>(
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
pub(super) fn draw_time_panel<DB: DrawingBackend>(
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
pub(super) fn draw_stages<DB: DrawingBackend>(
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
pub(super) fn draw_line<DB: DrawingBackend, X, Y>(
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
pub(super) fn draw_tip_projection<DB: DrawingBackend>(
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
pub(super) fn draw_endpoints<DB: DrawingBackend>(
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
pub(super) fn draw_tip_3d<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    run: &Run<'_>,
) -> DrawResult<DB> {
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
