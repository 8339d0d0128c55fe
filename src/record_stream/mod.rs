//! What a run makes of its records as they come, in constant memory:
//! trajectory.csv a row at a time, the Table 2 measures (over the run and,
//! for a repeated helix, per cycle, into cycles.csv), and a thinned series
//! for the figures. The plant process feeds it from its loop's ring, an
//! offline run from its own loop; neither keeps the run in memory.

mod cycles;
mod decimated;
mod windows;

pub use cycles::{CycleRow, CycleSummary};
pub use decimated::Decimated;
pub use windows::{WINDOW_ROWS, WindowRow, WindowSummary};

use crate::results::{Tracking, TrackingErrors, TrajectoryCsv};
use anyhow::Result;
use cycles::Cycles;
use flexloop_msgs::PeriodRecord;
use std::path::{Path, PathBuf};
pub(crate) use windows::Windows;

/// Records kept at most for the figures: a run longer than this is drawn
/// from every 2nd, 4th, ... record and its last (a 3 s run at 1 kHz is
/// drawn whole).
/// 5.5 MB, allocated once.
pub const FIGURE_RECORDS: usize = 4096;

/// What to write and keep.
#[derive(Debug, Clone, Default)]
pub struct StreamOptions {
    /// trajectory.csv's path, if it is written.
    pub csv: Option<PathBuf>,
    /// Keep a thinned series for the figures.
    pub figures: bool,
    /// A repeated helix's cycle (forth and back), s: Table 2's measures
    /// per cycle, and cycles.csv's path if given.
    pub cycle: Option<(f64, Option<PathBuf>)>,
    /// Misses and latency per window of this length, s (a two-process
    /// run's records have timing), and latency_windows.csv's path if
    /// given.
    pub windows: Option<(f64, Option<PathBuf>)>,
}

pub use flexloop_recorder::windows::WINDOW_S;

/// What a run's records came to.
#[derive(Debug, Clone)]
pub struct Streamed {
    /// Records taken.
    pub records: u64,
    /// Table 2's measures over the whole run.
    pub errors: TrackingErrors,
    /// Per cycle, for a repeated helix.
    pub cycles: Option<CycleSummary>,
    /// The figures' series (empty unless asked for), and the stride it
    /// was thinned to (1: every record).
    pub figure_records: Vec<PeriodRecord>,
    /// Every `figure_stride`-th record is in `figure_records`.
    pub figure_stride: u64,
    /// Misses and latency per window, if asked for.
    pub windows: Option<WindowSummary>,
    /// The first file that could not be written (a full disk): it was
    /// written no further, while the measures went on.
    pub file_error: Option<String>,
    /// The windows' rows, thinned to at most
    /// [`WINDOW_ROWS`] (for the figure of latency over time).
    pub window_rows: Vec<WindowRow>,
}

/// Takes a run's records one by one ([`StreamOptions`] says what it
/// makes of them); [`Self::finish`] gives what they came to.
pub struct RecordStream {
    csv: Option<TrajectoryCsv>,
    tracking: Tracking,
    cycles: Option<Cycles>,
    figures: Option<Decimated<PeriodRecord>>,
    windows: Option<Windows>,
    records: u64,
    /// The first file that could not be written.
    file_error: Option<String>,
}

impl RecordStream {
    /// Creates the files asked for (truncating them).
    pub fn new(opts: &StreamOptions) -> Result<Self> {
        Ok(Self {
            csv: opts.csv.as_deref().map(TrajectoryCsv::create).transpose()?,
            tracking: Tracking::default(),
            cycles: match &opts.cycle {
                Some((len, path)) => Some(Cycles::new(*len, path.clone())?),
                None => None,
            },
            figures: opts.figures.then(|| Decimated::prefaulted(FIGURE_RECORDS)),
            windows: match &opts.windows {
                Some((len, path)) => Some(Windows::new(*len, path.clone())?),
                None => None,
            },
            records: 0,
            file_error: None,
        })
    }

    /// The files of a run in `dir`: trajectory.csv, cycles.csv for a
    /// repeated helix of cycle `cycle_s`, and the figures' series if
    /// `figures`.
    pub fn in_dir(dir: &Path, cycle_s: Option<f64>, figures: bool) -> Result<Self> {
        Self::new(&Self::options_in(dir, cycle_s, figures))
    }

