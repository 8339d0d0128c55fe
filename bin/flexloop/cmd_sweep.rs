//! `flexloop sweep`: the grid of model errors (`flexloop::sweep`), with a
//! progress bar and an ETA on stderr.

use anyhow::Result;
use clap::Args;
use flexloop::scenario::Scenario;
use flexloop::sweep::{self, Axis, Compensator, Grid};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::path::PathBuf;
use std::time::Instant;

/// `flexloop sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// The computed model's mass scales: LO:HI:N (N values from LO to HI)
    /// or one scale.
    #[arg(long, default_value = "0.3:1.7:29", allow_hyphen_values = true)]
    pub mass: String,
    /// The computed model's stiffness scales: LO:HI:N or one scale.
    #[arg(long, default_value = "0.5:1.5:21", allow_hyphen_values = true)]
    pub stiffness: String,
    /// Compensator settings to run: on, off or both.
    #[arg(long, default_value = "both")]
    pub compensator: String,
    /// The base: a built-in case (default paper-case3: NE = 2, 3 s, 1 kHz);
    /// each point replaces its mass and stiffness scales and compensator
    /// switch.
    #[arg(long, conflicts_with = "scenario")]
    pub case: Option<String>,
    /// A scenario TOML file as the base instead of a built-in case.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Output directory (default: results/sweep); a sweep there of the same
    /// base and grid is resumed.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Threads (default: one per core).
    #[arg(long)]
    pub jobs: Option<usize>,
}

pub fn run(args: &SweepArgs) -> Result<()> {
    let bad = flexloop::BadInput::wrap;
    let grid = Grid {
        mass: args
            .mass
            .parse::<Axis>()
            .map_err(|e| bad(e.context("--mass")))?,
        stiffness: args
            .stiffness
            .parse::<Axis>()
            .map_err(|e| bad(e.context("--stiffness")))?,
        compensator: args
            .compensator
            .parse::<Compensator>()
            .map_err(|e| bad(e.context("--compensator")))?,
    };
    let base = Scenario::choose(
        Some(args.case.as_deref().unwrap_or("paper-case3")),
        args.scenario.as_deref(),
    )
    .map_err(bad)?;
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("results").join("sweep"));
    let prepared = sweep::prepare(&base, &grid, &dir, args.jobs)?;
    let (total, done) = (prepared.total(), prepared.done());
    println!(
        "sweep around {} ({}): mass {}, stiffness {}, compensator {}; {total} points, {done} already in {}, {} threads",
        base.name,
        crate::cmd_sim::mesh_line(&base),
        grid.mass,
        grid.stiffness,
        args.compensator,
        dir.join(sweep::POINTS_FILE).display(),
        prepared.threads()
    );
    let bar = ProgressBar::with_draw_target(Some(total as u64), ProgressDrawTarget::stderr());
    bar.set_style(ProgressStyle::with_template(
        "{bar:40} {pos}/{len} points, {elapsed} elapsed, ETA {eta}",
    )?);
    bar.set_position(done as u64);
    // The ETA from this run's pace only, not the resumed rows'.
    bar.reset_eta();
    let start = Instant::now();
    let results = prepared.run(&dir, &|_| bar.inc(1))?;
    bar.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    let report = sweep::write_report(&results, &grid, &base, &dir)?;
    println!(
        "{} points run in {wall:.1} s wall time ({} diverged); analysis and simulation disagree at {} points",
        total - done,
        results.iter().filter(|r| r.diverged).count(),
        report.disagreements
    );
    for path in &report.written {
        println!("written: {}", path.display());
    }
    Ok(())
}
