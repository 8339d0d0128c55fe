//! The figure of a long run's latency over time: per window (a minute by
//! default), the round trip's median, 99th percentile and largest value
//! and the plant's wake-up p99, and below them the deadline misses.

use super::*;
use crate::record_stream::WindowRow;

/// File stem of [`latency_over_time_figure`]'s output.
pub const OVER_TIME_FIGURE_NAME: &str = "latency_over_time";

struct OverTime<'a> {
    title: &'a str,
    rows: &'a [WindowRow],
}

/// Draws `rows` (a run's windows, in order) as `latency_over_time.png`
/// and `.svg` in `dir`; returns the paths.
///
/// # Errors
/// If there are no rows, or a file cannot be written.
pub fn latency_over_time_figure(
    rows: &[WindowRow],
    title: &str,
    dir: &Path,
) -> Result<Vec<PathBuf>> {
    if rows.is_empty() {
        bail!("no latency windows to plot for {title:?}");
    }
    let fonts = fonts()?;
    fs::create_dir_all(dir)
        .with_context(|| format!("creating the plot directory {}", dir.display()))?;
    let chart = OverTime { title, rows };
    Ok(vec![
        write_png(
            &chart,
            fonts,
            &dir.join(format!("{OVER_TIME_FIGURE_NAME}.png")),
        )?,
        write_svg(&chart, &dir.join(format!("{OVER_TIME_FIGURE_NAME}.svg")))?,
    ])
}

impl OverTime<'_> {
    /// One line of a window's figure against its start time.
    fn line(&self, label: &str, i: usize, dash: Dash, f: fn(&WindowRow) -> f64) -> Line {
        Line {
            label: label.into(),
            color: CURVE_PALETTE[i],
            dash,
            points: self.rows.iter().map(|r| (r.t_start, f(r))).collect(),
        }
    }
}

impl Drawing for OverTime<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let length = self
            .rows
            .get(1)
            .map_or(0.0, |r| r.t_start - self.rows[0].t_start);
        let body = titled(
            root,
            &format!("Latency over time — {}", self.title),
            [
                &format!(
                    "Each point is one window of the run ({length:.0} s apart; a long run's \
                     windows are thinned evenly to at most 2048): its round trip and the \
                     plant's wake-up lateness."
                ),
                "Below: the deadlines missed in each window.",
            ],
        )?;
        let (h, _) = (body.dim_in_pixel().1, ());
        let (top, bottom) = body.split_vertically(h * 3 / 5);
        let t0 = self.rows[0].t_start;
        let t1 = self
            .rows
            .last()
            .map_or(t0 + 1.0, |r| r.t_start)
            .max(t0 + 1e-9);
        let lines = [
            self.line("round trip p50", 0, Dash::Solid, |r| r.round_trip_p50_us),
            self.line("round trip p99", 1, Dash::Solid, |r| r.round_trip_p99_us),
            self.line("round trip max", 3, Dash::Dashed, |r| r.round_trip_max_us),
            self.line("wake-up p99", 2, Dash::Dotted, |r| r.wakeup_p99_us),
        ];
        let entries: Vec<Entry> = lines.iter().map(Entry::of).collect();
        let area = panel_header(&top, "latency per window", &entries)?;
        let ys = lines.iter().flat_map(|l| l.points.iter().map(|p| p.1));
        let (y0, y1) = data_range(ys, 0.06);
        let mut chart = chart_2d(
            &area,
            (t0, t1),
            (y0.min(0.0), y1),
            "time t (s)",
            "latency (µs)",
            (12, 8),
        )?;
        for line in &lines {
            draw_line(&mut chart, line, None)?;
        }
        let misses = self.line("deadline misses", 4, Dash::Solid, |r| r.misses as f64);
        let area = panel_header(&bottom, "deadline misses per window", &[Entry::of(&misses)])?;
        let top_m = misses
            .points
            .iter()
            .map(|p| p.1)
            .fold(0.0, f64::max)
            .max(1.0)
            * 1.15;
        let mut chart = chart_2d(
            &area,
            (t0, t1),
            (0.0, top_m),
            "time t (s)",
            "misses",
            (12, 6),
        )?;
        draw_line(&mut chart, &misses, None)?;
        let style = ShapeStyle::from(&misses.color).filled();
        chart.draw_series(misses.points.iter().map(|&p| Circle::new(p, 3, style)))?;
        Ok(())
    }
}
