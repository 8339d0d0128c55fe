//! Reports made from a recording alone (`flexloop report RUN.mcap`, and
//! `flexloop run`, which makes its tables and figures the same way, so a
//! run whose plant died still gets them up to the death): the plant's
//! record rebuilt from the state channel bit for bit, trajectory.csv, the
//! tracking figures, latency histograms rebuilt from the per-period
//! figures, and a summary.

mod csv;
mod fold;

pub use fold::{EVENTS_CAP, SERIES_CAP};

use crate::record_stream::{Decimated, Windows};
use crate::results::{latency_map, write_hgrms};
use anyhow::{Result, anyhow, bail};
use csv::TrajectoryCsv;
use flexloop_msgs::record::Slot;
use flexloop_msgs::{FIELDS, Kind};
use flexloop_node::PeriodRecord;
use flexloop_recorder::{Channel, Info, Reader, printable};
use flexloop_rt::LatencyHistogram;
use fold::Fold;
use serde_json::{Value, json};
use std::path::Path;

/// A float of a message (`null`, written for NaN, reads as NaN).
fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// The plant's record of one period from its state message: every field
/// the record's list sends to the state channel, read by its key. A
/// missing integer keeps the default; floats missing or `null` are NaN;
/// arrays take what fits.
pub fn sample_of(m: &Value) -> PeriodRecord {
    let mut s = PeriodRecord::default();
    for field in FIELDS.iter().filter(|f| f.outputs.state) {
        let v = &m[field.key];
        match field.slot(&mut s) {
            Slot::U64(x) => *x = v.as_u64().unwrap_or(*x),
            Slot::U32(x) if field.kind == Kind::Flag => {
                *x = v.as_bool().map_or(*x, u32::from);
            }
            Slot::U32(x) => *x = v.as_u64().and_then(|n| u32::try_from(n).ok()).unwrap_or(*x),
            Slot::F64(x) => *x = f(v),
            Slot::F64s(x) => {
                let a = v.as_array().map_or(&[][..], |a| a.as_slice());
                let n = if field.kind == Kind::Flex {
                    a.len().min(x.len())
                } else {
                    x.len()
                };
                for i in 0..n {
                    x[i] = a.get(i).map_or(f64::NAN, f);
                }
            }
        }
    }
    // The coordinates in use: as many as both arrays hold.
    let len = |key: &str| m[key].as_array().map_or(0, Vec::len);
    let (qf, qfd) = (
        flexloop_msgs::record::field("qf"),
        flexloop_msgs::record::field("qfd"),
    );
    let n = match (qf, qfd) {
        (Some(a), Some(b)) => len(a.key).min(len(b.key)),
        _ => 0,
    };
    s.n_flex = n.min(flexloop_msgs::MAX_FLEX) as u32;
    s
}

/// The processes' histograms (plant: wake-up, round trip, integration;
/// controller: state latency, control law, total; with the law on a
/// board, the link's hops: out, the law on the board, back), each a
/// .hgrm file.
pub const HISTOGRAMS: [&str; 9] = [
    "plant_wakeup",
    "round_trip",
    "plant_integration",
    "controller_state_latency",
    "control_law",
    "controller_total",
    // Named once, where the controller records them.
    flexloop_node::LINK_HOPS[0],
    flexloop_node::LINK_HOPS[1],
    flexloop_node::LINK_HOPS[2],
];

/// Where a report writes, and what.
#[derive(Debug, Clone, Copy)]
pub struct Output<'a> {
    /// The directory of trajectory.csv, the .hgrm files and the figures.
    pub dir: &'a Path,
    /// Write only the .hgrm files not in `dir` already (the processes'
    /// own, which are exact, win).
    pub keep_hgrms: bool,
    /// Draw the tracking figures.
    pub plots: bool,
}

