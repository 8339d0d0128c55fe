//! `flexloop top RUN.mcap`: the run's counters and latency percentiles,
//! redrawn every interval while the recorder writes the file.

use anyhow::{Result, bail};
use clap::Args;
use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// `flexloop top`.
#[derive(Debug, Args)]
pub struct TopArgs {
    /// The recording: an MCAP file, a directory of pieces (run.mcap.d),
    /// or a run's output directory holding either.
    #[arg(default_value = "results/run.mcap")]
    pub recording: std::path::PathBuf,
    /// Redraw every this many seconds.
    #[arg(long, default_value_t = 1.0, value_parser = positive_s)]
    pub interval_s: f64,
    /// Give up when the file does not appear, or stops growing while
    /// unfinished, for this many seconds.
    #[arg(long, default_value_t = 10.0, value_parser = positive_s)]
    pub idle_s: f64,
}

fn positive_s(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= 3600.0 => Ok(v),
        _ => Err(format!("`{s}` is not a time in (0, 3600] s")),
    }
}

pub fn run(args: &TopArgs) -> Result<()> {
    let idle = Duration::from_secs_f64(args.idle_s);
    let bad = flexloop::BadInput::wrap;
    // A run's directory means its pieces (run.mcap.d) or its run.mcap;
    // the run may not have made either yet.
    let locate = || flexloop_recorder::layout::locate(&args.recording);
    let start = Instant::now();
    while locate().is_none() {
        if start.elapsed() >= idle {
            return Err(bad(anyhow::anyhow!(
                "no recording at {} after {:.1} s",
                args.recording.display(),
                args.idle_s
            )));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let path = &args.recording;
    let mut follow = flexloop_recorder::Follow::open(path).map_err(bad)?;
    let mut top = flexloop::top::Top::default();
    let terminal = std::io::stdout().is_terminal();
    let interval = Duration::from_secs_f64(args.interval_s);
    let mut last_growth = Instant::now();
    let mut next = Instant::now() + interval;
    let mut out = std::io::stdout();
    loop {
        if follow.poll(|m| top.take(&m))? > 0 {
            last_growth = Instant::now();
        }
        if follow.ended() {
            break;
        }
        if last_growth.elapsed() >= idle {
            writeln!(out, "{}", top.table())?;
            bail!(
                "{} has not grown for {:.1} s and is unfinished: the recorder was stopped or killed",
                path.display(),
                args.idle_s
            );
        }
        if Instant::now() >= next {
            next += interval;
            if terminal {
                // Home, clear, redraw.
                write!(out, "\x1b[H\x1b[2J{}", top.table())?;
            } else {
                writeln!(out, "{}", top.line())?;
            }
            out.flush()?;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    writeln!(out, "{}", top.table())?;
    writeln!(out, "the recorder closed {}", path.display())?;
    Ok(())
}
