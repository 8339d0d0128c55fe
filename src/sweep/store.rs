//! The resumable results of a sweep: a directory with `sweep.json` (what
//! was swept: the base scenario, the grid, the divergence limit) and
//! `points.csv` (one [`PointResult`] per line, appended and flushed as
//! each point finishes, in the order they finish).
//!
//! Opening a directory that holds a sweep of the same base and grid
//! continues it: the rows already there are kept and their points not run
//! again; a line cut short by an interruption is dropped. A directory
//! holding anything else is refused, before anything is written.

use super::grid::Grid;
use super::point::{ANALYSIS_SAMPLES, COLUMNS, DEFLECTION_LIMIT_M, Point, PointResult};
use crate::scenario::Scenario;
use anyhow::{Context, Result, anyhow, bail};
use serde::Serialize;
use std::collections::HashSet;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

/// File name of a sweep's description.
pub const MANIFEST_FILE: &str = "sweep.json";
/// File name of a sweep's results.
pub const POINTS_FILE: &str = "points.csv";
/// The `format` of [`Manifest`]: changes when the columns do.
pub const FORMAT: &str = "flexloop-sweep/1";

/// What a sweep is: two sweeps with equal manifests can share a results
/// file.
#[derive(Debug, Clone, Serialize)]
pub struct Manifest {
    /// [`FORMAT`].
    pub format: &'static str,
    /// The CSV columns.
    pub columns: &'static [&'static str],
    /// The grid.
    pub grid: Grid,
    /// [`DEFLECTION_LIMIT_M`].
    pub deflection_limit_m: f64,
    /// [`ANALYSIS_SAMPLES`].
    pub analysis_samples: usize,
    /// The base scenario (its own scales and compensator switch are
    /// replaced by each point's).
    pub base: Scenario,
}

impl Manifest {
    /// The manifest of sweeping `grid` around `base`.
    pub fn new(base: &Scenario, grid: &Grid) -> Self {
        Self {
            format: FORMAT,
            columns: &COLUMNS,
            grid: *grid,
            deflection_limit_m: DEFLECTION_LIMIT_M,
            analysis_samples: ANALYSIS_SAMPLES,
            base: base.clone(),
        }
    }

    fn text(&self) -> Result<String> {
        Ok(serde_json::to_string_pretty(self)? + "\n")
    }
}

/// The key of a point: its scales' bits and its switch.
pub(super) type Key = (u64, u64, bool);

pub(super) fn point_key(p: &Point) -> Key {
    (
        p.mass_scale.to_bits(),
        p.stiffness_scale.to_bits(),
        p.compensator,
    )
}

pub(super) fn key(r: &PointResult) -> Key {
    point_key(&r.point())
}

/// A refused results directory: bad input (the user named it).
fn refused(dir: &Path, why: String) -> anyhow::Error {
    crate::BadInput::wrap(anyhow!(
        "{} cannot be resumed: {why}; give another --out or remove it",
        dir.display()
    ))
}

/// Checks that `dir` is new, empty, or a sweep with this manifest, without
/// writing anything; returns the rows already done (none for a new
/// directory).
///
/// # Errors
/// [`BadInput`](crate::BadInput) if `dir` holds another sweep or files that
/// are not a sweep's, or its rows do not parse.
pub fn check(dir: &Path, manifest: &Manifest) -> Result<Vec<PointResult>> {
    let (m, p) = (dir.join(MANIFEST_FILE), dir.join(POINTS_FILE));
    if !dir.exists() {
        return Ok(Vec::new());
    }
    if !dir.is_dir() {
        return Err(refused(dir, "it is not a directory".into()));
    }
    if !m.exists() {
        if p.exists() {
            return Err(refused(
                dir,
                format!("it has {POINTS_FILE} but no {MANIFEST_FILE}"),
            ));
        }
        return Ok(Vec::new());
    }
    let text =
        std::fs::read_to_string(&m).with_context(|| format!("cannot read {}", m.display()))?;
    let ours = manifest.text()?;
    if text != ours {
        return Err(refused(dir, difference(&text, &ours)));
    }
    if !p.exists() {
        return Ok(Vec::new());
    }
    read_rows(&p, manifest).map_err(|e| refused(dir, format!("{e:#}")))
}