/// What a report found in a recording.
#[derive(Debug)]
pub struct FromRecording {
    /// Periods of the plant's record (of the last plant run if there were
    /// several): rows of trajectory.csv.
    pub cycles: u64,
    /// The `seq` of the last period read.
    pub last_period: Option<u64>,
    /// The summary of what the recording holds.
    pub summary: Value,
    /// What the reader found besides the messages.
    pub info: Info,
}

/// Reads the recording `reader` opened at `path` in one pass, writing
/// trajectory.csv as it goes, then the histograms rebuilt from the
/// per-period figures and (with `out.plots`) the tracking figures. The
/// memory it keeps does not grow with the recording: counters, peaks,
/// histograms, at most [`EVENTS_CAP`] events and, for the figures, at
/// most [`SERIES_CAP`] periods (a longer run is drawn from every second,
/// fourth, ... period). No trajectory.csv is left if it fails.
pub fn analyse(mut reader: Reader, path: &Path, out: &Output<'_>) -> Result<FromRecording> {
    let csv = TrajectoryCsv::create(&out.dir.join("trajectory.csv"))?;
    // The recording's windows, if it has them (the recorder writes them
    // since issue 22), replace a plant's latency_windows.csv: a report is
    // made in a run only when the plant died, its own file cut short.
    let windows_csv = Some(out.dir.join("latency_windows.csv"));
    let mut fold = Fold::new(Some(csv), windows_csv);
    let mut pass = || -> Result<()> {
        while let Some(m) = reader.next() {
            let m = m?;
            // Known from the first file's metadata, before any message.
            fold.mid_run = reader.info().first_piece.is_some_and(|k| k > 0);
            fold.take(&m)?;
        }
        Ok(())
    };
    let pass = pass();
    let csv = fold.take_csv().expect("given above");
    let checked = pass
        // A message's error may quote the file's text (serde's do).
        .map_err(|e| anyhow!("{}: {}", path.display(), printable(&format!("{e:#}"))))
        .and_then(|()| check(&fold, path))
        .map_err(|e| match &reader.info().damaged {
            // What came before the damage is not a whole plant record.
            Some(d) => anyhow!("{d}; no report from what came before it: {e:#}"),
            None => e,
        });
    if let Err(e) = checked {
        csv.abandon();
        return Err(e);
    }
    csv.finish()?;
    let info = reader.info().clone();
    let histograms: Vec<LatencyHistogram> = fold
        .histograms
        .iter()
        .filter(|h| h.count() > 0)
        .cloned()
        .collect();
    let missing: Vec<LatencyHistogram> = histograms
        .iter()
        .filter(|h| !out.keep_hgrms || !out.dir.join(format!("{}.hgrm", h.name())).exists())
        .cloned()
        .collect();
    write_hgrms(out.dir, &missing)?;
    let lockstep = fold.config["lockstep"] == true;
    let mut summary = json!({
        "case": fold.config["case"],
        "mode": if lockstep { "lockstep" } else { "real-time" },
        "rate_hz": fold.config["rate_hz"],
        "duration_s": fold.config["duration_s"],
        "cycles": fold.cycles,
        "deadline_misses": fold.misses,
        "safe_mode_entries": fold.safe_mode_entries,
        "counters": {"plant": {"last_accepted_cycle": fold.last_accepted}},
        "events": fold.events,
        "errors": fold.errors,
        "latency_us": latency_map(&histograms),
        "recording": recording_json(&info, path, fold.cycles, fold.torques),
    });
    if fold.events_dropped > 0 {
        summary["events_not_listed"] = fold.events_dropped.into();
    }
    let windows = fold.windows.take().map(Windows::finish).transpose()?;
    let window_rows = match windows {
        Some((windows, rows, failed)) => {
            summary["latency_windows"] = serde_json::to_value(windows)?;
            if let Some(e) = failed {
                summary["file_error"] = e.into();
            }
            rows
        }
        None => Vec::new(),
    };
    if out.plots {
        let title = title(&fold.config);
        let series = std::mem::replace(&mut fold.series, Decimated::new(2)).into_values();
        crate::plots::tracking_figures(&series, &title, out.dir)?;
        if window_rows.len() > 1 {
            crate::plots::latency_over_time_figure(&window_rows, &title, out.dir)?;
        }
    }
    Ok(FromRecording {
        cycles: fold.cycles,
        last_period: fold.last_seq,
        summary,
        info,
    })
}