    /// [`Self::in_dir`] of a two-process run: latency_windows.csv too, a
    /// row per [`WINDOW_S`].
    pub fn of_loops_in(dir: &Path, cycle_s: Option<f64>, figures: bool) -> Result<Self> {
        Self::new(&StreamOptions {
            windows: Some((WINDOW_S, Some(dir.join("latency_windows.csv")))),
            ..Self::options_in(dir, cycle_s, figures)
        })
    }

    fn options_in(dir: &Path, cycle_s: Option<f64>, figures: bool) -> StreamOptions {
        StreamOptions {
            csv: Some(dir.join("trajectory.csv")),
            figures,
            cycle: cycle_s.map(|c| (c, Some(dir.join("cycles.csv")))),
            windows: None,
        }
    }

    /// Takes the next record.
    ///
    /// A file that cannot be written (a full disk) is written no more;
    /// the measures go on, and [`Streamed::file_error`] says what failed.
    pub fn push(&mut self, r: &PeriodRecord) -> Result<()> {
        if let Some(c) = &mut self.csv
            && let Err(e) = c.push(r)
        {
            self.file_error.get_or_insert(format!("{e:#}"));
            self.csv = None;
        }
        self.tracking.add(r);
        if let Some(c) = &mut self.cycles {
            c.add(r)?;
        }
        if let Some(f) = &mut self.figures {
            f.push(*r);
        }
        if let Some(w) = &mut self.windows {
            w.add(r)?;
        }
        self.records += 1;
        Ok(())
    }

    /// The measures so far (for a summary written while the run goes).
    pub fn errors(&self) -> TrackingErrors {
        self.tracking.errors()
    }

