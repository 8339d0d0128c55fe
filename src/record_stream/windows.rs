//! A long run's deadline misses and latency window by window (a minute by
//! default): each window's row goes to latency_windows.csv as it ends;
//! the worst windows and a bounded series (for the figure of latency over
//! time) are kept. Made from the records' timing fields, so only a
//! two-process run has it. The windows themselves are
//! [`flexloop_recorder::windows::LatencyWindows`], the recorder's and the
//! report's too.

use super::Decimated;
use anyhow::Result;
use flexloop_msgs::PeriodRecord;
use flexloop_recorder::windows::LatencyWindows;
pub use flexloop_recorder::windows::WindowRow;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::PathBuf;

/// Windows kept at most for the figure (1.4 days of minutes before it
/// thins).
pub const WINDOW_ROWS: usize = 2048;

/// The windows of a run, for its summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WindowSummary {
    /// A window's length, s.
    pub length_s: f64,
    /// Windows run (the last one may be short).
    pub windows: u64,
    /// The window with the most misses (the first of equals).
    pub most_misses: Option<WindowRow>,
    /// The window with the largest round-trip p99.
    pub worst_round_trip_p99: Option<WindowRow>,
    /// The last window.
    pub last: Option<WindowRow>,
}

/// A run's windows as they end: latency_windows.csv, the worst and the
/// last, and the rows thinned for the figure. Fed with records
/// ([`Self::add`]) or with the rows a recording holds ([`Self::row`]).
pub(crate) struct Windows {
    windows_of: LatencyWindows,
    csv: Option<(std::io::BufWriter<flexloop_files::Partial>, PathBuf)>,
    series: Decimated<WindowRow>,
    windows: u64,
    most_misses: Option<WindowRow>,
    worst_round_trip: Option<WindowRow>,
    last: Option<WindowRow>,
    /// The first write error of latency_windows.csv.
    failed: Option<String>,
}

const HEADER: &str = "window,t_start,periods,misses,answered,wakeup_p99_us,wakeup_max_us,round_trip_p50_us,round_trip_p99_us,round_trip_max_us";

impl Windows {
    pub(crate) fn new(length_s: f64, path: Option<PathBuf>) -> Result<Self> {
        let csv = match path {
            None => None,
            Some(p) => {
                let f = crate::results::create_partial(&p)?;
                let mut w = std::io::BufWriter::new(f);
                writeln!(w, "{HEADER}")?;
                Some((w, p))
            }
        };
        Ok(Self {
            windows_of: LatencyWindows::new(length_s),
            csv,
            series: Decimated::prefaulted(WINDOW_ROWS),
            windows: 0,
            most_misses: None,
            worst_round_trip: None,
            last: None,
            failed: None,
        })
    }

    pub(super) fn add(&mut self, r: &PeriodRecord) -> Result<()> {
        if let Some(row) = self.windows_of.add(r) {
            self.row(row);
        }
        Ok(())
    }

    /// One window's row, ended.
    pub(crate) fn row(&mut self, row: WindowRow) {
        if let Some((out, p)) = &mut self.csv {
            let r = &row;
            let written = writeln!(
                out,
                "{},{},{},{},{},{},{},{},{},{}",
                r.window,
                r.t_start,
                r.periods,
                r.misses,
                r.answered,
                r.wakeup_p99_us,
                r.wakeup_max_us,
                r.round_trip_p50_us,
                r.round_trip_p99_us,
                r.round_trip_max_us
            )
            .map_err(|e| format!("cannot write {}: {e}", p.display()));
            if let Err(e) = written {
                self.failed = Some(e);
                self.csv = None;
            }
        }
        if self.most_misses.is_none_or(|m| row.misses > m.misses) {
            self.most_misses = Some(row);
        }
        if row.answered > 0
            && self
                .worst_round_trip
                .is_none_or(|m| row.round_trip_p99_us > m.round_trip_p99_us)
        {
            self.worst_round_trip = Some(row);
        }
        self.series.push(row);
        self.windows += 1;
        self.last = Some(row);
    }

    /// The summary, the rows kept, and the first write error of
    /// latency_windows.csv (after it, windows are measured, not written).
    pub(crate) fn finish(mut self) -> Result<(WindowSummary, Vec<WindowRow>, Option<String>)> {
        if let Some(row) = self.windows_of.finish() {
            self.row(row);
        }
        // Named when whole; a file a write error stopped keeps .partial.
        if let Some((w, p)) = self.csv.take()
            && self.failed.is_none()
            && let Err(e) = crate::results::finish_partial(w, &p)
        {
            self.failed.get_or_insert(format!("{e:#}"));
        }
        let summary = WindowSummary {
            length_s: self.windows_of.length_s(),
            windows: self.windows,
            most_misses: self.most_misses,
            worst_round_trip_p99: self.worst_round_trip,
            last: self.last,
        };
        Ok((summary, self.series.into_values(), self.failed))
    }
}
