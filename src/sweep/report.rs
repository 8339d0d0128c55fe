//! What a finished sweep writes beside `points.csv`: one map per
//! compensator setting (`map-compensator-off.png` / `.svg`,
//! `map-compensator-on.*`) and the disagreement table
//! (`disagreements.md`, `disagreements.csv`).

use super::disagree;
use super::grid::Grid;
use super::point::{DEFLECTION_LIMIT_M, PointResult};
use super::store::{key, point_key};
use crate::plots::{Heatmap, Marker, heatmap_figure};
use crate::scenario::Scenario;
use anyhow::{Context, Result};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The paper's three cases as sweep points: (case, mass scale, stiffness
/// scale, compensator), from the presets (`scenarios/paper-case*.toml`).
pub fn paper_cases() -> Result<Vec<(u8, f64, f64, bool)>> {
    (1..=3)
        .map(|n| {
            let s = Scenario::preset(&format!("paper-case{n}"))?;
            Ok((
                n,
                s.controller.mass_scale,
                s.controller.stiffness_scale,
                s.robust.enabled,
            ))
        })
        .collect()
}

/// What [`write_report`] wrote.
#[derive(Debug, Clone)]
pub struct Report {
    /// The files, in order.
    pub written: Vec<PathBuf>,
    /// Points where the analysis and the simulation disagree.
    pub disagreements: usize,
}

/// Writes the maps and the disagreement table of `results` (a sweep of
/// `grid` around `base`) into `dir`.
///
/// # Errors
/// A file that cannot be written.
pub fn write_report(
    results: &[PointResult],
    grid: &Grid,
    base: &Scenario,
    dir: &Path,
) -> Result<Report> {
    let grid_line = format!(
        "mass {} x stiffness {} ({} x {}), around `{}` ({} s at {} Hz)",
        grid.mass,
        grid.stiffness,
        grid.mass.count,
        grid.stiffness.count,
        base.name,
        base.duration_s,
        base.rate_hz
    );
    let mut written = Vec::new();
    let by_key: HashMap<_, _> = results.iter().map(|r| (key(r), r)).collect();
    let cases = paper_cases()?;
    for &c in grid.compensator.settings() {
        let on_off = if c { "on" } else { "off" };
        let points: Vec<_> = grid
            .points()
            .into_iter()
            .filter(|p| p.compensator == c)
            .collect();
        let cell = |i: usize| by_key.get(&point_key(&points[i])).copied();
        let n = points.len();
        let here: Vec<&PointResult> = (0..n).filter_map(cell).collect();
        let diverged = here.iter().filter(|r| r.diverged).count();
        let unstable = here.iter().filter(|r| !r.analysis_positive).count();
        let disagree = here
            .iter()
            .filter(|r| disagree::Kind::of(r).is_some())
            .count();
        let map = Heatmap {
            title: format!(
                "Peak tip error with the compensator {on_off}, over the computed model's errors"
            ),
            subtitle: [
                format!(
                    "{grid_line}; {} of {n} points run, {diverged} diverged (grey), analysis and simulation disagree at {disagree}",
                    here.len()
                ),
                format!(
                    "Colour: peak |tip - desired| over the run. Dots: section 3.1 says W - H dW is not positive definite ({unstable} points). Squares: the paper's cases (hollow: the case has the compensator on or off, as in brackets)."
                ),
            ],
            x_desc: "mass scale of the computed model (true arm = 1)".into(),
            y_desc: "stiffness scale of the computed model".into(),
            value_desc: "peak tip error (m)".into(),
            x: grid.mass.values(),
            y: grid.stiffness.values(),
            values: (0..n)
                .map(|i| cell(i).map(|r| r.peak_tip_error_m))
                .collect(),
            flagged: (0..n)
                .map(|i| cell(i).is_some_and(|r| r.diverged))
                .collect(),
            flagged_label: format!(
                "diverged (non-finite, deflection > {DEFLECTION_LIMIT_M} m, or plant refused)"
            ),
            inside: (0..n)
                .map(|i| cell(i).is_none_or(|r| r.analysis_positive))
                .collect(),
            boundary_label: "section 3.1 boundary".into(),
            outside_label: "analysis: unstable".into(),
            markers: cases
                .iter()
                .filter(|(_, m, s, _)| inside_grid(grid, *m, *s))
                .map(|&(k, m, s, comp)| Marker {
                    x: m,
                    y: s,
                    label: if comp == c {
                        format!("case {k}")
                    } else {
                        format!("case {k} ({})", if comp { "on" } else { "off" })
                    },
                    filled: comp == c,
                })
                .collect(),
        };
        written.extend(heatmap_figure(
            &map,
            &format!("map-compensator-{on_off}"),
            dir,
        )?);
    }
    let md = dir.join("disagreements.md");
    flexloop_files::write(&md, disagree::markdown(results, &grid_line).as_bytes())
        .with_context(|| format!("cannot write {}", md.display()))?;
    written.push(md);
    let csv_path = dir.join("disagreements.csv");
    let rows = disagree::rows(results);
    let mut w = csv::Writer::from_path(&csv_path)
        .with_context(|| format!("cannot write {}", csv_path.display()))?;
    if rows.is_empty() {
        w.write_record(disagree::CSV_COLUMNS)?;
    }
    for r in &rows {
        w.serialize(r)?;
    }
    w.flush()
        .with_context(|| format!("cannot write {}", csv_path.display()))?;
    written.push(csv_path);
    Ok(Report {
        written,
        disagreements: rows.len(),
    })
}

/// Whether (m, s) lies within the grid's span (to rounding).
fn inside_grid(grid: &Grid, m: f64, s: f64) -> bool {
    let within = |a: &super::grid::Axis, v: f64| {
        let tol = 1e-9 * a.hi.abs().max(1.0);
        v >= a.lo - tol && v <= a.hi + tol
    };
    within(&grid.mass, m) && within(&grid.stiffness, s)
}
