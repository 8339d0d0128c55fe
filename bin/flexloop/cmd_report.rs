//! `flexloop report RUN.mcap`: summary.json, trajectory.csv, .hgrm files
//! and plots from a recording alone, in one pass.

use anyhow::Result;
use clap::Args;

/// `flexloop report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The recording: an MCAP file, a directory of pieces (run.mcap.d), or
    /// a run's output directory.
    pub recording: std::path::PathBuf,
    /// Output directory (default: the run's directory: the file's, or the
    /// one holding the pieces' directory).
    #[arg(long)]
    pub out: Option<std::path::PathBuf>,
    /// Skip the figures.
    #[arg(long)]
    pub no_plots: bool,
}

pub fn run(args: &ReportArgs) -> Result<()> {
    let bad = flexloop::BadInput::wrap;
    let reader = flexloop_recorder::Reader::open(&args.recording).map_err(bad)?;
    let dir = match &args.out {
        Some(d) => d.clone(),
        // A run's output directory, not a directory of pieces.
        None if args.recording.is_dir()
            && flexloop_recorder::layout::pieces(&args.recording).is_ok_and(|p| p.is_empty()) =>
        {
            args.recording.clone()
        }
        // A piece's directory is the recorder's: the run's is above it.
        None => args
            .recording
            .ancestors()
            .skip(1)
            .find(|p| !p.as_os_str().is_empty() && !p.to_string_lossy().ends_with(".mcap.d"))
            .map_or_else(|| ".".into(), |p| p.to_path_buf()),
    };
    flexloop::results::ensure_writable_dir(&dir).map_err(bad)?;
    // The earlier report's (or the run's own) derived files go first, so
    // none survives this report, even one it does not write (--no-plots);
    // the recording and the loops' files stay.
    if flexloop::earlier_run::remove_derived(&dir)? {
        eprintln!(
            "flexloop report: replacing the earlier results in {}",
            dir.display()
        );
    }
    let out = flexloop::report::Output {
        dir: &dir,
        keep_hgrms: false,
        plots: !args.no_plots,
    };
    let r = flexloop::report::analyse(reader, &args.recording, &out)?;
    flexloop::results::write_json(&dir.join("summary.json"), &r.summary)?;
    if !args.no_plots {
        // The run's latency chart, drawn again from the histograms just
        // written.
        let case = r.summary["case"].as_str().unwrap_or("recording");
        let title = format!("{case}, {} Hz", r.summary["rate_hz"]);
        flexloop::summary::latency_chart(&r.summary, &title, &dir)?;
    }
    if let Some(e) = r.damage() {
        // Exit 1: the outputs are those of the part before the damage.
        return Err(e);
    }
    if !r.info.finished {
        eprintln!(
            "flexloop report: {} is unfinished (the recorder did not close it{}); reported what it holds: {} periods",
            args.recording.display(),
            r.info.cut_off.as_ref().map_or(String::new(), |c| format!(
                "; its last chunk is cut off: {c}"
            )),
            r.cycles
        );
    }
    println!(
        "{} periods from {}; results in {}",
        r.cycles,
        args.recording.display(),
        dir.display()
    );
    Ok(())
}
