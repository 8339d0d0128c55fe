//! `flexloop top`: a run's counters and latency percentiles while it goes,
//! over its last minute and over the whole run, read from its recording
//! as the recorder writes it
//! ([`flexloop_recorder::Follow`]); never from the loops' own services,
//! which a late subscriber would make allocate. Text from the file (the
//! case, events' sources and kinds) is shown
//! [`flexloop_recorder::printable`]: no escape sequence in a damaged or
//! crafted file reaches the terminal.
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

use flexloop_recorder::{Channel, Raw, printable};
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

/// The "last minute" is this many slices of [`SLICE_S`] of the run's time.
const SLICES: usize = 6;
/// One slice, s of the run's (the plant's) time.
const SLICE_S: f64 = 10.0;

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

/// One slice of the last minute: its number (run time / [`SLICE_S`]), its
/// histograms and misses.
struct Slice {
    number: u64,
    histograms: [LatencyHistogram; 4],
    misses: u64,
}

/// What `flexloop top` shows: counts and percentiles over the whole run
/// and over its last minute. Time is the run's own (the plant's `t`), so
/// a finished recording shows the minute it ended with, and a run that
/// stalls does not empty its last minute.
pub struct Top {
    whole: [LatencyHistogram; 4],
    /// The last minute, a ring of slices indexed by slice number.
    slices: [Slice; SLICES],
    /// The newest slice number seen (from the newest state).
    newest: u64,
    /// Periods recorded (state messages), and the last one's state.
    pub periods: u64,
    /// Deadline misses: periods the plant ran without a fresh torque.
    pub misses: u64,
    last: Option<(f64, u32, u32)>,
    case: Option<String>,
    events: VecDeque<String>,
    status: Status,
}

