//! What a run makes of its records as they come, in constant memory:
//! trajectory.csv a row at a time, the Table 2 measures (over the run and,
//! for a repeated helix, per cycle, into cycles.csv), and a thinned series
//! for the figures. The plant process feeds it from its loop's ring, an
//! offline run from its own loop; neither keeps the run in memory.

use crate::results::{Tracking, TrackingErrors, TrajectoryCsv};
use anyhow::{Context, Result};
use flexloop_msgs::PeriodRecord;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Records kept at most for the figures: a run longer than this is drawn
/// from every 2nd, 4th, ... record (a 3 s run at 1 kHz is drawn whole).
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
}

/// Table 2's measures of one cycle of a repeated helix.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CycleRow {
    /// Its number, from 0.
    pub cycle: u64,
    /// Its first record's time, s.
    pub t_start: f64,
    /// Records in it.
    pub records: u64,
    /// Whether the run went on to its end (the last one may be cut short).
    pub complete: bool,
    /// Its peaks and finals.
    pub errors: TrackingErrors,
}

/// The per-cycle measures, as a run of a repeated helix goes.
struct Cycles {
    length_s: f64,
    csv: Option<(std::io::BufWriter<std::fs::File>, PathBuf)>,
    current: Option<(u64, f64, u64, Tracking)>,
    done: u64,
    worst: Option<TrackingErrors>,
}

/// The cycles of a repeated run, for its summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CycleSummary {
    /// A cycle's length (the helix forth and back), s.
    pub length_s: f64,
    /// Cycles run to their end.
    pub complete: u64,
    /// The worst of the complete cycles' peaks and finals, each measure on
    /// its own (None before one completes).
    pub worst: Option<TrackingErrors>,
    /// The last cycle, cut short by the run's end, if it was.
    pub partial: Option<CycleRow>,
}

impl Cycles {
    fn new(length_s: f64, path: Option<PathBuf>) -> Result<Self> {
        let csv = match path {
            None => None,
            Some(p) => {
                let f = std::fs::File::create(&p)
                    .with_context(|| format!("cannot create {}", p.display()))?;
                let mut w = std::io::BufWriter::new(f);
                let mut head = vec!["cycle".to_string(), "t_start".into(), "records".into()];
                for m in [
                    "joint_pos_deg",
                    "joint_vel_deg_s",
                    "tip_pos_m",
                    "tip_vel_m_s",
                ] {
                    for kind in ["peak", "final"] {
                        head.extend((0..3).map(|i| format!("{m}_{kind}_{i}")));
                    }
                }
                writeln!(w, "{}", head.join(","))?;
                Some((w, p))
            }
        };
        Ok(Self {
            length_s,
            csv,
            current: None,
            done: 0,
            worst: None,
        })
    }

    fn add(&mut self, r: &PeriodRecord) -> Result<()> {
        let n = (r.t / self.length_s).floor().max(0.0) as u64;
        if let Some((c, ..)) = self.current
            && c != n
        {
            self.close(true)?;
        }
        let cur = self.current.get_or_insert((n, r.t, 0, Tracking::default()));
        cur.2 += 1;
        cur.3.add(r);
        Ok(())
    }

    /// Ends the current cycle: a row of cycles.csv, and the worst.
    fn close(&mut self, complete: bool) -> Result<Option<CycleRow>> {
        let Some((cycle, t_start, records, t)) = self.current.take() else {
            return Ok(None);
        };
        let row = CycleRow {
            cycle,
            t_start,
            records,
            complete,
            errors: t.errors(),
        };
        if let Some((w, p)) = &mut self.csv {
            let e = &row.errors;
            let mut line = format!("{cycle},{t_start},{records}");
            for pf in [
                e.joint_pos_deg,
                e.joint_vel_deg_s,
                e.tip_pos_m,
                e.tip_vel_m_s,
            ] {
                for v in pf.peak.iter().chain(&pf.r#final) {
                    line += &format!(",{v:e}");
                }
            }
            writeln!(w, "{line}").with_context(|| format!("cannot write {}", p.display()))?;
        }
        if complete {
            self.done += 1;
            self.worst = Some(match self.worst {
                None => row.errors,
                Some(w) => w.worst(&row.errors),
            });
        }
        Ok(Some(row))
    }

    fn finish(mut self) -> Result<CycleSummary> {
        let partial = self.close(false)?;
        if let Some((w, p)) = &mut self.csv {
            w.flush()
                .with_context(|| format!("cannot write {}", p.display()))?;
        }
        Ok(CycleSummary {
            length_s: self.length_s,
            complete: self.done,
            worst: self.worst,
            partial,
        })
    }
}

/// At most [`FIGURE_RECORDS`] records, evenly spread over the run so far:
/// when full, every other one is dropped and the stride doubles.
struct Thinned {
    kept: Vec<PeriodRecord>,
    stride: u64,
    seen: u64,
}

impl Thinned {
    fn new() -> Self {
        // Written once now: the memory of a run's first second is that of
        // its last.
        let mut kept = vec![PeriodRecord::default(); FIGURE_RECORDS];
        kept.clear();
        Self {
            kept,
            stride: 1,
            seen: 0,
        }
    }

    fn add(&mut self, r: &PeriodRecord) {
        if self.seen.is_multiple_of(self.stride) {
            if self.kept.len() == FIGURE_RECORDS {
                let mut i = 0;
                self.kept.retain(|_| {
                    i += 1;
                    i % 2 == 1
                });
                self.stride *= 2;
            }
            if self.seen.is_multiple_of(self.stride) {
                self.kept.push(*r);
            }
        }
        self.seen += 1;
    }
}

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
}

/// Takes a run's records one by one ([`StreamOptions`] says what it
/// makes of them); [`Self::finish`] gives what they came to.
pub struct RecordStream {
    csv: Option<TrajectoryCsv>,
    tracking: Tracking,
    cycles: Option<Cycles>,
    figures: Option<Thinned>,
    records: u64,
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
            figures: opts.figures.then(Thinned::new),
            records: 0,
        })
    }

    /// The files of a run in `dir`: trajectory.csv, cycles.csv for a
    /// repeated helix of cycle `cycle_s`, and the figures' series if
    /// `figures`.
    pub fn in_dir(dir: &Path, cycle_s: Option<f64>, figures: bool) -> Result<Self> {
        Self::new(&StreamOptions {
            csv: Some(dir.join("trajectory.csv")),
            figures,
            cycle: cycle_s.map(|c| (c, Some(dir.join("cycles.csv")))),
        })
    }

    /// Takes the next record.
    pub fn push(&mut self, r: &PeriodRecord) -> Result<()> {
        if let Some(c) = &mut self.csv {
            c.push(r)?;
        }
        self.tracking.add(r);
        if let Some(c) = &mut self.cycles {
            c.add(r)?;
        }
        if let Some(f) = &mut self.figures {
            f.add(r);
        }
        self.records += 1;
        Ok(())
    }

    /// The measures so far (for a summary written while the run goes).
    pub fn errors(&self) -> TrackingErrors {
        self.tracking.errors()
    }

    /// Flushes the files; what the records came to.
    pub fn finish(self) -> Result<Streamed> {
        if let Some(c) = self.csv {
            c.finish()?;
        }
        let (figure_records, figure_stride) = match self.figures {
            Some(f) => (f.kept, f.stride),
            None => (Vec::new(), 1),
        };
        Ok(Streamed {
            records: self.records,
            errors: self.tracking.errors(),
            cycles: self.cycles.map(Cycles::finish).transpose()?,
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
