//! What a run reports: the paper's Table 2 error measures, summary.json and
//! trajectory.csv.

use anyhow::{Context, Result};
use flexloop_msgs::record::View;
use flexloop_msgs::{FIELDS, Field, Kind};
use flexloop_node::PeriodRecord;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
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

/// The Table 2 measures of a run, made as its records come: constant
/// memory, whatever the run's length ([`TrackingErrors::of`] is a fold of
/// it).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Tracking {
    /// Peak |e| of joint position, joint velocity, tip position and tip
    /// velocity, per axis (in the units of [`TrackingErrors`]).
    peak: [[f64; 3]; 4],
    /// |e| of the last record.
    last: [[f64; 3]; 4],
}

impl Tracking {
    /// The four errors of one record, in [`TrackingErrors`]' units.
    fn errors_of(s: &PeriodRecord) -> [[f64; 3]; 4] {
        let deg = 180.0 / std::f64::consts::PI;
        let diff = |a: [f64; 3], b: [f64; 3], k: f64| {
            [(a[0] - b[0]) * k, (a[1] - b[1]) * k, (a[2] - b[2]) * k]
        };
        [
            diff(s.q, s.q_des, deg),
            diff(s.qd, s.qd_des, deg),
            diff(s.tip, s.tip_des, 1.0),
            diff(s.tip_vel, s.tip_vel_des, 1.0),
        ]
    }

    /// Takes the next record.
    pub fn add(&mut self, s: &PeriodRecord) {
        let e = Self::errors_of(s);
        for (m, e) in e.iter().enumerate() {
            for i in 0..3 {
                self.peak[m][i] = self.peak[m][i].max(e[i].abs());
            }
            self.last[m] = e.map(f64::abs);
        }
    }

    /// The measures of the records taken so far (all 0 before the first).
    pub fn errors(&self) -> TrackingErrors {
        let pf = |m: usize| PeakFinal {
            peak: self.peak[m],
            r#final: self.last[m],
        };
        TrackingErrors {
            joint_pos_deg: pf(0),
            joint_vel_deg_s: pf(1),
            tip_pos_m: pf(2),
            tip_vel_m_s: pf(3),
        }
    }
}

impl TrackingErrors {
    /// Computes the measures over a run.
    pub fn of(samples: &[PeriodRecord]) -> Self {
        let mut t = Tracking::default();
        samples.iter().for_each(|s| t.add(s));
        t.errors()
    }

    /// The worse of two, measure by measure (the worst cycle of a
    /// repeated run).
    pub fn worst(&self, other: &Self) -> Self {
        let w = |a: &PeakFinal, b: &PeakFinal| PeakFinal {
            peak: std::array::from_fn(|i| a.peak[i].max(b.peak[i])),
            r#final: std::array::from_fn(|i| a.r#final[i].max(b.r#final[i])),
        };
        Self {
            joint_pos_deg: w(&self.joint_pos_deg, &other.joint_pos_deg),
            joint_vel_deg_s: w(&self.joint_vel_deg_s, &other.joint_vel_deg_s),
            tip_pos_m: w(&self.tip_pos_m, &other.tip_pos_m),
            tip_vel_m_s: w(&self.tip_vel_m_s, &other.tip_vel_m_s),
        }
    }
}

/// trajectory.csv's format: a header, then one row per control period, a
/// column (or three, or one per flexible coordinate) per field of the
/// record's list that goes to the CSV ([`flexloop_msgs::FIELDS`]). The
/// header is written before the first row (its flexible columns are the
/// run's mesh). Every writer of trajectory.csv formats through this.
pub struct CsvRows {
    fields: Vec<&'static Field>,
    /// Flexible coordinates per row, once the header is written.
    n: Option<usize>,
    row: String,
}

impl Default for CsvRows {
    fn default() -> Self {
        Self {
            fields: FIELDS.iter().filter(|f| f.outputs.csv).collect(),
            n: None,
            row: String::new(),
        }
    }
}

impl CsvRows {
    /// Whether the header is written.
    pub fn started(&self) -> bool {
        self.n.is_some()
    }

    /// Forgets the header (the file starts over).
    pub fn reset(&mut self) {
        self.n = None;
    }

