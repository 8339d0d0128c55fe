//! A long run's deadline misses and latency window by window (a minute by
//! default): each window's row goes to latency_windows.csv as it ends;
//! the worst windows and a bounded series (for the figure of latency over
//! time) are kept. Made from the records' timing fields, so only a
//! two-process run has it.

use super::Decimated;
use anyhow::{Context, Result};
use flexloop_msgs::PeriodRecord;
use flexloop_rt::LatencyHistogram;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::PathBuf;

/// Windows kept at most for the figure (1.4 days of minutes before it
/// thins).
pub const WINDOW_ROWS: usize = 2048;

/// One window's figures.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct WindowRow {
    /// Its number, from 0.
    pub window: u64,
    /// Its first period's time, s.
    pub t_start: f64,
    /// Periods in it.
    pub periods: u64,
    /// Periods whose torque missed the deadline.
    pub misses: u64,
    /// Periods answered in time (the round trip's count; its figures are
    /// 0 when none was).
    pub answered: u64,
    /// The plant's wake-up lateness, µs: p99 and largest.
    pub wakeup_p99_us: f64,
    /// Largest wake-up lateness, µs.
    pub wakeup_max_us: f64,
    /// Round trip of the answered periods, µs: median.
    pub round_trip_p50_us: f64,
    /// 99th percentile.
    pub round_trip_p99_us: f64,
    /// Largest.
    pub round_trip_max_us: f64,
}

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

pub(super) struct Windows {
    length_s: f64,
    csv: Option<(std::io::BufWriter<std::fs::File>, PathBuf)>,
    /// The current window: number, first time, periods, misses.
    current: Option<(u64, f64, u64, u64)>,
    wakeup: LatencyHistogram,
    round_trip: LatencyHistogram,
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
    pub(super) fn new(length_s: f64, path: Option<PathBuf>) -> Result<Self> {
        let csv = match path {
            None => None,
            Some(p) => {
                let f = std::fs::File::create(&p)
                    .with_context(|| format!("cannot create {}", p.display()))?;
                let mut w = std::io::BufWriter::new(f);
                writeln!(w, "{HEADER}")?;
                Some((w, p))
            }
        };
        Ok(Self {
            length_s,
            csv,
            current: None,
            wakeup: LatencyHistogram::new("window_wakeup"),
            round_trip: LatencyHistogram::new("window_round_trip"),
            series: Decimated::prefaulted(WINDOW_ROWS),
            windows: 0,
            most_misses: None,
            worst_round_trip: None,
            last: None,
            failed: None,
        })
    }

    pub(super) fn add(&mut self, r: &PeriodRecord) -> Result<()> {
        let n = (r.t / self.length_s).floor().max(0.0) as u64;
        if let Some((w, ..)) = self.current
            && w != n
        {
            self.close()?;
        }
        let cur = self.current.get_or_insert((n, r.t, 0, 0));
        cur.2 += 1;
        if r.missed != 0 {
            cur.3 += 1;
        }
        self.wakeup.record(r.wakeup_ns);
        // A missed period has no round trip (u64::MAX in the record).
        if r.missed == 0 && r.round_trip_ns != u64::MAX {
            self.round_trip.record(r.round_trip_ns);
        }
        Ok(())
    }

    fn close(&mut self) -> Result<()> {
        let Some((window, t_start, periods, misses)) = self.current.take() else {
            return Ok(());
        };
        let (w, rt) = (self.wakeup.percentiles(), self.round_trip.percentiles());
        let answered = rt.count > 0;
        let row = WindowRow {
            window,
            t_start,
            periods,
            misses,
            wakeup_p99_us: w.p99,
            wakeup_max_us: w.max,
            answered: rt.count,
            round_trip_p50_us: if answered { rt.p50 } else { 0.0 },
            round_trip_p99_us: if answered { rt.p99 } else { 0.0 },
            round_trip_max_us: if answered { rt.max } else { 0.0 },
        };
        self.wakeup.reset();
        self.round_trip.reset();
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
        if answered
            && self
                .worst_round_trip
                .is_none_or(|m| row.round_trip_p99_us > m.round_trip_p99_us)
        {
            self.worst_round_trip = Some(row);
        }
        self.series.push(row);
        self.windows += 1;
        self.last = Some(row);
        Ok(())
    }

    /// The summary, the rows kept, and the first write error of
    /// latency_windows.csv (after it, windows are measured, not written).
    pub(super) fn finish(mut self) -> Result<(WindowSummary, Vec<WindowRow>, Option<String>)> {
        self.close()?;
        if let Some((w, p)) = &mut self.csv
            && let Err(e) = w.flush()
        {
            self.failed
                .get_or_insert(format!("cannot write {}: {e}", p.display()));
        }
        let summary = WindowSummary {
            length_s: self.length_s,
            windows: self.windows,
            most_misses: self.most_misses,
            worst_round_trip_p99: self.worst_round_trip,
            last: self.last,
        };
        Ok((summary, self.series.into_values(), self.failed))
    }
}
