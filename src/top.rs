//! `flexloop top`: a run's counters and latency percentiles while it goes,
//! read from its recording as the recorder writes it
//! ([`flexloop_recorder::Follow`]); never from the loops' own services,
//! which a late subscriber would make allocate.
//!
//! ```
//! let mut top = flexloop::top::Top::default();
//! top.take(&flexloop_recorder::Raw {
//!     channel: flexloop_recorder::Channel::Latency,
//!     sequence: 0,
//!     log_time: 0,
//!     data: br#"{"seq":0,"round_trip_ns":41000,"plant_wakeup_ns":3000}"#.to_vec(),
//! });
//! assert!(top.table().contains("round_trip"));
//! ```

use flexloop_recorder::{Channel, Raw};
use flexloop_rt::LatencyHistogram;
use serde::Deserialize;
use std::collections::VecDeque;
use std::fmt::Write as _;

/// The figures shown, in the order shown.
const SHOWN: [&str; 4] = [
    "plant_wakeup",
    "round_trip",
    "plant_integration",
    "controller_total",
];

/// Events listed (the newest).
const EVENTS: usize = 5;

#[derive(Deserialize)]
struct State {
    t: f64,
    stage: u32,
    plant_mode: u32,
    missed: bool,
}

#[derive(Deserialize)]
struct Latency {
    plant_wakeup_ns: Option<u64>,
    round_trip_ns: Option<u64>,
    plant_integration_ns: Option<u64>,
}

#[derive(Deserialize)]
struct Torque {
    receive_ns: u64,
    publish_ns: u64,
}

#[derive(Deserialize)]
struct Event {
    source: String,
    kind: String,
    t: f64,
}

#[derive(Deserialize, Default, Clone)]
#[serde(default)]
struct Status {
    records_lost: u64,
    torque_gaps: u64,
    torques_lost: u64,
    events_lost: u64,
    messages_not_written: u64,
}

/// What `flexloop top` shows: counts and percentiles over the whole run
/// and over the last interval.
pub struct Top {
    whole: [LatencyHistogram; 4],
    window: [LatencyHistogram; 4],
    /// Periods recorded (state messages), and the last one's state.
    pub periods: u64,
    /// Deadline misses: periods the plant ran without a fresh torque.
    pub misses: u64,
    window_misses: u64,
    last: Option<(f64, u32, u32)>,
    case: Option<String>,
    events: VecDeque<String>,
    status: Status,
}

impl Default for Top {
    fn default() -> Self {
        Self {
            whole: SHOWN.map(LatencyHistogram::new),
            window: SHOWN.map(LatencyHistogram::new),
            periods: 0,
            misses: 0,
            window_misses: 0,
            last: None,
            case: None,
            events: VecDeque::new(),
            status: Status::default(),
        }
    }
}

impl Top {
    /// Counts one message of the recording.
    pub fn take(&mut self, m: &Raw) {
        match m.channel {
            Channel::State => {
                if let Ok(s) = serde_json::from_slice::<State>(&m.data) {
                    self.periods += 1;
                    if s.missed {
                        self.misses += 1;
                        self.window_misses += 1;
                    }
                    self.last = Some((s.t, s.stage, s.plant_mode));
                }
            }
            Channel::Latency => {
                if let Ok(l) = serde_json::from_slice::<Latency>(&m.data) {
                    self.record(0, l.plant_wakeup_ns);
                    self.record(1, l.round_trip_ns);
                    self.record(2, l.plant_integration_ns);
                }
            }
            Channel::Torque => {
                if let Ok(t) = serde_json::from_slice::<Torque>(&m.data) {
                    self.record(3, Some(t.publish_ns.saturating_sub(t.receive_ns)));
                }
            }
            Channel::Events => {
                if let Ok(e) = serde_json::from_slice::<Event>(&m.data) {
                    if self.events.len() == EVENTS {
                        self.events.pop_front();
                    }
                    self.events
                        .push_back(format!("t = {:8.3} s  {} {}", e.t, e.source, e.kind));
                }
            }
            Channel::Config => {
                let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap_or_default();
                if v["source"] == "plant" {
                    self.case = v["config"]["case"].as_str().map(str::to_owned);
                }
            }
            Channel::Recorder => {
                if let Ok(s) = serde_json::from_slice::<Status>(&m.data) {
                    self.status = s;
                }
            }
            Channel::SceneArm | Channel::SceneDesired | Channel::SceneTipPath => {}
        }
    }

    fn record(&mut self, i: usize, ns: Option<u64>) {
        if let Some(ns) = ns {
            self.whole[i].record(ns);
            self.window[i].record(ns);
        }
    }

    /// Starts a new interval for the "last" columns.
    pub fn next_interval(&mut self) {
        self.window = SHOWN.map(LatencyHistogram::new);
        self.window_misses = 0;
    }

    /// One line: periods, time, stage, misses (for a pipe or a log).
    pub fn line(&self) -> String {
        let (t, stage, mode) = self.last.unwrap_or((0.0, 1, 0));
        format!(
            "{} periods, t = {:.3} s, stage {}, plant mode {}, {} deadline misses ({} in the last interval), round trip p99 {}",
            self.periods,
            t,
            roman(stage),
            mode,
            self.misses,
            self.window_misses,
            us(percentiles(&self.window[1]).map(|p| p.p99)),
        )
    }

    /// The whole view: the line, the percentiles (µs) of the last interval
    /// and of the run, losses, the newest events.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let case = self.case.as_deref().unwrap_or("?");
        let _ = writeln!(s, "flexloop top: {case}\n{}\n", self.line());
        let _ = writeln!(
            s,
            "{:<18} {:>9} {:>9} {:>9} | {:>9} {:>9} {:>9} {:>9} {:>9}",
            "µs", "last p50", "p99", "max", "run p50", "p99", "p99.9", "max", "count"
        );
        for i in 0..SHOWN.len() {
            let (w, r) = (percentiles(&self.window[i]), percentiles(&self.whole[i]));
            let _ = writeln!(
                s,
                "{:<18} {:>9} {:>9} {:>9} | {:>9} {:>9} {:>9} {:>9} {:>9}",
                SHOWN[i],
                us(w.map(|p| p.p50)),
                us(w.map(|p| p.p99)),
                us(w.map(|p| p.max)),
                us(r.map(|p| p.p50)),
                us(r.map(|p| p.p99)),
                us(r.map(|p| p.p999)),
                us(r.map(|p| p.max)),
                self.whole[i].count()
            );
        }
        let st = &self.status;
        let _ = writeln!(
            s,
            "\nrecorder: {} records lost, {} torques lost, {} events lost, {} messages not written, {} torque gaps",
            st.records_lost,
            st.torques_lost,
            st.events_lost,
            st.messages_not_written,
            st.torque_gaps
        );
        if !self.events.is_empty() {
            let _ = writeln!(s, "\nnewest events:");
            for e in &self.events {
                let _ = writeln!(s, "  {e}");
            }
        }
        s
    }
}

fn roman(stage: u32) -> &'static str {
    if stage == 2 { "II" } else { "I" }
}

/// The percentiles of `h`, if it holds any sample.
fn percentiles(h: &LatencyHistogram) -> Option<flexloop_rt::Percentiles> {
    (h.count() > 0).then(|| h.percentiles())
}

/// A percentile in µs, or `-` for an empty histogram.
fn us(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{v:.1}"))
}
