//! Table 2's measures per cycle of a repeated helix, written to
//! cycles.csv as each cycle ends; the worst cycle kept.

use crate::results::{Tracking, TrackingErrors};
use anyhow::Result;
use flexloop_msgs::PeriodRecord;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::PathBuf;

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
pub(super) struct Cycles {
    length_s: f64,
    csv: Option<(std::io::BufWriter<flexloop_files::Partial>, PathBuf)>,
    current: Option<(u64, f64, u64, Tracking)>,
    done: u64,
    worst: Option<TrackingErrors>,
    /// The first write error of cycles.csv.
    failed: Option<String>,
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
    pub(super) fn new(length_s: f64, path: Option<PathBuf>) -> Result<Self> {
        let csv = match path {
            None => None,
            Some(p) => {
                let f = crate::results::create_partial(&p)?;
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
            failed: None,
        })
    }

    pub(super) fn add(&mut self, r: &PeriodRecord) -> Result<()> {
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
            if let Err(e) = writeln!(w, "{line}") {
                self.failed = Some(format!("cannot write {}: {e}", p.display()));
                self.csv = None;
            }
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

    /// The summary, and the first write error of cycles.csv (after it,
    /// the rows are measured but no longer written).
    pub(super) fn finish(mut self) -> Result<(CycleSummary, Option<String>)> {
        let partial = self.close(false)?;
        // Named when whole; a file a write error stopped keeps .partial.
        if let Some((w, p)) = self.csv.take()
            && self.failed.is_none()
            && let Err(e) = crate::results::finish_partial(w, &p)
        {
            self.failed.get_or_insert(format!("{e:#}"));
        }
        let summary = CycleSummary {
            length_s: self.length_s,
            complete: self.done,
            worst: self.worst,
            partial,
        };
        Ok((summary, self.failed))
    }
}