impl FromRecording {
    /// The error a report from a damaged recording ends with, once its
    /// outputs are written from what came before the damage: where it
    /// stopped, and up to which period it read.
    pub fn damage(&self) -> Option<anyhow::Error> {
        let d = self.info.damaged.as_ref()?;
        let upto = self
            .last_period
            .map_or_else(|| "no period".into(), |k| format!("period {k}"));
        Some(anyhow!(
            "{d}; read up to {upto}, reported from what came before"
        ))
    }
}

/// The recording must hold a whole plant record.
fn check(fold: &Fold, path: &Path) -> Result<()> {
    if fold.cycles == 0 {
        bail!("{} holds no state messages", path.display());
    }
    if fold.gaps > 0 {
        bail!(
            "{} misses periods of the plant's record ({} gaps): no trajectory can be made from it",
            path.display(),
            fold.gaps
        );
    }
    Ok(())
}

/// What the recording is: its path, whether the recorder closed it, what
/// it counted.
pub fn recording_json(info: &Info, path: &Path, states: u64, torques: u64) -> Value {
    json!({
        "path": path.display().to_string(),
        "finished": info.finished,
        "cut_off": info.cut_off,
        "damaged": info.damaged.as_ref().map(ToString::to_string),
        "states": states,
        "torques": torques,
        "recorder": info.recorder,
        "pieces": info.pieces,
        "sequence_gaps": info.sequence_gaps,
    })
}

/// [`recording_json`] of the recording at `path`, counted in one pass
/// (for `flexloop run`'s summary).
///
/// # Errors
/// It cannot be read.
pub fn count(path: &Path) -> Result<Value> {
    let mut reader = Reader::open(path)?;
    let (mut states, mut torques) = (0, 0);
    for m in &mut reader {
        let m = m?;
        states += u64::from(m.channel == Channel::State);
        torques += u64::from(m.channel == Channel::Torque);
    }
    Ok(recording_json(reader.info(), path, states, torques))
}

