//! Reports made from a recording alone (`flexloop report RUN.mcap`, and
//! `flexloop run`, which makes its tables and figures the same way, so a
//! run whose plant died still gets them up to the death): the plant's
//! record rebuilt from the state channel bit for bit, trajectory.csv, the
//! tracking figures, latency histograms rebuilt from the per-period
//! figures, and a summary.

use crate::results::{TrackingErrors, latency_map, write_hgrms, write_trajectory_csv};
use anyhow::{Result, bail};
use flexloop_node::Sample;
use flexloop_recorder::{Channel, Recording};
use flexloop_rt::LatencyHistogram;
use serde_json::{Value, json};
use std::path::Path;

/// A float of a message (`null`, written for NaN, reads as NaN).
fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

fn v3(v: &Value) -> [f64; 3] {
    [f(&v[0]), f(&v[1]), f(&v[2])]
}

/// The plant's record of one period from its state message.
pub fn sample_of(m: &Value) -> Sample {
    let mut s = Sample {
        t: f(&m["t"]),
        q: v3(&m["q"]),
        qd: v3(&m["qd"]),
        q_des: v3(&m["q_des"]),
        qd_des: v3(&m["qd_des"]),
        tip: v3(&m["tip"]),
        tip_vel: v3(&m["tip_vel"]),
        tip_des: v3(&m["tip_des"]),
        tip_vel_des: v3(&m["tip_vel_des"]),
        torque: v3(&m["torque"]),
        stage: m["stage"].as_u64().unwrap_or(1) as u8,
        plant_mode: m["plant_mode"].as_u64().unwrap_or(0) as u8,
        link2_tip_v: f(&m["link2_tip_v"]),
        link2_tip_v_rate: f(&m["link2_tip_v_rate"]),
        link3_tip_slope: f(&m["link3_tip_slope"]),
        link3_tip_slope_rate: f(&m["link3_tip_slope_rate"]),
        ..Sample::default()
    };
    let qf = m["q_f"].as_array().map_or(&[][..], |a| a.as_slice());
    let qfd = m["qd_f"].as_array().map_or(&[][..], |a| a.as_slice());
    let n = qf.len().min(qfd.len()).min(s.qf.len());
    s.n_flex = n;
    for i in 0..n {
        s.qf[i] = f(&qf[i]);
        s.qfd[i] = f(&qfd[i]);
    }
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
    pub samples: Vec<Sample>,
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
