//! What a run leaves in its results directory, and replacing it as a
//! whole: a rerun (`flexloop run`, `flexloop sim`, a Table 2 case) or a
//! new report first removes every file an earlier one wrote there, so no
//! figure or table of the earlier run can pass for this one's, even when
//! this one writes fewer (`--no-plots`).
//!
//! Only the names below are removed, and only as files (a symlink is
//! removed, never followed); anything else in the directory is left
//! alone. Removing, not truncating: a reader still holding an earlier
//! file open keeps reading it whole.
//!
//! ```no_run
//! let dir = std::path::Path::new("results/paper-case3");
//! if flexloop::earlier_run::remove_run(dir)? {
//!     eprintln!("replacing the earlier run in {}", dir.display());
//! }
//! # anyhow::Ok(())
//! ```

use anyhow::Result;
use std::path::Path;

/// The files the loops write beside the derived ones: their own records
/// of the run. A report reads them, so it keeps them.
const LOOP_FILES: [&str; 2] = ["plant.json", "controller.json"];

/// The files derived from a run's records (by the run itself, `sim` or
/// `report`), besides histograms and figures.
const DERIVED_FILES: [&str; 4] = [
    "summary.json",
    "trajectory.csv",
    "cycles.csv",
    "latency_windows.csv",
];

/// Every derived file's name: tables, histograms, figures (`.png` and
/// `.svg`).
pub fn derived_names() -> Vec<String> {
    let mut names: Vec<String> = DERIVED_FILES.iter().map(|s| (*s).to_owned()).collect();
    for h in crate::report::HISTOGRAMS {
        names.push(format!("{h}.hgrm"));
        names.push(format!("{h}.counts.json"));
    }
    let figures = crate::plots::FIGURE_NAMES.iter().chain(&[
        crate::plots::LATENCY_FIGURE_NAME,
        crate::plots::OVER_TIME_FIGURE_NAME,
    ]);
    for f in figures {
        names.push(format!("{f}.png"));
        names.push(format!("{f}.svg"));
    }
    names
}

/// Removes an earlier run's derived files from `dir` (finished or
/// `.partial`), keeping its recording and the loops' own files: what a
/// new report of the same recording does first. Whether there were any.
pub fn remove_derived(dir: &Path) -> Result<bool> {
    remove_names(dir, derived_names())
}

/// Removes everything an earlier run wrote into `dir`: its derived files,
/// the loops' files and its recording (whole, `.partial` or in pieces).
/// Whether there was any.
pub fn remove_run(dir: &Path) -> Result<bool> {
    let recording = dir.join("run.mcap");
    let mut found = [
        recording.clone(),
        flexloop_files::partial_path(&recording),
        flexloop_recorder::layout::pieces_dir(&recording),
    ]
    .iter()
    .any(|p| p.symlink_metadata().is_ok());
    let mut names = derived_names();
    names.extend(LOOP_FILES.iter().map(|s| (*s).to_owned()));
    found |= remove_names(dir, names)?;
    flexloop_recorder::layout::remove_earlier(&recording)?;
    Ok(found)
}

fn remove_names(dir: &Path, names: Vec<String>) -> Result<bool> {
    let mut found = false;
    for name in names {
        let path = dir.join(&name);
        for p in [flexloop_files::partial_path(&path), path] {
            found |= remove_file(dir, &p)?;
        }
    }
    Ok(found)
}

/// Removes `p` if it is a file or a symlink (a directory or a device at
/// the name is not this run's, and stays); whether it was there.
fn remove_file(dir: &Path, p: &Path) -> Result<bool> {
    let Ok(meta) = p.symlink_metadata() else {
        return Ok(false);
    };
    let kind = meta.file_type();
    if !(kind.is_file() || kind.is_symlink()) {
        return Ok(false);
    }
    match std::fs::remove_file(p) {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(false),
        Err(e) => Err(anyhow::anyhow!(
            "cannot replace the earlier run in {}: {}: {e}",
            dir.display(),
            p.display()
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn touch(p: &Path) {
        std::fs::write(p, b"earlier").unwrap();
    }

    #[test]
    fn a_report_keeps_the_recording_and_the_loops_files_and_a_rerun_removes_them() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        for n in [
            "run.mcap",
            "plant.json",
            "summary.json",
            "fig2_trajectory.png",
            "trajectory.csv.partial",
            "notes.txt",
        ] {
            touch(&d.join(n));
        }
        std::fs::create_dir(d.join("latency_over_time.svg")).unwrap();
        assert!(remove_derived(d).unwrap());
        for kept in [
            "run.mcap",
            "plant.json",
            "notes.txt",
            "latency_over_time.svg",
        ] {
            assert!(d.join(kept).symlink_metadata().is_ok(), "{kept}");
        }
        for gone in [
            "summary.json",
            "fig2_trajectory.png",
            "trajectory.csv.partial",
        ] {
            assert!(!d.join(gone).exists(), "{gone}");
        }
        assert!(!remove_derived(d).unwrap(), "nothing left to remove");
        assert!(remove_run(d).unwrap());
        assert!(!d.join("run.mcap").exists() && !d.join("plant.json").exists());
        assert!(d.join("notes.txt").exists(), "not a run's file");
    }

    #[test]
    fn a_symlink_at_a_name_is_removed_never_followed() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("elsewhere.json");
        touch(&target);
        let run = dir.path().join("run");
        std::fs::create_dir(&run).unwrap();
        std::os::unix::fs::symlink(&target, run.join("summary.json")).unwrap();
        assert!(remove_derived(&run).unwrap());
        assert!(run.join("summary.json").symlink_metadata().is_err());
        assert_eq!(std::fs::read(&target).unwrap(), b"earlier");
    }
}