/// The figures' title for a recording of the plant configuration `c`.
pub fn title(c: &Value) -> String {
    format!(
        "{} ({}, two processes)",
        c["case"].as_str().unwrap_or("recording"),
        c["description"].as_str().unwrap_or("")
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use flexloop_msgs::record::{Slot, field};
    use flexloop_recorder::channels::{Channel, state_json};

    /// A record whose every field holds a value of its own (the flexible
    /// coordinates: 5 in use, the rest a value no reader may bring back).
    fn distinct() -> PeriodRecord {
        let mut r = PeriodRecord::default();
        for (i, f) in FIELDS.iter().enumerate() {
            let base = 1.0 + i as f64 * 100.0;
            match f.slot(&mut r) {
                Slot::U64(x) => *x = 1000 + i as u64,
                Slot::U32(x) if f.kind == Kind::Flag => *x = 1,
                Slot::U32(x) => *x = 2 + i as u32,
                Slot::F64(x) => *x = base + 0.125,
                Slot::F64s(x) => {
                    for (j, v) in x.iter_mut().enumerate() {
                        *v = base + j as f64 / 7.0;
                    }
                }
            }
        }
        r.n_flex = 5;
        r.qf[5..].fill(-1.0);
        r.qfd[5..].fill(-1.0);
        r
    }

    #[test]
    fn every_state_field_is_written_and_read_back_bit_for_bit() {
        let r = distinct();
        let message: Value = serde_json::from_slice(&state_json(&r)).unwrap();
        let back = sample_of(&message);
        for f in FIELDS {
            if f.outputs.state && f.kind == Kind::Flex {
                assert_eq!(f.floats(&back), f.floats(&r), "{} differs", f.name);
            } else if f.outputs.state {
                assert_eq!(f.view(&back), f.view(&r), "{} differs", f.name);
            }
        }
        assert_eq!(back.n_flex, 5);
        assert_eq!(back.qf[..5], r.qf[..5]);
        assert!(back.qf[5..].iter().all(|v| *v == 0.0), "beyond n_flex");
        // The message has exactly the state fields' keys, and the schema
        // declares each of them.
        let keys: Vec<&str> = message
            .as_object()
            .unwrap()
            .keys()
            .map(|k| k.as_str())
            .collect();
        let schema: Value = serde_json::from_str(&Channel::State.json_schema()).unwrap();
        let declared = schema["properties"].as_object().unwrap();
        for f in FIELDS {
            assert_eq!(keys.contains(&f.key), f.outputs.state, "{}", f.key);
            assert_eq!(declared.contains_key(f.key), f.outputs.state, "{}", f.key);
        }
        assert_eq!(message["missed"], true);
    }

    /// The report's trajectory.csv, written row by row, is the plant's
    /// (`results::write_trajectory_csv`) byte for byte, also after a
    /// restart; and it takes its name only when finished.
    #[test]
    fn trajectory_csv_streamed_equals_the_one_written_whole() {
        let dir = std::env::temp_dir().join(format!("flexloop-csv-stream-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (whole, streamed) = (dir.join("whole.csv"), dir.join("trajectory.csv"));
        let mut a = distinct();
        let mut b = distinct();
        b.seq += 1;
        b.t += 0.001;
        crate::results::write_trajectory_csv(&whole, &[a, b]).unwrap();
        let mut csv = TrajectoryCsv::create(&streamed).unwrap();
        a.n_flex = 2;
        csv.row(&a).unwrap();
        csv.restart().unwrap();
        a.n_flex = 5;
        csv.row(&a).unwrap();
        csv.row(&b).unwrap();
        assert!(!streamed.exists(), "not before it is finished");
        csv.finish().unwrap();
        let same = std::fs::read(&whole).unwrap() == std::fs::read(&streamed).unwrap();
        let left = std::fs::read_dir(&dir).unwrap().count();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(same, "the streamed trajectory.csv differs");
        assert_eq!(left, 2, "no temporary file left");
    }

    #[test]
    fn trajectory_csv_has_a_column_per_value_of_every_csv_field() {
        let dir = std::env::temp_dir().join(format!("flexloop-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("trajectory.csv");
        let r = distinct();
        crate::results::write_trajectory_csv(&path, &[r, r]).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        let mut lines = text.lines();
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        let row: Vec<f64> = lines
            .next()
            .unwrap()
            .split(',')
            .map(|v| v.parse().unwrap())
            .collect();
        assert_eq!(head.len(), row.len());
        let mut col = 0;
        for f in FIELDS.iter().filter(|f| f.outputs.csv) {
            let names = f.columns(5);
            let values: Vec<f64> = match f.view(&r) {
                flexloop_msgs::record::View::U64(v) => vec![v as f64],
                flexloop_msgs::record::View::U32(v) => vec![f64::from(v)],
                flexloop_msgs::record::View::F64(v) => vec![v],
                flexloop_msgs::record::View::F64s(_) => f.floats(&r).to_vec(),
            };
            assert_eq!(names.len(), values.len(), "{}", f.name);
            for (name, v) in names.iter().zip(values) {
                assert_eq!(head[col], name);
                assert_eq!(row[col], v, "{name}");
                col += 1;
            }
        }
        assert_eq!(col, head.len(), "a column no field has");
        // The columns trajectory.csv has always had, in their order.
        assert_eq!(&head[..4], ["t_s", "q1", "q2", "q3"]);
        assert_eq!(&head[head.len() - 2..], ["stage", "plant_mode"]);
        assert_eq!(field("tip").unwrap().columns(5)[0], "tip_x");
    }
}