impl Default for Top {
    fn default() -> Self {
        Self {
            whole: SHOWN.map(LatencyHistogram::new),
            slices: core::array::from_fn(|i| Slice {
                number: i as u64,
                histograms: SHOWN.map(LatencyHistogram::new),
                misses: 0,
            }),
            newest: 0,
            periods: 0,
            misses: 0,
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
                    self.advance(s.t);
                    if s.missed {
                        self.misses += 1;
                        self.slice().misses += 1;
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
                    self.events.push_back(format!(
                        "t = {:8.3} s  {} {}",
                        e.t,
                        printable(&e.source),
                        printable(&e.kind)
                    ));
                }
            }
            Channel::Config => {
                let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap_or_default();
                if v["source"] == "plant" {
                    self.case = v["config"]["case"].as_str().map(printable);
                }
            }
            Channel::Recorder => {
                if let Ok(s) = serde_json::from_slice::<Status>(&m.data) {
                    self.status = s;
                }
            }
            Channel::Windows
            | Channel::SceneArm
            | Channel::SceneDesired
            | Channel::SceneTipPath => {}
        }
    }

    /// Moves the last minute on to run time `t`: the slices it leaves
    /// behind are emptied for reuse. A time that goes back (a new plant,
    /// a damaged message) starts the last minute afresh there.
    fn advance(&mut self, t: f64) {
        // Saturates: NaN and negative times count as 0.
        let n = (t / SLICE_S) as u64;
        if n == self.newest {
            return;
        }
        // A jump of a minute or more (or back) empties every slice.
        let from = if n > self.newest && n - self.newest < SLICES as u64 {
            self.newest + 1
        } else {
            n.saturating_sub(SLICES as u64 - 1)
        };
        for k in from..=n {
            let s = &mut self.slices[(k % SLICES as u64) as usize];
            s.number = k;
            s.misses = 0;
            s.histograms.iter_mut().for_each(LatencyHistogram::reset);
        }
        if n < self.newest {
            // Back in time: slices numbered beyond n are not its past.
            for s in &mut self.slices {
                if s.number > n {
                    s.number = n;
                    s.misses = 0;
                    s.histograms.iter_mut().for_each(LatencyHistogram::reset);
                }
            }
        }
        self.newest = n;
    }

    fn slice(&mut self) -> &mut Slice {
        &mut self.slices[(self.newest % SLICES as u64) as usize]
    }

    fn record(&mut self, i: usize, ns: Option<u64>) {
        if let Some(ns) = ns {
            self.whole[i].record(ns);
            self.slice().histograms[i].record(ns);
        }
    }

    /// The last minute's histogram of figure `i` and its misses.
    fn last_minute(&self, i: usize) -> LatencyHistogram {
        let mut h = LatencyHistogram::new(SHOWN[i]);
        for s in &self.slices {
            h.add(&s.histograms[i]);
        }
        h
    }

    /// Deadline misses in the last minute of the run's time.
    pub fn misses_last_minute(&self) -> u64 {
        self.slices.iter().map(|s| s.misses).sum()
    }

    /// One line: periods, time, stage, misses (for a pipe or a log).
    pub fn line(&self) -> String {
        let (t, stage, mode) = self.last.unwrap_or((0.0, 1, 0));
        format!(
            "{} periods, t = {:.3} s, stage {}, plant mode {}, {} deadline misses ({} in the last minute), round trip p99 {} (last minute)",
            self.periods,
            t,
            roman(stage),
            mode,
            self.misses,
            self.misses_last_minute(),
            us(percentiles(&self.last_minute(1)).map(|p| p.p99)),
        )
    }

    /// The whole view: the line, the percentiles (µs) of the last minute
    /// and of the run, losses, the newest events.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let case = self.case.as_deref().unwrap_or("?");
        let _ = writeln!(s, "flexloop top: {case}\n{}\n", self.line());
        let _ = writeln!(
            s,
            "{:<18} {:>9} {:>9} {:>9} | {:>9} {:>9} {:>9} {:>9} {:>9}",
            "µs", "1 min p50", "p99", "max", "run p50", "p99", "p99.9", "max", "count"
        );
        for i in 0..SHOWN.len() {
            let minute = self.last_minute(i);
            let (w, r) = (percentiles(&minute), percentiles(&self.whole[i]));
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

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(channel: Channel, data: String) -> Raw {
        Raw {
            channel,
            sequence: 0,
            log_time: 0,
            data: data.into_bytes(),
        }
    }

    /// One period at run time `t`: its state (missed or not) and its
    /// round trip.
    fn period(top: &mut Top, t: f64, missed: bool, round_trip_ns: u64) {
        let state = format!(r#"{{"t":{t},"stage":1,"plant_mode":0,"missed":{missed}}}"#);
        top.take(&raw(Channel::State, state));
        let latency = format!(r#"{{"round_trip_ns":{round_trip_ns}}}"#);
        top.take(&raw(Channel::Latency, latency));
    }

    /// A crafted file's escape sequences (clear the screen, set the
    /// window title) are shown escaped, not sent to the terminal.
    #[test]
    fn text_from_the_file_reaches_the_view_escaped() {
        let mut top = Top::default();
        let config = r#"{"source":"plant","config":{"case":"c\u001b[2J"}}"#;
        top.take(&raw(Channel::Config, config.into()));
        let event = r#"{"source":"plant\u001b]0;x\u0007","kind":"safe_mode\r\u202e","t":1.5}"#;
        top.take(&raw(Channel::Events, event.into()));
        let table = top.table();
        assert!(
            !table
                .chars()
                .any(|c| c.is_control() && c != '\n' || c == '\u{202e}'),
            "{table:?}"
        );
        assert!(table.contains(r"c\u{1b}[2J"), "{table}");
        assert!(
            table.contains(r"plant\u{1b}]0;x\u{7} safe_mode\r\u{202e}"),
            "{table}"
        );
    }

    #[test]
    fn the_last_minute_is_the_runs_last_sixty_seconds_beside_the_whole_run() {
        let mut top = Top::default();
        // A slow first minute with every period missed, then two quick
        // minutes with none.
        for k in 0..60 {
            period(&mut top, f64::from(k), true, 900_000);
        }
        assert_eq!((top.misses, top.misses_last_minute()), (60, 60));
        for k in 60..180 {
            period(&mut top, f64::from(k), false, 40_000);
        }
        assert_eq!((top.misses, top.misses_last_minute()), (60, 0));
        let minute = top.last_minute(1).percentiles();
        assert_eq!(minute.count, 60);
        assert!((39.9..40.1).contains(&minute.max), "{minute:?}");
        let run = top.whole[1].percentiles();
        assert_eq!(run.count, 180);
        assert!(run.max > 899.0, "{run:?}");
        let table = top.table();
        assert!(table.contains("1 min p50"), "{table}");
        assert!(
            top.line()
                .contains("60 deadline misses (0 in the last minute)")
        );
        // At t = 215 s the minute is the slices of 160 to 219 s: 20
        // periods of the quick minutes (160-179 s) and this one.
        period(&mut top, 215.0, true, 40_000);
        assert_eq!(top.last_minute(1).count(), 20 + 1);
        assert_eq!(top.misses_last_minute(), 1);
        // A jump back (a new plant starts at 0) starts the minute afresh.
        period(&mut top, 0.5, false, 40_000);
        assert_eq!(top.last_minute(1).count(), 1);
        assert_eq!(top.misses_last_minute(), 0);
        // Times that are no times count as the start, and do not panic.
        period(&mut top, f64::NAN, false, 40_000);
        period(&mut top, -5.0, false, 40_000);
        assert_eq!(top.last_minute(1).count(), 3);
    }
}
