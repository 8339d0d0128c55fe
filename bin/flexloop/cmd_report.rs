//! `flexloop report RUN.mcap`: summary.json, trajectory.csv, .hgrm files
//! and plots from a recording alone.

use anyhow::Result;
use clap::Args;

/// `flexloop report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The recording (an MCAP file).
    pub recording: std::path::PathBuf,
    /// Output directory (default: the recording's directory).
    #[arg(long)]
    pub out: Option<std::path::PathBuf>,
    /// Skip the figures.
    #[arg(long)]
    pub no_plots: bool,
}

pub fn run(args: &ReportArgs) -> Result<()> {
    if !args.recording.is_file() {
        return Err(flexloop::BadInput::wrap(anyhow::anyhow!(
            "{} is not a file",
            args.recording.display()
        )));
    }
    let dir = match &args.out {
        Some(d) => d.clone(),
        None => args
            .recording
            .parent()
            .map_or_else(|| ".".into(), |p| p.to_path_buf()),
    };
    flexloop::results::ensure_writable_dir(&dir).map_err(flexloop::BadInput::wrap)?;
    let rec = flexloop_recorder::read(&args.recording).map_err(flexloop::BadInput::wrap)?;
    let r = flexloop::report::analyse(&rec, &args.recording)?;
    let title = flexloop::report::title(&rec);
    flexloop::report::write(&r, &title, &dir, false, !args.no_plots)?;
    flexloop::results::write_json(&dir.join("summary.json"), &r.summary)?;
    if !rec.finished {
        eprintln!(
            "flexloop report: {} is unfinished (the recorder did not close it{}); reported what it holds: {} periods",
            args.recording.display(),
            rec.cut_off.as_ref().map_or(String::new(), |c| format!(
                "; its last chunk is cut off: {c}"
            )),
            r.samples.len()
        );
    }
    println!(
        "{} periods from {}; results in {}",
        r.samples.len(),
        args.recording.display(),
        dir.display()
    );
    Ok(())
}
