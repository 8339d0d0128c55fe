//! A map over a grid of two parameters: one cell per grid point coloured
//! by a positive value on a log scale (viridis, with a colour bar),
//! flagged cells in grey, a region's boundary drawn along the cell edges,
//! dots on the cells outside it, and labelled markers. `flexloop sweep`
//! draws its peak tip error over the model's mass and stiffness scales
//! with it.

use super::*;
use plotters::style::colors::colormaps::{ColorMap, ViridisRGB};

/// A map to draw: `x` and `y` are the grid's values (ascending, evenly
/// spaced), every per-cell vector is `y`-major (`i_y * x.len() + i_x`).
#[derive(Debug, Clone)]
pub struct Heatmap {
    /// Figure title.
    pub title: String,
    /// Two subtitle lines.
    pub subtitle: [String; 2],
    /// x axis description.
    pub x_desc: String,
    /// y axis description.
    pub y_desc: String,
    /// What the colour shows, with its unit (the colour bar's title).
    pub value_desc: String,
    /// x values of the columns.
    pub x: Vec<f64>,
    /// y values of the rows.
    pub y: Vec<f64>,
    /// The value of each cell (`None`, or not positive and finite: drawn
    /// white).
    pub values: Vec<Option<f64>>,
    /// Cells drawn grey instead of by value.
    pub flagged: Vec<bool>,
    /// What a grey cell means (legend).
    pub flagged_label: String,
    /// Cells inside the region; its boundary is drawn between cells that
    /// differ, and the cells outside get a dot.
    pub inside: Vec<bool>,
    /// Legend of the boundary line.
    pub boundary_label: String,
    /// Legend of the dots.
    pub outside_label: String,
    /// Labelled points (filled or hollow squares).
    pub markers: Vec<Marker>,
}

/// A labelled point on a [`Heatmap`].
#[derive(Debug, Clone)]
pub struct Marker {
    /// Where (x).
    pub x: f64,
    /// Where (y).
    pub y: f64,
    /// Its label, drawn beside it.
    pub label: String,
    /// Filled (white) or hollow.
    pub filled: bool,
}

const FLAGGED: RGBColor = RGBColor(185, 185, 185);
const COLOUR_BAR_W: u32 = 210;

/// Draws `map` as `<stem>.png` and `<stem>.svg` in `dir`; returns the
/// paths.
///
/// # Errors
/// If a per-cell vector does not have one entry per cell, an axis is
/// empty, or a file cannot be written.
pub fn heatmap_figure(map: &Heatmap, stem: &str, dir: &Path) -> Result<Vec<PathBuf>> {
    let cells = map.x.len() * map.y.len();
    if cells == 0 {
        bail!("no cells to map for {:?}", map.title);
    }
    for (name, n) in [
        ("values", map.values.len()),
        ("flagged", map.flagged.len()),
        ("inside", map.inside.len()),
    ] {
        if n != cells {
            bail!("{name} has {n} entries for {cells} cells");
        }
    }
    let fonts = fonts()?;
    fs::create_dir_all(dir)
        .with_context(|| format!("creating the plot directory {}", dir.display()))?;
    let chart = Chart {
        map,
        scale: LogScale::of(map),
    };
    Ok(vec![
        write_png(&chart, fonts, &dir.join(format!("{stem}.png")))?,
        write_svg(&chart, &dir.join(format!("{stem}.svg")))?,
    ])
}

/// The colour scale: log10 of the values from `lo` to `hi`.
struct LogScale {
    lo: f64,
    hi: f64,
}

impl LogScale {
    fn of(map: &Heatmap) -> Self {
        let logs = map
            .values
            .iter()
            .zip(&map.flagged)
            .filter(|(_, f)| !**f)
            .filter_map(|(v, _)| v.filter(|v| *v > 0.0 && plottable(*v)).map(f64::log10));
        let (lo, hi) = logs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
        match (lo.is_finite(), hi - lo) {
            (false, _) => Self { lo: -3.0, hi: 0.0 },
            // Constant: a decade around it.
            (true, span) if span < 1e-9 => Self {
                lo: lo - 0.5,
                hi: hi + 0.5,
            },
            _ => Self { lo, hi },
        }
    }

    fn colour(&self, v: f64) -> RGBColor {
        let h = ((v.log10() - self.lo) / (self.hi - self.lo)).clamp(0.0, 1.0);
        ViridisRGB.get_color(h as f32)
    }
}

struct Chart<'a> {
    map: &'a Heatmap,
    scale: LogScale,
}

/// Half the spacing of evenly spaced `v` (a tenth of the value for one).
fn half_step(v: &[f64]) -> f64 {
    match v {
        [a, b, ..] => (b - a) / 2.0,
        [a] => 0.05 * a.abs().max(1e-9),
        [] => 0.5,
    }
}

