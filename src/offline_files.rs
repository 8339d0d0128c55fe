//! An offline run's files (`flexloop sim`, `flexloop table2`'s cases):
//! trajectory.csv (and cycles.csv for a repeated helix) written as the run
//! goes, then summary.json and the figures from what the stream kept
//! ([`crate::record_stream`]), so a run of any length fits in memory. An
//! earlier run in the directory is replaced as a whole first.

use crate::record_stream::{RecordStream, Streamed};
use crate::results::write_json;
use crate::scenario::Scenario;
use crate::sim::{Scalar, SimOutput, SimStats, Start, simulate_streaming};
use anyhow::{Context, Result};
use flexloop_node::RunConfig;
use std::path::Path;

/// Runs `cfg` (the configuration of `s`) with the law in `scalar`,
/// streaming its records to `dir`; then summary.json and (with `plots`)
/// the figures.
pub fn run_to_dir(
    s: &Scenario,
    cfg: &RunConfig,
    scalar: Scalar,
    dir: &Path,
    plots: bool,
    progress: &mut dyn FnMut(f64),
) -> Result<(SimStats, Streamed)> {
    crate::sim::bounded(cfg)?;
    prepare(dir)?;
    let mut stream = RecordStream::in_dir(dir, s.cycle_s(), plots)?;
    let stats = simulate_streaming(cfg, Start::StaticDeflection, scalar, progress, &mut |r| {
        stream.push(r)
    })?;
    let streamed = stream.finish()?;
    if let Some(e) = &streamed.file_error {
        anyhow::bail!("{e}");
    }
    finish(s, &stats, &streamed, dir, plots)?;
    Ok((stats, streamed))
}

/// The same files of a run whose records were kept (a Table 2 case).
pub fn write_kept(s: &Scenario, out: &SimOutput, dir: &Path, plots: bool) -> Result<Streamed> {
    prepare(dir)?;
    let mut stream = RecordStream::in_dir(dir, s.cycle_s(), plots)?;
    for r in &out.samples {
        stream.push(r)?;
    }
    let streamed = stream.finish()?;
    if let Some(e) = &streamed.file_error {
        anyhow::bail!("{e}");
    }
    finish(s, &out.stats, &streamed, dir, plots)?;
    Ok(streamed)
}

/// Creates `dir`, or replaces the run an earlier one left there as a
/// whole ([`crate::earlier_run`]).
fn prepare(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    if crate::earlier_run::remove_run(dir)? {
        eprintln!("flexloop: replacing the earlier run in {}", dir.display());
    }
    Ok(())
}

fn finish(
    s: &Scenario,
    stats: &SimStats,
    streamed: &Streamed,
    dir: &Path,
    plots: bool,
) -> Result<()> {
    let summary = crate::summary::offline(s, stats, streamed);
    write_json(&dir.join("summary.json"), &summary)?;
    if plots && !streamed.figure_records.is_empty() {
        crate::plots::tracking_figures(
            &streamed.figure_records,
            &format!("{} ({})", s.name, s.description),
            dir,
        )?;
    }
    Ok(())
}
