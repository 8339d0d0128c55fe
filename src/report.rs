//! Reports made from a recording alone (`flexloop report RUN.mcap`, and
//! `flexloop run`, which makes its tables and figures the same way, so a
//! run whose plant died still gets them up to the death): the plant's
//! record rebuilt from the state channel bit for bit, trajectory.csv, the
//! tracking figures, latency histograms rebuilt from the per-period
//! figures, and a summary.

use crate::results::{TrackingErrors, latency_map, write_hgrms, write_trajectory_csv};
use anyhow::{Result, bail};
use flexloop_msgs::record::Slot;
use flexloop_msgs::{FIELDS, Kind};
use flexloop_node::PeriodRecord;
use flexloop_recorder::{Channel, Recording};
use flexloop_rt::LatencyHistogram;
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
/// controller: state latency, control law, total), each a .hgrm file.
pub const HISTOGRAMS: [&str; 6] = [
    "plant_wakeup",
    "round_trip",
    "plant_integration",
    "controller_state_latency",
    "control_law",
    "controller_total",
];

/// What a report found in a recording.
#[derive(Debug)]
pub struct FromRecording {
    /// The plant's record, one per period recorded (of the last plant run
    /// if there were several).
    pub samples: Vec<PeriodRecord>,
    /// The six latency histograms rebuilt from the per-period figures.
    pub histograms: Vec<LatencyHistogram>,
    /// The summary of what the recording holds.
    pub summary: Value,
}

/// The plant's configuration message, if one was recorded.
fn plant_config(rec: &Recording) -> Value {
    rec.of(Channel::Config)
        .find(|c| c["source"] == "plant")
        .map_or(Value::Null, |c| c["config"].clone())
}

/// Reads what `rec` holds: samples, histograms and a summary.
pub fn analyse(rec: &Recording, path: &Path) -> Result<FromRecording> {
    let config = plant_config(rec);
    let mut samples = Vec::new();
    let mut epoch = None;
    let mut misses = 0u64;
    let mut gaps = 0u64;
    let mut last_accepted = None;
    for m in rec.of(Channel::State) {
        // A restarted plant starts a new record.
        if epoch != Some(m["epoch"].as_u64()) {
            epoch = Some(m["epoch"].as_u64());
            samples.clear();
        }
        let seq = m["seq"].as_u64().unwrap_or(0) as usize;
        if seq != samples.len() {
            gaps += 1;
        }
        misses += u64::from(m["missed"] == true);
        if m["missed"] != true {
            last_accepted = Some(seq);
        }
        samples.push(sample_of(m));
    }
    if samples.is_empty() {
        bail!("{} holds no state messages", path.display());
    }
    if gaps > 0 {
        bail!(
            "{} misses periods of the plant's record ({} gaps): no trajectory can be made from it",
            path.display(),
            gaps
        );
    }
    let lockstep = config["lockstep"] == true;
    let period_ns = (f(&config["period_s"]) * 1e9).round();
    let mut h = HISTOGRAMS.map(LatencyHistogram::new);
    for m in rec.of(Channel::Latency) {
        let seq = m["seq"].as_u64().unwrap_or(0);
        if let Some(w) = m["plant_wakeup_ns"].as_u64()
            && seq > 0
            && !lockstep
            && period_ns > 0.0
        {
            h[0].record_corrected(w, period_ns as u64);
        }
        if let Some(r) = m["round_trip_ns"].as_u64() {
            h[1].record(r);
        }
        if let Some(i) = m["plant_integration_ns"].as_u64() {
            h[2].record(i);
        }
    }
    for m in rec.of(Channel::Torque) {
        let ns = |k: &str| m[k].as_u64().unwrap_or(0);
        h[3].record(ns("receive_ns").saturating_sub(ns("state_publish_ns")));
        h[4].record(ns("computed_ns").saturating_sub(ns("receive_ns")));
        h[5].record(ns("publish_ns").saturating_sub(ns("receive_ns")));
    }
    let events: Vec<Value> = rec.of(Channel::Events).cloned().collect();
    let safe = events.iter().filter(|e| e["kind"] == "safe_mode").count();
    let histograms: Vec<LatencyHistogram> = h.into_iter().filter(|h| h.count() > 0).collect();
    let summary = json!({
        "case": config["case"],
        "mode": if lockstep { "lockstep" } else { "real-time" },
        "rate_hz": config["rate_hz"],
        "duration_s": config["duration_s"],
        "cycles": samples.len(),
        "deadline_misses": misses,
        "safe_mode_entries": safe,
        "counters": {"plant": {"last_accepted_cycle": last_accepted}},
        "events": events,
        "errors": TrackingErrors::of(&samples),
        "latency_us": latency_map(&histograms),
        "recording": recording_json(rec, path, samples.len()),
    });
    Ok(FromRecording {
        samples,
        histograms,
        summary,
    })
}

/// What the recording is: its path, whether the recorder closed it, what
/// it counted.
pub fn recording_json(rec: &Recording, path: &Path, states: usize) -> Value {
    json!({
        "path": path.display().to_string(),
        "finished": rec.finished,
        "cut_off": rec.cut_off,
        "states": states,
        "torques": rec.of(Channel::Torque).count(),
        "recorder": rec.recorder,
    })
}

/// Writes trajectory.csv, the histograms (with `keep_hgrms`, only those
/// not in `dir` already: the processes' own, which are exact, win) and,
/// with `plots`, the tracking figures into `dir`.
pub fn write(
    r: &FromRecording,
    config_title: &str,
    dir: &Path,
    keep_hgrms: bool,
    plots: bool,
) -> Result<()> {
    write_trajectory_csv(&dir.join("trajectory.csv"), &r.samples)?;
    let missing: Vec<LatencyHistogram> = r
        .histograms
        .iter()
        .filter(|h| !keep_hgrms || !dir.join(format!("{}.hgrm", h.name())).exists())
        .cloned()
        .collect();
    write_hgrms(dir, &missing)?;
    if plots {
        crate::plots::tracking_figures(&r.samples, config_title, dir)?;
    }
    Ok(())
}

/// The figures' title for a recording.
pub fn title(rec: &Recording) -> String {
    let c = plant_config(rec);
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
