//! Where the section 3.1 analysis and the simulation disagree.
//!
//! The analysis says *stable* when W - H dW is positive definite along the
//! whole path (its necessary condition for a bounded flexible response,
//! for the law without the compensator), *unstable* otherwise. The
//! simulation says *bounded* when the run reached its end without
//! diverging (every state finite, every flexible displacement within
//! [`DEFLECTION_LIMIT_M`](super::DEFLECTION_LIMIT_M), every plant step
//! accepted), *diverged* otherwise. They disagree when the analysis says
//! unstable and the run stayed bounded, or the analysis says stable and
//! the run diverged.

use super::point::PointResult;
use serde::Serialize;
use std::fmt::Write;

/// How the two disagree at a point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// Analysis: not positive definite; simulation: bounded.
    UnstableButBounded,
    /// Analysis: positive definite; simulation: diverged.
    StableButDiverged,
}

impl Kind {
    /// The disagreement at `r`, if any.
    pub fn of(r: &PointResult) -> Option<Self> {
        match (r.analysis_positive, r.diverged) {
            (false, false) => Some(Self::UnstableButBounded),
            (true, true) => Some(Self::StableButDiverged),
            _ => None,
        }
    }

    fn words(self) -> &'static str {
        match self {
            Self::UnstableButBounded => "analysis unstable, simulation bounded",
            Self::StableButDiverged => "analysis stable, simulation diverged",
        }
    }
}

/// The columns of `disagreements.csv` ([`Row`]'s fields).
pub const CSV_COLUMNS: [&str; 7] = [
    "compensator",
    "mass_scale",
    "stiffness_scale",
    "kind",
    "analysis_min_eigenvalue",
    "peak_tip_error_m",
    "diverged_at_s",
];

/// One row of `disagreements.csv`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Row {
    /// The compensator switch.
    pub compensator: bool,
    /// Mass scale.
    pub mass_scale: f64,
    /// Stiffness scale.
    pub stiffness_scale: f64,
    /// How they disagree.
    pub kind: Kind,
    /// The analysis' smallest eigenvalue, rad^2/s^2.
    pub analysis_min_eigenvalue: f64,
    /// Peak tip error of the run, m.
    pub peak_tip_error_m: f64,
    /// Where the run diverged, s.
    pub diverged_at_s: Option<f64>,
}

/// The disagreements among `results`, in their order.
pub fn rows(results: &[PointResult]) -> Vec<Row> {
    results
        .iter()
        .filter_map(|r| {
            Kind::of(r).map(|kind| Row {
                compensator: r.compensator,
                mass_scale: r.mass_scale,
                stiffness_scale: r.stiffness_scale,
                kind,
                analysis_min_eigenvalue: r.analysis_min_eigenvalue,
                peak_tip_error_m: r.peak_tip_error_m,
                diverged_at_s: r.diverged_at_s,
            })
        })
        .collect()
}

fn on_off(c: bool) -> &'static str {
    if c { "on" } else { "off" }
}

/// Counts of the four outcomes per compensator setting, then every
/// disagreement, as markdown.
pub fn markdown(results: &[PointResult], grid_line: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Section 3.1 analysis against simulation\n");
    let _ = writeln!(s, "Grid: {grid_line}.\n");
    let _ = writeln!(
        s,
        "Analysis *stable*: W - H dW positive definite along the whole path (the \
         paper's necessary condition for a bounded flexible response, derived for \
         the law without the compensator). Simulation *bounded*: the run reached \
         its end with every state finite, every flexible displacement within \
         {} m and every plant step accepted; otherwise *diverged*.\n",
        super::DEFLECTION_LIMIT_M
    );
    let _ = writeln!(
        s,
        "| compensator | points | both stable | both unstable | analysis unstable, simulation bounded | analysis stable, simulation diverged |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|");
    for c in [false, true] {
        let here: Vec<&PointResult> = results.iter().filter(|r| r.compensator == c).collect();
        if here.is_empty() {
            continue;
        }
        let count = |a: bool, d: bool| {
            here.iter()
                .filter(|r| r.analysis_positive == a && r.diverged == d)
                .count()
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} |",
            on_off(c),
            here.len(),
            count(true, false),
            count(false, true),
            count(false, false),
            count(true, true)
        );
    }
    let rows = rows(results);
    let _ = writeln!(s, "\n## Every disagreement ({})\n", rows.len());
    if rows.is_empty() {
        let _ = writeln!(s, "None.");
        return s;
    }
    let _ = writeln!(
        s,
        "| compensator | mass scale | stiffness scale | disagreement | smallest eigenvalue (rad²/s²) | peak tip error (m) | diverged at (s) |"
    );
    let _ = writeln!(s, "|---|---:|---:|---|---:|---:|---:|");
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.4e} | {:.4} | {} |",
            on_off(r.compensator),
            r.mass_scale,
            r.stiffness_scale,
            r.kind.words(),
            r.analysis_min_eigenvalue,
            r.peak_tip_error_m,
            r.diverged_at_s.map_or("—".into(), |t| format!("{t:.3}"))
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(positive: bool, diverged: bool, compensator: bool) -> PointResult {
        PointResult {
            mass_scale: 0.5,
            stiffness_scale: 1.0,
            compensator,
            peak_tip_error_m: 0.1,
            final_tip_error_m: 0.01,
            peak_joint_error_deg: 1.0,
            peak_deflection_m: 0.01,
            diverged,
            diverged_at_s: diverged.then_some(1.5),
            simulated_s: if diverged { 1.501 } else { 3.0 },
            phi_max_rad_s2: 0.0,
            analysis_min_eigenvalue: if positive { 10.0 } else { -10.0 },
            analysis_at_s: 0.0,
            analysis_positive: positive,
        }
    }

    #[test]
    fn the_two_kinds_and_the_counts() {
        let all = [
            r(true, false, false),
            r(false, true, false),
            r(false, false, false),
            r(true, true, true),
        ];
        let rows = rows(&all);
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].kind, Kind::UnstableButBounded);
        assert_eq!(rows[1].kind, Kind::StableButDiverged);
        assert!(rows[1].compensator);
        let md = markdown(&all, "test");
        assert!(md.contains("| off | 3 | 1 | 1 | 1 | 0 |"), "{md}");
        assert!(md.contains("| on | 1 | 0 | 0 | 0 | 1 |"), "{md}");
        assert!(md.contains("Every disagreement (2)"), "{md}");
        assert!(
            md.contains("analysis stable, simulation diverged | 1.0000e1 | 0.1000 | 1.500 |"),
            "{md}"
        );
    }
}
