//! The scaling figure of `flexloop bench --scaling`: cost of the control
//! step and of one plant period against the element count, and the
//! highest loop rate each element count kept up with.

use super::*;

/// One element count's figures.
#[derive(Debug, Clone, Copy)]
pub struct ScalingPoint {
    /// Elements per link.
    pub elements: usize,
    /// Median control step, µs.
    pub control_step_us: f64,
    /// Median plant period, µs.
    pub plant_period_us: f64,
    /// Highest loop rate that passed, Hz (`None`: none of those tried).
    pub max_rate_hz: Option<f64>,
}

/// File stem of [`scaling_figure`]'s output.
pub const SCALING_FIGURE_NAME: &str = "scaling";

struct ScalingChart<'a> {
    title: &'a str,
    points: &'a [ScalingPoint],
}

/// Draws `points` as `scaling.png` and `.svg` in `dir`; returns the paths.
///
/// # Errors
/// If there are no points, or a file cannot be written.
pub fn scaling_figure(points: &[ScalingPoint], title: &str, dir: &Path) -> Result<Vec<PathBuf>> {
    if points.is_empty() {
        bail!("no scaling points to plot");
    }
    let fonts = fonts()?;
    fs::create_dir_all(dir)
        .with_context(|| format!("creating the plot directory {}", dir.display()))?;
    let chart = ScalingChart { title, points };
    Ok(vec![
        write_png(
            &chart,
            fonts,
            &dir.join(format!("{SCALING_FIGURE_NAME}.png")),
        )?,
        write_svg(&chart, &dir.join(format!("{SCALING_FIGURE_NAME}.svg")))?,
    ])
}

fn ne_axis() -> TickedAxis {
    TickedAxis {
        coord: (0.5..8.5).into(),
        bold: vec![1.0, 2.0, 4.0, 8.0],
        light: (1..=8).map(f64::from).collect(),
    }
}

impl Drawing for ScalingChart<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let body = titled(
            root,
            &format!("Scaling with the element count — {}", self.title),
            [
                "Left: median time of one control step (stage I) and of one plant period \
                 (RK4 substeps of the period), log scale.",
                "Right: the highest loop rate whose deadline-miss ratio stayed within the \
                 bare timer's at the same rate (0: none of those tried).",
            ],
        )?;
        let (left, right) = body.split_horizontally(body.dim_in_pixel().0 / 2);
        // Cost panel.
        let costs = self
            .points
            .iter()
            .flat_map(|p| [p.control_step_us, p.plant_period_us])
            .filter(|v| v.is_finite() && *v > 0.0);
        let (lo, hi) = costs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
        let (lo, hi) = if lo.is_finite() {
            (lo, hi)
        } else {
            (1.0, 10.0)
        };
        // Always logarithmic: the costs span decades.
        let y = LatencyAxis::new(lo.min(hi / 101.0), hi);
        let lines: Vec<Line> = [
            (
                "control step",
                0,
                (|p| p.control_step_us) as fn(&ScalingPoint) -> f64,
            ),
            ("plant period", 1, |p| p.plant_period_us),
        ]
        .into_iter()
        .map(|(label, i, f)| Line {
            label: label.into(),
            color: CURVE_PALETTE[i],
            dash: Dash::nth(i),
            points: self
                .points
                .iter()
                .map(|p| (p.elements as f64, f(p)))
                .filter(|q| q.1 > 0.0 && plottable(q.1))
                .map(|(x, v)| (x, if y.log { v.log10() } else { v }))
                .collect(),
        })
        .collect();
        let entries: Vec<Entry> = lines.iter().map(Entry::of).collect();
        let area = panel_header(&left, "cost per call", &entries)?;
        let y_axis = TickedAxis {
            coord: (y.range.0..y.range.1).into(),
            bold: y.bold.clone(),
            light: y.light.clone(),
        };
        let mut chart = ChartBuilder::on(&area)
            .margin(CHART_MARGIN)
            .margin_right(24)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA)
            .build_cartesian_2d(ne_axis(), y_axis)?;
        let y_fmt = |v: &f64| y.label(*v);
        let x_fmt = |v: &f64| format!("{v:.0}");
        chart
            .configure_mesh()
            .light_line_style(GRID_LIGHT)
            .bold_line_style(GRID_BOLD)
            .axis_style(TEXT_GREY)
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .x_desc("elements per link (NE)")
            .y_desc(if y.log {
                "time (µs, log scale)"
            } else {
                "time (µs)"
            })
            .label_style(label_style())
            .axis_desc_style(axis_desc_style())
            .draw()?;
        for line in &lines {
            draw_line(&mut chart, line, None)?;
            let style = ShapeStyle::from(&line.color).filled();
            chart.draw_series(line.points.iter().map(|&p| Circle::new(p, 5, style)))?;
        }
        // Rate panel.
        let rates: Vec<(f64, f64)> = self
            .points
            .iter()
            .map(|p| (p.elements as f64, p.max_rate_hz.unwrap_or(0.0) / 1e3))
            .collect();
        let top = rates.iter().map(|r| r.1).fold(0.0, f64::max).max(1.0) * 1.15;
        let line = Line {
            label: "highest rate that passed".into(),
            color: CURVE_PALETTE[3],
            dash: Dash::Solid,
            points: rates.clone(),
        };
        let area = panel_header(&right, "highest loop rate", &[Entry::of(&line)])?;
        let mut chart = chart_2d(
            &area,
            (0.5, 8.5),
            (0.0, top),
            "elements per link (NE)",
            "rate (kHz)",
            (8, 8),
        )?;
        draw_line(&mut chart, &line, None)?;
        let style = ShapeStyle::from(&line.color).filled();
        chart.draw_series(rates.iter().map(|&p| Circle::new(p, 6, style)))?;
        let note = TextStyle::from((FONT, 15).into_font()).color(&TEXT_GREY);
        chart.draw_series(rates.iter().map(|&(x, r)| {
            EmptyElement::at((x, r)) + Text::new(format!("{:.3} kHz", r), (8, -22), note.clone())
        }))?;
        Ok(())
    }
}
