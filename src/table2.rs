//! The paper's Table 2 (joint and tip errors of its three cases) and ours
//! beside it.

use crate::results::{PeakFinal, TrackingErrors};
use crate::scenario::Scenario;
use crate::sim::{Scalar, SimOutput, simulate_as};
use anyhow::Result;
use serde::Serialize;

/// The three cases, in the paper's order.
pub const CASES: [&str; 3] = ["paper-case1", "paper-case2", "paper-case3"];

/// The same cases on the arm that fits the paper's numbers best
/// (docs/results.md, "Which arm did the paper simulate?").
pub const FIT_CASES: [&str; 3] = ["paper-fit-case1", "paper-fit-case2", "paper-fit-case3"];

const fn pf(peak: [f64; 3], fin: [f64; 3]) -> PeakFinal {
    PeakFinal { peak, r#final: fin }
}

/// The paper's Table 2, as printed (deg, deg/s, m, m/s).
pub const PAPER: [TrackingErrors; 3] = [
    TrackingErrors {
        joint_pos_deg: pf([0.027, 1.186, 0.337], [0.002, 1.186, 0.039]),
        joint_vel_deg_s: pf([1.209, 29.342, 9.638], [0.035, 0.071, 0.039]),
        tip_pos_m: pf([0.011, 0.011, 0.046], [0.002, 0.004, 0.013]),
        tip_vel_m_s: pf([0.090, 0.120, 0.288], [0.0001, 0.001, 0.0006]),
    },
    TrackingErrors {
        joint_pos_deg: pf([4.515, 8.466, 19.291], [0.044, 1.551, 1.335]),
        joint_vel_deg_s: pf([81.308, 61.977, 106.822], [0.066, 0.882, 3.101]),
        tip_pos_m: pf([0.202, 0.299, 0.238], [0.012, 0.026, 0.014]),
        tip_vel_m_s: pf([0.949, 1.814, 1.247], [0.025, 0.052, 0.003]),
    },
    TrackingErrors {
        joint_pos_deg: pf([0.027, 1.187, 0.329], [0.002, 1.187, 0.040]),
        joint_vel_deg_s: pf([1.355, 29.034, 9.468], [0.018, 0.069, 0.038]),
        tip_pos_m: pf([0.011, 0.011, 0.046], [0.002, 0.004, 0.013]),
        tip_vel_m_s: pf([0.090, 0.120, 0.291], [0.0006, 0.0008, 0.0005]),
    },
];

/// Ours and the paper's, per case.
#[derive(Debug, Clone, Serialize)]
pub struct Table2 {
    /// Case names.
    pub cases: [String; 3],
    /// Our errors per case.
    pub ours: [TrackingErrors; 3],
    /// The paper's.
    pub paper: [TrackingErrors; 3],
    /// The shape checks the reproduction must pass.
    pub checks: Vec<Check>,
    /// The meshes and the plant's integrator, in words
    /// ("plant NE = 8, model NE = 2, plant generalized-alpha").
    pub meshes: String,
    /// How far ours is from the paper's.
    pub distance: Distance,
}

/// The distance of three cases' errors from the paper's Table 2: the mean
/// of |ln(ours / paper)| over its 72 numbers (12 quantities, peak and
/// final, 3 cases), and over the 36 peaks and the 36 finals alone.
/// exp(distance) is the typical factor between the two.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Distance {
    /// Over all 72 numbers.
    pub all: f64,
    /// Over the 36 peak values.
    pub peak: f64,
    /// Over the 36 final values.
    pub r#final: f64,
}