/// Which part of two manifests differs, in words.
fn difference(stored: &str, ours: &str) -> String {
    let (Ok(a), Ok(b)) = (
        serde_json::from_str::<serde_json::Value>(stored),
        serde_json::from_str::<serde_json::Value>(ours),
    ) else {
        return format!("its {MANIFEST_FILE} is not a sweep's");
    };
    for k in [
        "format",
        "columns",
        "grid",
        "deflection_limit_m",
        "analysis_samples",
        "base",
    ] {
        if a.get(k) != b.get(k) {
            let what = match k {
                "grid" => "a different grid",
                "base" => "a different base scenario",
                "format" | "columns" => "another version's sweep",
                _ => "different settings",
            };
            let shown = |v: Option<&serde_json::Value>| match (k, v) {
                ("base", Some(v)) => v.get("name").map_or("?".into(), ToString::to_string),
                (_, Some(v)) => v.to_string(),
                (_, None) => "nothing".into(),
            };
            return format!(
                "it holds {what} ({k}: {} there, {} here)",
                shown(a.get(k)),
                shown(b.get(k))
            );
        }
    }
    // Equal values, different text: a float written by another version.
    format!("its {MANIFEST_FILE} differs from this sweep's")
}

/// The whole rows of a results file (a last line without its newline, cut
/// short by an interruption, is left out), each once.
fn read_rows(path: &Path, manifest: &Manifest) -> Result<Vec<PointResult>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let whole = &text[..text.rfind('\n').map_or(0, |i| i + 1)];
    let mut reader = csv::Reader::from_reader(whole.as_bytes());
    let header: Vec<String> = reader
        .headers()
        .with_context(|| format!("{}: no header", path.display()))?
        .iter()
        .map(str::to_owned)
        .collect();
    if !whole.is_empty() && header != manifest.columns {
        bail!(
            "{} has other columns than this version writes",
            path.display()
        );
    }
    let points: HashSet<Key> = manifest.grid.points().iter().map(point_key).collect();
    let mut seen = HashSet::new();
    let mut rows = Vec::new();
    for (i, row) in reader.deserialize::<PointResult>().enumerate() {
        let r = row.with_context(|| format!("{}, row {}", path.display(), i + 1))?;
        if !points.contains(&key(&r)) {
            bail!(
                "{}, row {}: the point (mass x{}, stiffness x{}) is not on the grid",
                path.display(),
                i + 1,
                r.mass_scale,
                r.stiffness_scale
            );
        }
        if seen.insert(key(&r)) {
            rows.push(r);
        }
    }
    Ok(rows)
}

/// `points.csv`, open for appending.
pub struct ResultsFile {
    path: PathBuf,
    file: File,
}