    /// Writes the header for `n` flexible coordinates.
    pub fn header(&mut self, w: &mut dyn std::io::Write, n: usize) -> std::io::Result<()> {
        let header: Vec<String> = self.fields.iter().flat_map(|f| f.columns(n)).collect();
        writeln!(w, "{}", header.join(","))?;
        self.n = Some(n);
        Ok(())
    }

    /// Writes the record's row (the header first if it is the first).
    pub fn write(&mut self, w: &mut dyn std::io::Write, s: &PeriodRecord) -> std::io::Result<()> {
        let n = match self.n {
            Some(n) => n,
            None => {
                self.header(w, s.n_flex())?;
                s.n_flex()
            }
        };
        let row = &mut self.row;
        row.clear();
        for f in &self.fields {
            // Scalars as Rust prints them, arrays in exponent form. (A
            // String's fmt::Write cannot fail.)
            let _ = match f.view(s) {
                View::U64(v) => write!(row, ",{v}"),
                View::U32(v) => write!(row, ",{v}"),
                View::F64(v) => write!(row, ",{v}"),
                View::F64s(v) => {
                    let v = if f.kind == Kind::Flex { &v[..n] } else { v };
                    v.iter().try_for_each(|x| write!(row, ",{x:e}"))
                }
            };
        }
        writeln!(w, "{}", &row[1..])
    }
}

/// trajectory.csv, written a row at a time as records come
/// ([`CsvRows`]), as `trajectory.csv.partial` until [`Self::finish`]
/// renames it ([`flexloop_files::Partial`]); the header alone then if no
/// row came.
pub struct TrajectoryCsv {
    w: std::io::BufWriter<flexloop_files::Partial>,
    path: std::path::PathBuf,
    rows: CsvRows,
}

impl TrajectoryCsv {
    /// Starts `path` as `path.partial` (created exclusively, never
    /// through a symlink; what is at `path` stays until the rename).
    pub fn create(path: &Path) -> Result<Self> {
        let file = create_partial(path)?;
        Ok(Self {
            w: std::io::BufWriter::new(file),
            path: path.to_path_buf(),
            rows: CsvRows::default(),
        })
    }

    /// Writes the record's row.
    pub fn push(&mut self, s: &PeriodRecord) -> Result<()> {
        self.rows
            .write(&mut self.w, s)
            .with_context(|| format!("cannot write {}", self.path.display()))
    }

    /// Flushes the file (a header alone if no row came) and gives it its
    /// name.
    pub fn finish(mut self) -> Result<()> {
        if !self.rows.started() {
            self.rows.header(&mut self.w, 0)?;
        }
        finish_partial(self.w, &self.path)
    }
}

/// Writes trajectory.csv of records held in memory ([`TrajectoryCsv`]).
pub fn write_trajectory_csv(path: &Path, samples: &[PeriodRecord]) -> Result<()> {
    let mut csv = TrajectoryCsv::create(path)?;
    for s in samples {
        csv.push(s)?;
    }
    csv.finish()
}

/// [`flexloop_files::Partial::create`] with the path in its error.
pub fn create_partial(path: &Path) -> Result<flexloop_files::Partial> {
    flexloop_files::Partial::create(path).with_context(|| {
        format!(
            "cannot create {}",
            flexloop_files::partial_path(path).display()
        )
    })
}

/// Flushes a file written as a run went and renames it to `path`, its
/// name once whole.
pub fn finish_partial(w: std::io::BufWriter<flexloop_files::Partial>, path: &Path) -> Result<()> {
    let part = w
        .into_inner()
        .map_err(|e| anyhow::anyhow!("cannot write {}: {}", path.display(), e.error()))?;
    part.finish()
        .with_context(|| format!("cannot name {} when whole", path.display()))
}

/// [`flexloop_files::create_replacing`] with the path in its error (a
/// log: it keeps its name while written).
pub fn create_replacing(path: &Path) -> Result<std::fs::File> {
    flexloop_files::create_replacing(path)
        .with_context(|| format!("cannot create {}", path.display()))
}