    /// Flushes the files; what the records came to.
    pub fn finish(mut self) -> Result<Streamed> {
        if let Some(c) = self.csv
            && let Err(e) = c.finish()
        {
            self.file_error.get_or_insert(format!("{e:#}"));
        }
        let (figure_stride, figure_records) = match self.figures {
            Some(f) => (f.stride(), f.into_values()),
            None => (1, Vec::new()),
        };
        let (windows, window_rows) = match self.windows.map(Windows::finish).transpose()? {
            Some((s, rows, failed)) => {
                self.file_error = self.file_error.or(failed);
                (Some(s), rows)
            }
            None => (None, Vec::new()),
        };
        let cycles = match self.cycles.map(Cycles::finish).transpose()? {
            Some((c, failed)) => {
                self.file_error = self.file_error.or(failed);
                Some(c)
            }
            None => None,
        };
        Ok(Streamed {
            windows,
            window_rows,
            records: self.records,
            errors: self.tracking.errors(),
            cycles,
            file_error: self.file_error,
            figure_records,
            figure_stride,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(k: u64, q0: f64) -> PeriodRecord {
        PeriodRecord {
            seq: k,
            t: k as f64 * 1e-3,
            q: [q0, 0.0, 0.0],
            ..PeriodRecord::default()
        }
    }

    #[test]
    fn the_figures_keep_a_bounded_evenly_spaced_series() {
        let mut s = RecordStream::new(&StreamOptions {
            figures: true,
            ..StreamOptions::default()
        })
        .unwrap();
        let n = 3 * FIGURE_RECORDS as u64 + 17;
        for k in 0..n {
            s.push(&record(k, 0.0)).unwrap();
        }
        let out = s.finish().unwrap();
        assert_eq!(out.records, n);
        assert_eq!(out.figure_stride, 4);
        assert!(out.figure_records.len() <= FIGURE_RECORDS);
        assert!(out.figure_records.len() >= FIGURE_RECORDS / 2);
        for (i, r) in out.figure_records.iter().enumerate() {
            assert_eq!(r.seq, 4 * i as u64);
        }
    }

    #[test]
    fn a_short_run_keeps_every_record_for_the_figures() {
        let mut s = RecordStream::new(&StreamOptions {
            figures: true,
            ..StreamOptions::default()
        })
        .unwrap();
        for k in 0..3000 {
            s.push(&record(k, 0.0)).unwrap();
        }
        let out = s.finish().unwrap();
        assert_eq!((out.figure_records.len(), out.figure_stride), (3000, 1));
    }

    #[test]
    fn a_full_disk_stops_the_files_and_not_the_measures() {
        // /dev/full refuses every write with ENOSPC, as a full disk does.
        let full = std::path::PathBuf::from("/dev/full");
        let mut s = RecordStream::new(&StreamOptions {
            csv: Some(full.clone()),
            cycle: Some((1.0, Some(full.clone()))),
            windows: Some((1.0, Some(full))),
            figures: false,
        })
        .unwrap();
        for k in 0..2500 {
            s.push(&record(k, if k == 1200 { 1.0 } else { 0.0 }))
                .unwrap();
        }
        let out = s.finish().unwrap();
        let e = out.file_error.expect("the write error is reported");
        assert!(e.contains("/dev/full"), "{e}");
        assert_eq!(out.records, 2500);
        assert!((out.errors.joint_pos_deg.peak[0] - 1f64.to_degrees()).abs() < 1e-9);
        assert_eq!(out.cycles.unwrap().complete, 2);
        assert_eq!(out.windows.unwrap().windows, 3);
    }

    #[test]
    fn windows_count_misses_and_measure_the_round_trip_each() {
        let mut s = RecordStream::new(&StreamOptions {
            windows: Some((1.0, None)),
            ..StreamOptions::default()
        })
        .unwrap();
        // 3.5 windows of 1,000 periods; window 1 misses 7 deadlines and
        // window 2 has the slow round trips.
        for k in 0..3500u64 {
            let mut r = record(k, 0.0);
            r.wakeup_ns = 20_000;
            r.round_trip_ns = if (2000..2100).contains(&k) {
                400_000
            } else {
                50_000
            };
            if (1100..1107).contains(&k) {
                (r.missed, r.round_trip_ns) = (1, u64::MAX);
            }
            s.push(&r).unwrap();
        }
        let out = s.finish().unwrap();
        let w = out.windows.unwrap();
        assert_eq!(w.windows, 4);
        let most = w.most_misses.unwrap();
        assert_eq!((most.window, most.misses, most.answered), (1, 7, 993));
        let slow = w.worst_round_trip_p99.unwrap();
        assert_eq!(slow.window, 2);
        assert!((slow.round_trip_p99_us - 400.0).abs() < 1.0, "{slow:?}");
        assert!((slow.round_trip_p50_us - 50.0).abs() < 0.1, "{slow:?}");
        assert_eq!(w.last.unwrap().periods, 500);
        assert_eq!(out.window_rows.len(), 4);
    }

    #[test]
    fn cycles_are_measured_each_and_the_worst_kept() {
        let dir = std::env::temp_dir().join(format!("flexloop-cycles-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("cycles.csv");
        let mut s = RecordStream::new(&StreamOptions {
            cycle: Some((1.0, Some(path.clone()))),
            ..StreamOptions::default()
        })
        .unwrap();
        // 2.5 cycles of 1 s; cycle 1 has the largest error (2 rad), cycle
        // 0 the largest final.
        for k in 0..2500u64 {
            let q0 = match k {
                999 => 0.5,
                1500 => 2.0,
                _ => 0.0,
            };
            s.push(&record(k, q0)).unwrap();
        }
        let out = s.finish().unwrap();
        let c = out.cycles.unwrap();
        assert_eq!(c.complete, 2);
        let w = c.worst.unwrap();
        assert!((w.joint_pos_deg.peak[0] - 2f64.to_degrees()).abs() < 1e-9);
        assert!((w.joint_pos_deg.r#final[0] - 0.5f64.to_degrees()).abs() < 1e-9);
        let p = c.partial.unwrap();
        assert_eq!((p.cycle, p.records, p.complete), (2, 500, false));
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.lines().count(), 4, "{text}");
        assert!(text.lines().nth(2).unwrap().starts_with("1,1,1000,"));
        // The whole run's measures are the worst over all records.
        assert!((out.errors.joint_pos_deg.peak[0] - 2f64.to_degrees()).abs() < 1e-9);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
