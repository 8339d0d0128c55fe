//! What a run reports: the paper's Table 2 error measures, summary.json and
//! trajectory.csv.

use anyhow::{Context, Result};
use flexloop_msgs::record::View;
use flexloop_msgs::{FIELDS, Field, Kind};
use flexloop_node::PeriodRecord;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;

/// Peak and final absolute error per axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PeakFinal {
    /// max |e| over the run.
    pub peak: [f64; 3],
    /// |e| at the run's last sample.
    pub r#final: [f64; 3],
}

/// The error measures of the paper's Table 2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackingErrors {
    /// Joint position errors e = q_r - q_r^d, deg.
    pub joint_pos_deg: PeakFinal,
    /// Joint velocity errors, deg/s.
    pub joint_vel_deg_s: PeakFinal,
    /// Tip position errors z_n - z_n^d per axis, m.
    pub tip_pos_m: PeakFinal,
    /// Tip velocity errors, m/s.
    pub tip_vel_m_s: PeakFinal,
}

fn peak_final(samples: &[PeriodRecord], err: impl Fn(&PeriodRecord) -> [f64; 3]) -> PeakFinal {
    let mut peak = [0.0f64; 3];
    for s in samples {
        let e = err(s);
        for i in 0..3 {
            peak[i] = peak[i].max(e[i].abs());
        }
    }
    let last = samples.last().map(&err).unwrap_or([0.0; 3]);
    PeakFinal {
        peak,
        r#final: last.map(f64::abs),
    }
}

impl TrackingErrors {
    /// Computes the measures over a run.
    pub fn of(samples: &[PeriodRecord]) -> Self {
        let deg = 180.0 / std::f64::consts::PI;
        let diff = |a: [f64; 3], b: [f64; 3], k: f64| {
            [(a[0] - b[0]) * k, (a[1] - b[1]) * k, (a[2] - b[2]) * k]
        };
        Self {
            joint_pos_deg: peak_final(samples, |s| diff(s.q, s.q_des, deg)),
            joint_vel_deg_s: peak_final(samples, |s| diff(s.qd, s.qd_des, deg)),
            tip_pos_m: peak_final(samples, |s| diff(s.tip, s.tip_des, 1.0)),
            tip_vel_m_s: peak_final(samples, |s| diff(s.tip_vel, s.tip_vel_des, 1.0)),
        }
    }
}

/// Writes trajectory.csv: one row per control period, a column (or three,
/// or one per flexible coordinate) per field of the record's list that
/// goes to the CSV ([`flexloop_msgs::FIELDS`]).
pub fn write_trajectory_csv(path: &Path, samples: &[PeriodRecord]) -> Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    let n = samples.first().map_or(0, PeriodRecord::n_flex);
    let fields: Vec<&Field> = FIELDS.iter().filter(|f| f.outputs.csv).collect();
    let header: Vec<String> = fields.iter().flat_map(|f| f.columns(n)).collect();
    writeln!(w, "{}", header.join(","))?;
    let mut row = String::new();
    for s in samples {
        row.clear();
        for f in &fields {
            // Scalars as Rust prints them, arrays in exponent form.
            match f.view(s) {
                View::U64(v) => write!(row, ",{v}")?,
                View::U32(v) => write!(row, ",{v}")?,
                View::F64(v) => write!(row, ",{v}")?,
                View::F64s(v) => {
                    let v = if f.kind == Kind::Flex { &v[..n] } else { v };
                    for x in v {
                        write!(row, ",{x:e}")?;
                    }
                }
            }
        }
        writeln!(w, "{}", &row[1..])?;
    }
    w.flush()?;
    Ok(())
}

/// Writes any serialisable value as pretty JSON.
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    std::fs::write(path, text + "\n").with_context(|| format!("cannot write {}", path.display()))
}

/// Percentiles of a histogram as JSON (µs).
pub fn percentiles_json(h: &flexloop_rt::LatencyHistogram) -> serde_json::Value {
    let p = h.percentiles();
    serde_json::json!({"p50": p.p50, "p90": p.p90, "p99": p.p99, "p99.9": p.p999, "p99.99": p.p9999, "max": p.max, "count": p.count})
}

/// Each histogram's percentiles keyed by its name, for a report.
pub fn latency_map(
    hs: &[flexloop_rt::LatencyHistogram],
) -> serde_json::Map<String, serde_json::Value> {
    hs.iter()
        .map(|h| (h.name().to_string(), percentiles_json(h)))
        .collect()
}

/// Writes each histogram's .hgrm into `dir`, and its counts in a
/// mergeable form, `<name>.counts.json` ([`write_counts`]).
pub fn write_hgrms(dir: &std::path::Path, hs: &[flexloop_rt::LatencyHistogram]) -> Result<()> {
    for h in hs {
        let path = dir.join(format!("{}.hgrm", h.name()));
        std::fs::write(&path, h.to_hgrm())
            .with_context(|| format!("cannot write {}", path.display()))?;
        write_counts(&dir.join(format!("{}.counts.json", h.name())), h)?;
    }
    Ok(())
}

/// A histogram's recorded buckets as JSON, `{"unit": "ns", "counts":
/// [[value, count], ...]}` (HdrHistogram's iter_recorded, 1 ns to 10 s, 3
/// significant figures): histograms of several runs merge by adding these
/// counts ([`read_counts`], `LatencyHistogram::add_counts`).
pub fn write_counts(path: &Path, h: &flexloop_rt::LatencyHistogram) -> Result<()> {
    let v = serde_json::json!({"unit": "ns", "significant_figures": 3, "counts": h.counts()});
    std::fs::write(path, serde_json::to_string(&v)? + "\n")
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Reads what [`write_counts`] wrote.
pub fn read_counts(path: &Path) -> Result<Vec<(u64, u64)>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{} is not valid JSON", path.display()))?;
    serde_json::from_value(v["counts"].clone())
        .with_context(|| format!("{} has no counts", path.display()))
}

/// Reads a JSON file that a process wrote (a loop's report); the error
/// names the file.
pub fn read_json(path: &Path) -> Result<serde_json::Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not valid JSON", path.display()))
}

/// The RT setup report as JSON.
pub fn rt_json(r: &flexloop_rt::RtReport) -> serde_json::Value {
    serde_json::json!({
        "memory_lock": r.memory.to_string(),
        "stack_prefault": r.stack.to_string(),
        "cpu": r.cpu.to_string(),
        "scheduler": r.scheduler.to_string(),
        "cpu_latency": r.cpu_latency.to_string(),
    })
}

/// Creates `dir` if needed and checks that a file can be created in it
/// (a probe file, removed again): an output path that cannot be written is
/// refused before anything runs.
pub fn ensure_writable_dir(dir: &Path) -> Result<()> {
    let probe = dir.join(format!(".flexloop-write-test-{}", std::process::id()));
    std::fs::create_dir_all(dir)
        .and_then(|()| std::fs::File::create(&probe).map(drop))
        .with_context(|| format!("cannot write to the output directory {}", dir.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}
