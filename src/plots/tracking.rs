//! The four tracking figures of a run (after the paper's Figures 2-4,
//! plus the torques): what each shows, figure by figure.

use super::*;

/// One of the tracking figures of a run.
pub(super) struct Tracking<'a> {
    pub(super) fig: Figure,
    pub(super) run: &'a Run<'a>,
}

impl Drawing for Tracking<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        self.fig.draw(root, self.run)
    }
}

/// One of the figures; the discriminant indexes [`FIGURE_NAMES`].
#[derive(Debug, Clone, Copy)]
pub(super) enum Figure {
    Trajectory,
    Errors,
    Flexible,
    Torques,
}

impl Figure {
    pub(super) fn stem(self) -> &'static str {
        FIGURE_NAMES[self as usize]
    }

    pub(super) fn draw<DB: DrawingBackend>(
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
pub(super) struct Run<'a> {
    pub(super) samples: &'a [PeriodRecord],
    pub(super) title: &'a str,
    /// Time axis range.
    pub(super) t_range: (f64, f64),
    /// Maximal runs of one controller stage: (start time, end time, stage).
    pub(super) stages: Vec<(f64, f64, u32)>,
}

impl<'a> Run<'a> {
    pub(super) fn new(samples: &'a [PeriodRecord], title: &'a str) -> Self {
        let times = || samples.iter().map(|s| s.t).filter(|&t| plottable(t));
        let t_range = match (times().reduce(f64::min), times().reduce(f64::max)) {
            // A millisecond (one control period) around a single time.
            (Some(lo), Some(hi)) if hi - lo <= 1e-9 * lo.abs().max(hi.abs()) => {
                data_range([lo - 5e-4, hi + 5e-4].into_iter(), 0.0)
            }
            (Some(lo), Some(hi)) => (lo, hi),
            _ => (-1.0, 1.0),
        };
        let mut stages: Vec<(f64, f64, u32)> = Vec::new();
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
    pub(super) fn series(&self, f: impl Fn(&PeriodRecord) -> f64) -> Vec<(f64, f64)> {
        self.samples.iter().map(|s| (s.t, f(s))).collect()
    }

    /// Times at which the stage changes, with the new stage.
    pub(super) fn switches(&self) -> impl Iterator<Item = (f64, u32)> + '_ {
        self.stages.iter().skip(1).map(|&(t, _, stage)| (t, stage))
    }

    /// A sentence on the stages for the figure's subtitle.
    pub(super) fn stage_note(&self) -> String {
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
pub(super) fn stage_name(st: u32) -> String {
    match st {
        1 => "stage 1 (model-based joint tracking, eq. 3/12)".into(),
        2 => "stage 2 (impedance control, eq. 5)".into(),
        _ => format!("stage {st}"),
    }
}

pub(super) fn capitalised(s: &str) -> String {
    let mut chars = s.chars();
    chars
        .next()
        .map(|c| c.to_uppercase().chain(chars).collect())
        .unwrap_or_default()
}

/// One line of a panel.
pub(super) struct Line {
    pub(super) label: String,
    pub(super) color: RGBColor,
    pub(super) dash: Dash,
    pub(super) points: Vec<(f64, f64)>,
}

#[derive(Debug, Clone, Copy)]
pub(super) enum Dash {
    Solid,
    Dashed,
    Dotted,
}

impl Dash {
    /// The paper's convention: joint / axis 1 solid, 2 dashed, 3 finer.
    pub(super) fn nth(i: usize) -> Self {
        match i {
            0 => Self::Solid,
            1 => Self::Dashed,
            _ => Self::Dotted,
        }
    }

    /// Dash and gap lengths in pixels.
    pub(super) fn pattern(self) -> Option<(i32, i32)> {
        match self {
            Self::Solid => None,
            Self::Dashed => Some((12, 6)),
            Self::Dotted => Some((4, 4)),
        }
    }
}

/// A legend entry: a swatch and its label.
pub(super) struct Entry {
    pub(super) swatch: Swatch,
    pub(super) label: String,
}

#[derive(Debug, Clone, Copy)]
pub(super) enum Swatch {
    Line(RGBColor, Dash),
    Circle(RGBColor),
    Square(RGBColor),
    Fill(RGBColor),
    /// A filled dot with a dark outline.
    Dot(RGBColor),
}

impl Entry {
    pub(super) fn of(line: &Line) -> Self {
        Self {
            swatch: Swatch::Line(line.color, line.dash),
            label: line.label.clone(),
        }
    }
}

/// The legend entry for stage-2 shading, if the run has any.
pub(super) fn stage_entry(run: &Run<'_>) -> Option<Entry> {
    run.stages.iter().any(|s| s.2 == 2).then(|| Entry {
        swatch: Swatch::Fill(STAGE2_FILL),
        label: "stage 2".into(),
    })
}

/// A panel of lines against time.
pub(super) struct TimePanel {
    pub(super) caption: String,
    pub(super) y_desc: String,
    pub(super) lines: Vec<Line>,
}

/// Three lines `f(sample)[i] * scale`, labelled by `labels`.
pub(super) fn three_lines(
    run: &Run<'_>,
    labels: [&str; 3],
    scale: f64,
    f: impl Fn(&PeriodRecord) -> [f64; 3],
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

pub(super) fn single_line(
    run: &Run<'_>,
    label: &str,
    f: impl Fn(&PeriodRecord) -> f64,
) -> Vec<Line> {
    vec![Line {
        label: label.to_string(),
        color: PALETTE[0],
        dash: Dash::Solid,
        points: run.series(f),
    }]
}

pub(super) fn diff3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub(super) const AXIS_LABELS: [&str; 3] = ["x", "y", "z"];

// ---------------------------------------------------------------- figures

/// Draws the figure title and two subtitle lines at the top of `root`;
/// returns the area below.
pub(super) fn titled<DB: DrawingBackend>(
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
pub(super) fn fitted_font<DB: DrawingBackend>(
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

pub(super) fn draw_trajectory<DB: DrawingBackend>(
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

pub(super) fn draw_errors<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    run: &Run<'_>,
) -> DrawResult<DB> {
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

pub(super) fn draw_flexible<DB: DrawingBackend>(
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

pub(super) fn draw_torques<DB: DrawingBackend>(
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