impl ResultsFile {
    /// Creates `dir`, its manifest and `points.csv` (with the header) if
    /// missing; opens `points.csv` for appending, first cutting a last line
    /// that an interruption left without its newline. Call [`check`]
    /// first.
    pub fn open(dir: &Path, manifest: &Manifest) -> Result<Self> {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let m = dir.join(MANIFEST_FILE);
        if !m.exists() {
            flexloop_files::write(&m, manifest.text()?.as_bytes())
                .with_context(|| format!("cannot write {}", m.display()))?;
        }
        let path = dir.join(POINTS_FILE);
        let text = std::fs::read_to_string(&path).unwrap_or_default();
        let whole = text.rfind('\n').map_or(0, |i| i + 1);
        let mut file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .with_context(|| format!("cannot open {}", path.display()))?;
        if whole < text.len() {
            file.set_len(whole as u64)
                .with_context(|| format!("cannot repair {}", path.display()))?;
        }
        if whole == 0 {
            file.set_len(0)?;
            writeln!(file, "{}", manifest.columns.join(","))
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        Ok(Self { path, file })
    }

    /// Appends one row, written whole and flushed to the file.
    pub fn append(&mut self, r: &PointResult) -> Result<()> {
        let mut w = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(Vec::new());
        w.serialize(r)?;
        let line = w.into_inner()?;
        self.file
            .write_all(&line)
            .and_then(|()| self.file.flush())
            .with_context(|| format!("cannot write {}", self.path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::grid::Compensator;

    fn temp(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("flexloop-store-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    fn manifest(mass: &str) -> Manifest {
        let grid = Grid {
            mass: mass.parse().unwrap(),
            stiffness: "1:1.25:2".parse().unwrap(),
            compensator: Compensator::Off,
        };
        Manifest::new(&Scenario::preset("paper-case3").unwrap(), &grid)
    }

    fn row(m: &Manifest, i: usize) -> PointResult {
        let p = m.grid.points()[i];
        PointResult {
            mass_scale: p.mass_scale,
            stiffness_scale: p.stiffness_scale,
            compensator: p.compensator,
            peak_tip_error_m: 0.1 + i as f64 / 3.0,
            final_tip_error_m: 1e-3,
            peak_joint_error_deg: 2.0,
            peak_deflection_m: 1e-4,
            diverged: i == 1,
            diverged_at_s: (i == 1).then_some(1.234),
            simulated_s: 3.0,
            phi_max_rad_s2: 0.0,
            analysis_min_eigenvalue: -5.5e3,
            analysis_at_s: 0.5,
            analysis_positive: false,
        }
    }

    #[test]
    fn rows_come_back_bit_for_bit_and_a_cut_line_is_dropped() {
        let dir = temp("resume");
        let m = manifest("0.5:1:3");
        assert!(check(&dir, &m).unwrap().is_empty());
        assert!(!dir.exists(), "check writes nothing");
        let mut f = ResultsFile::open(&dir, &m).unwrap();
        f.append(&row(&m, 0)).unwrap();
        f.append(&row(&m, 1)).unwrap();
        drop(f);
        // An interrupted write: half a line.
        let p = dir.join(POINTS_FILE);
        let mut text = std::fs::read_to_string(&p).unwrap();
        text.push_str("0.5,1.25,false,0.3");
        std::fs::write(&p, &text).unwrap();
        let rows = check(&dir, &m).unwrap();
        assert_eq!(rows, [row(&m, 0), row(&m, 1)]);
        let mut f = ResultsFile::open(&dir, &m).unwrap();
        f.append(&row(&m, 2)).unwrap();
        assert_eq!(
            check(&dir, &m).unwrap(),
            [row(&m, 0), row(&m, 1), row(&m, 2)]
        );
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(text.lines().count(), 4, "{text}");
        assert_eq!(text.lines().next().unwrap(), COLUMNS.join(","));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn another_grid_or_base_is_refused_as_bad_input() {
        let dir = temp("refuse");
        let m = manifest("0.5:1:3");
        ResultsFile::open(&dir, &m).unwrap();
        let e = check(&dir, &manifest("0.5:1:5")).unwrap_err();
        assert_eq!(crate::exit_code(&e), 2);
        let msg = format!("{e:#}");
        assert!(
            msg.contains("different grid") && msg.contains("--out"),
            "{msg}"
        );
        let mut other = m.clone();
        other.base.name = "mine".into();
        let msg = format!("{:#}", check(&dir, &other).unwrap_err());
        assert!(
            msg.contains("different base scenario") && msg.contains("mine"),
            "{msg}"
        );
        std::fs::remove_file(dir.join(MANIFEST_FILE)).unwrap();
        let msg = format!("{:#}", check(&dir, &m).unwrap_err());
        assert!(msg.contains("no sweep.json"), "{msg}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