impl Distance {
    /// The distance of `ours` (one per case, the paper's order) from
    /// [`PAPER`].
    pub fn of(ours: &[TrackingErrors; 3]) -> Self {
        let (mut peak, mut fin) = (0.0, 0.0);
        for (o, p) in ours.iter().zip(&PAPER) {
            for (_, _, _, get) in rows() {
                let (o, p) = (get(o), get(p));
                for i in 0..3 {
                    peak += (o.peak[i] / p.peak[i]).ln().abs();
                    fin += (o.r#final[i] / p.r#final[i]).ln().abs();
                }
            }
        }
        Self {
            all: (peak + fin) / 72.0,
            peak: peak / 36.0,
            r#final: fin / 36.0,
        }
    }
}

/// One property of the table that must hold.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    /// What is checked.
    pub what: String,
    /// The measured value.
    pub value: f64,
    /// Whether it holds.
    pub pass: bool,
}

fn max3(v: &[f64; 3]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(*x))
}

impl Table2 {
    /// Builds the table and its checks from the three runs' errors.
    pub fn new(ours: [TrackingErrors; 3]) -> Self {
        let peak = |i: usize| max3(&ours[i].tip_pos_m.peak);
        let fin = |i: usize| max3(&ours[i].tip_pos_m.r#final);
        let ratio13 = (peak(0) - peak(2)).abs() / peak(0);
        let checks = vec![
            Check {
                what: "case 1 and case 3 peak tip errors within 25 % of each other".into(),
                value: ratio13,
                pass: ratio13 <= 0.25,
            },
            Check {
                what: "case 2 peak tip error at least 3x case 1's".into(),
                value: peak(1) / peak(0),
                pass: peak(1) >= 3.0 * peak(0),
            },
            Check {
                what: "case 1 peak tip error between 0.5 and 10 cm (m)".into(),
                value: peak(0),
                pass: (0.005..=0.10).contains(&peak(0)),
            },
            Check {
                what: "case 1 final tip error at most 2 cm per axis (m)".into(),
                value: fin(0),
                pass: fin(0) <= 0.02,
            },
            Check {
                what: "case 3 final tip error at most 2 cm per axis (m)".into(),
                value: fin(2),
                pass: fin(2) <= 0.02,
            },
        ];
        Self {
            cases: CASES.map(String::from),
            ours,
            paper: PAPER,
            checks,
            meshes: String::new(),
            distance: Distance::of(&ours),
        }
    }

    /// The table as Markdown: ours, then the paper's in parentheses.
    pub fn to_markdown(&self) -> String {
        let mut s = String::from(
            "| | | case 1 peak | case 1 final | case 2 peak | case 2 final | case 3 peak | case 3 final |\n|---|---|---|---|---|---|---|---|\n",
        );
        for (label, prec, names, get) in rows() {
            for (axis, name) in names.iter().enumerate() {
                s += &format!("| {} | {name} |", if axis == 0 { label } else { "" });
                for c in 0..3 {
                    let (o, p) = (get(&self.ours[c]), get(&self.paper[c]));
                    s += &format!(
                        " {:.prec$} ({:.prec$}) | {:.prec$} ({:.prec$}) |",
                        o.peak[axis], p.peak[axis], o.r#final[axis], p.r#final[axis]
                    );
                }
                s += "\n";
            }
        }
        s += &format!(
            "\nOurs ({}), then the paper's in parentheses. Distance (mean |ln(ours/paper)|): {:.3} over all 72 numbers, {:.3} over the peaks, {:.3} over the finals.\n\n",
            self.meshes, self.distance.all, self.distance.peak, self.distance.r#final
        );
        for c in &self.checks {
            s += &format!(
                "- {}: {:.4} ({})\n",
                c.what,
                c.value,
                if c.pass { "holds" } else { "FAILS" }
            );
        }
        s
    }
}

type Row = (
    &'static str,
    usize,
    [&'static str; 3],
    fn(&TrackingErrors) -> &PeakFinal,
);

/// Table rows: label, decimals, axis names, accessor.
pub fn rows() -> [Row; 4] {
    [
        ("jt. pos. error (deg)", 3, ["e1", "e2", "e3"], |e| {
            &e.joint_pos_deg
        }),
        ("jt. vel. error (deg/s)", 3, ["e1'", "e2'", "e3'"], |e| {
            &e.joint_vel_deg_s
        }),
        ("tip pos. error (m)", 4, ["ex", "ey", "ez"], |e| {
            &e.tip_pos_m
        }),
        ("tip vel. error (m/s)", 4, ["ex'", "ey'", "ez'"], |e| {
            &e.tip_vel_m_s
        }),
    ]
}

/// Runs the three built-in cases as written (plant and model NE = 2);
/// `each` sees every run as it finishes.
pub fn run(
    progress: &mut dyn FnMut(&str, f64),
    each: &mut dyn FnMut(&Scenario, &SimOutput) -> Result<()>,
) -> Result<Table2> {
    run_on(2, progress, each)
}

/// Runs the three built-in cases on a plant of `plant_elements` per link
/// (a multiple of the cases' model NE = 2; 2 is the cases as written),
/// the controller's model unchanged.
pub fn run_on(
    plant_elements: usize,
    progress: &mut dyn FnMut(&str, f64),
    each: &mut dyn FnMut(&Scenario, &SimOutput) -> Result<()>,
) -> Result<Table2> {
    run_cases(CASES, plant_elements, Scalar::F64, progress, each)
}

/// [`run_on`] with the controller's law in the given scalar (`F32`: the
/// single-precision law on the same f64 plant, docs/embedding.md).
pub fn run_as(
    plant_elements: usize,
    scalar: Scalar,
    progress: &mut dyn FnMut(&str, f64),
    each: &mut dyn FnMut(&Scenario, &SimOutput) -> Result<()>,
) -> Result<Table2> {
    run_cases(CASES, plant_elements, scalar, progress, each)
}

/// Runs three built-in cases (the paper's three, in its order: [`CASES`]
/// or [`FIT_CASES`]) as [`run_on`] does, the law in `scalar`.
pub fn run_cases(
    cases: [&str; 3],
    plant_elements: usize,
    scalar: Scalar,
    progress: &mut dyn FnMut(&str, f64),
    each: &mut dyn FnMut(&Scenario, &SimOutput) -> Result<()>,
) -> Result<Table2> {
    let mut ours = Vec::new();
    let mut meshes = String::new();
    for name in cases {
        let mut s = Scenario::preset(name)?;
        let model = s.meshes().1;
        if plant_elements != s.meshes().0 {
            s.plant.elements = Some(plant_elements);
            s.controller.elements = Some(model);
        }
        let (p, c) = s.meshes();
        meshes = if p == c {
            format!("NE = {p}, plant {}", s.plant.integrator)
        } else {
            format!(
                "plant NE = {p}, model NE = {c}, plant {}",
                s.plant.integrator
            )
        };
        if scalar == Scalar::F32 {
            meshes += ", f32 law";
        }
        let out = simulate_as(&s.to_config()?, scalar, &mut |f| progress(name, f))?;
        each(&s, &out)?;
        ours.push(TrackingErrors::of(&out.samples));
    }
    Ok(Table2 {
        meshes,
        cases: cases.map(String::from),
        ..Table2::new([ours[0], ours[1], ours[2]])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_distance_is_the_mean_absolute_log_ratio() {
        assert_eq!(Distance::of(&PAPER).all, 0.0);
        // Every peak twice the paper's, every final a third of it.
        let scaled = PAPER.map(|mut e| {
            for pf in [
                &mut e.joint_pos_deg,
                &mut e.joint_vel_deg_s,
                &mut e.tip_pos_m,
                &mut e.tip_vel_m_s,
            ] {
                pf.peak = pf.peak.map(|v| 2.0 * v);
                pf.r#final = pf.r#final.map(|v| v / 3.0);
            }
            e
        });
        let d = Distance::of(&scaled);
        assert!((d.peak - 2f64.ln()).abs() < 1e-12, "{d:?}");
        assert!((d.r#final - 3f64.ln()).abs() < 1e-12, "{d:?}");
        assert!(
            (d.all - (2f64.ln() + 3f64.ln()) / 2.0).abs() < 1e-12,
            "{d:?}"
        );
    }
}