/// Writes any serialisable value as pretty JSON.
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    flexloop_files::write(path, (text + "\n").as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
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
        flexloop_files::write(&path, h.to_hgrm().as_bytes())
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
    flexloop_files::write(path, (serde_json::to_string(&v)? + "\n").as_bytes())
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
    // An unnamed temporary file: no guessable name to plant a link at.
    std::fs::create_dir_all(dir)
        .and_then(|()| flexloop_files::probe_dir(dir))
        .with_context(|| format!("cannot write to the output directory {}", dir.display()))
}

/// Where a loop's CPU time is measured from: the process's start, the
/// loop's start and its thread's CPU time then ([`cpu_json`]).
#[derive(Debug, Clone)]
pub struct CpuMark {
    process: std::time::Instant,
    loop_start: std::time::Instant,
    loop_cpu: flexloop_rt::CpuTime,
    /// Each CPU's stolen time when the loop started, s.
    steal: Vec<f64>,
}

impl CpuMark {
    /// The process started at `process`; its loop starts now, on this
    /// thread.
    pub fn loop_starts(process: std::time::Instant) -> Self {
        Self {
            process,
            loop_start: std::time::Instant::now(),
            loop_cpu: flexloop_rt::thread_cpu_time(),
            steal: flexloop_rt::steal_s(),
        }
    }
}

/// CPU seconds a second (the share of one core taken), from getrusage,
/// when the loop (on this thread) has ended: the loop's thread over the
/// loop (`loop_cores`), and the whole process, all threads, since it began
/// (`cores`, with its user and system seconds); and the time stolen from
/// each CPU by the hypervisor over the loop (`steal_ms`, by CPU number).
pub fn cpu_json(mark: &CpuMark) -> serde_json::Value {
    let per_s = |cpu: f64, wall: f64| if wall > 0.0 { cpu / wall } else { 0.0 };
    let c = flexloop_rt::cpu_time();
    let wall = mark.process.elapsed().as_secs_f64();
    let l = flexloop_rt::thread_cpu_time().total_s() - mark.loop_cpu.total_s();
    // What the hypervisor took from each CPU during the loop, ms.
    let steal_ms = flexloop_rt::steal_since_ms(&mark.steal);
    serde_json::json!({
        "steal_ms": steal_ms,
        "loop_cores": per_s(l, mark.loop_start.elapsed().as_secs_f64()),
        "cores": per_s(c.total_s(), wall),
        "user_s": c.user_s,
        "system_s": c.system_s,
        "wall_s": wall,
    })
}

/// What a loop's waits learned and came to: the strategy, a timed wait's
/// margins (and a tight plan's, where the deadline is near: 10 kHz) and
/// where samples land, and how each sample was taken.
pub fn wait_json(
    strategy: flexloop_ipc::WakeStrategy,
    a: &flexloop_ipc::Anticipation,
) -> serde_json::Value {
    let c = a.counts();
    serde_json::json!({
        "strategy": strategy.to_string(),
        "margin_us": a.margin_ns() as f64 / 1e3,
        "tight_margin_us": a.tight_margin_ns() as f64 / 1e3,
        "offset_us": a.offset_ns() as f64 / 1e3,
        "on_time": c.on_time,
        "ready": c.ready,
        "early": c.early,
        "late": c.late,
        "unplanned": c.unplanned,
        "spun_ms": c.spun_ns as f64 / 1e6,
    })
}

/// What a release timer's lead learned ([`flexloop_rt::Lead`]): how early
/// it wakes, how many releases it started on time (waking early) and
/// late, and how long it spun to them.
pub fn lead_json(lead: &flexloop_rt::Lead) -> serde_json::Value {
    serde_json::json!({
        "lead_us": lead.lead_ns() as f64 / 1e3,
        "early": lead.early,
        "late": lead.late_wakeups,
        "spun_ms": lead.spun_ns as f64 / 1e6,
    })
}

/// This process's memory from /proc/self/status, kB: resident now
/// (VmRSS), its peak (VmHWM) and locked (VmLck); `null` where the kernel
/// does not say. What a report writes when its loop ends, so that runs of
/// different lengths can be compared (their memory must not differ).
pub fn memory_json() -> serde_json::Value {
    let m = flexloop_rt::process_memory();
    serde_json::json!({
        "rss_kb": m.rss_kb,
        "peak_rss_kb": m.peak_rss_kb,
        "locked_kb": m.locked_kb,
    })
}