impl Drawing for Chart<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let m = self.map;
        root.fill(&WHITE)?;
        let body = titled(root, &m.title, [&m.subtitle[0], &m.subtitle[1]])?;
        let (w, _) = body.dim_in_pixel();
        let (left, right) = body.split_horizontally(w - COLOUR_BAR_W);
        let entries = [
            Entry {
                swatch: Swatch::Line(DESIRED, Dash::Solid),
                label: m.boundary_label.clone(),
            },
            Entry {
                swatch: Swatch::Dot(WHITE),
                label: m.outside_label.clone(),
            },
            Entry {
                swatch: Swatch::Fill(FLAGGED),
                label: m.flagged_label.clone(),
            },
        ];
        let area = panel_header(&left, "", &entries)?;
        let (hx, hy) = (half_step(&m.x), half_step(&m.y));
        let xr = (m.x[0] - hx, m.x[m.x.len() - 1] + hx);
        let yr = (m.y[0] - hy, m.y[m.y.len() - 1] + hy);
        let mut chart = chart_2d(&area, xr, yr, &m.x_desc, &m.y_desc, (15, 11))?;
        let nx = m.x.len();
        let cell = |i: usize| (m.x[i % nx], m.y[i / nx]);
        chart.draw_series((0..m.values.len()).map(|i| {
            let (x, y) = cell(i);
            let colour = match (m.flagged[i], m.values[i]) {
                (true, _) => FLAGGED,
                (false, Some(v)) if v > 0.0 && plottable(v) => self.scale.colour(v),
                _ => WHITE,
            };
            Rectangle::new([(x - hx, y - hy), (x + hx, y + hy)], colour.filled())
        }))?;
        // Dots on the cells outside the region.
        let outside: Vec<(f64, f64)> = (0..m.values.len())
            .filter(|&i| !m.inside[i])
            .map(cell)
            .collect();
        let ring = ShapeStyle::from(&DESIRED).stroke_width(1);
        for style in [WHITE.filled(), ring] {
            chart.draw_series(outside.iter().map(|&p| Circle::new(p, 4, style)))?;
        }
        // The boundary, along the edges between cells that differ: white
        // under black, to show on every colour.
        let mut edges = Vec::new();
        for i in 0..m.values.len() {
            let (x, y) = cell(i);
            if i % nx + 1 < nx && m.inside[i] != m.inside[i + 1] {
                edges.push([(x + hx, y - hy), (x + hx, y + hy)]);
            }
            if i + nx < m.values.len() && m.inside[i] != m.inside[i + nx] {
                edges.push([(x - hx, y + hy), (x + hx, y + hy)]);
            }
        }
        for (colour, width) in [(WHITE, 7), (DESIRED, 3)] {
            let style = ShapeStyle::from(&colour).stroke_width(width);
            chart.draw_series(edges.iter().map(|e| PathElement::new(e.to_vec(), style)))?;
        }
        let label = TextStyle::from((FONT, 18).into_font().style(FontStyle::Bold))
            .pos(Pos::new(HPos::Left, VPos::Center));
        for mk in &m.markers {
            let fill = if mk.filled {
                WHITE.filled()
            } else {
                WHITE.mix(0.0).filled()
            };
            let outline = ShapeStyle::from(&DESIRED).stroke_width(3);
            let at = EmptyElement::at((mk.x, mk.y));
            chart.draw_series(std::iter::once(
                at + Rectangle::new([(-9, -9), (9, 9)], fill)
                    + Rectangle::new([(-9, -9), (9, 9)], outline),
            ))?;
            // The label on a white box beside it.
            let text_w = area.estimate_text_size(&mk.label, &label)?.0 as i32;
            chart.draw_series(std::iter::once(
                EmptyElement::at((mk.x, mk.y))
                    + Rectangle::new([(14, -13), (22 + text_w, 13)], WHITE.mix(0.85).filled())
                    + Text::new(mk.label.clone(), (18, 0), label.clone()),
            ))?;
        }
        self.draw_colour_bar(&right)
    }
}

impl Chart<'_> {
    /// The colour bar: the scale's gradient with log-scale ticks.
    fn draw_colour_bar<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let (lo, hi) = (self.scale.lo, self.scale.hi);
        let area = area.margin(HEADER + 2, X_LABEL_AREA + CHART_MARGIN, 0, 0);
        let (_, h) = area.dim_in_pixel();
        let style = caption_style().pos(Pos::new(HPos::Left, VPos::Top));
        for (line, y) in [(self.map.value_desc.as_str(), 0), ("log scale", 24)] {
            area.draw(&Text::new(line.to_string(), (0, y), style.clone()))?;
        }
        let (top, bottom, x0, x1) = (58, h as i32 - 8, 8, 42);
        let steps = (bottom - top).max(1);
        for k in 0..steps {
            let v = lo + (hi - lo) * f64::from(steps - k) / f64::from(steps);
            let c = self.scale.colour(10f64.powf(v));
            area.draw(&Rectangle::new(
                [(x0, top + k), (x1, top + k + 1)],
                c.filled(),
            ))?;
        }
        area.draw(&Rectangle::new(
            [(x0, top), (x1, bottom)],
            ShapeStyle::from(&TEXT_GREY).stroke_width(1),
        ))?;
        // Ticks at log positions, labelled with the values they stand for.
        let axis = LatencyAxis::new(10f64.powf(lo), 10f64.powf(hi));
        let ticks: Vec<(f64, String)> = if axis.log {
            axis.bold.iter().map(|&t| (t, log_label(t))).collect()
        } else {
            let linear = axis.bold.iter().filter(|v| **v > 0.0);
            linear.map(|&v| (v.log10(), axis.label(v))).collect()
        };
        let text = label_style().pos(Pos::new(HPos::Left, VPos::Center));
        for (t, label) in ticks.into_iter().filter(|(t, _)| (lo..=hi).contains(t)) {
            let y = bottom - ((t - lo) / (hi - lo) * f64::from(bottom - top)).round() as i32;
            area.draw(&PathElement::new([(x1, y), (x1 + 7, y)], TEXT_GREY))?;
            area.draw(&Text::new(label, (x1 + 11, y), text.clone()))?;
        }
        Ok(())
    }
}
