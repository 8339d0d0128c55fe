//! The report as a fold over a recording's messages: each message is
//! read once and dropped; what is kept is of constant size (counters,
//! peaks and finals, histograms, the newest events up to a bound, and
//! the figures' series thinned to [`SERIES_CAP`] periods).

use super::csv::TrajectoryCsv;
use super::{HISTOGRAMS, sample_of};
use crate::record_stream::{Decimated, WINDOW_S, WindowRow, Windows};
use crate::results::TrackingErrors;
use anyhow::Result;
use flexloop_node::PeriodRecord;
use flexloop_recorder::{Channel, Raw};
use flexloop_rt::LatencyHistogram;
use serde_json::Value;

/// Periods kept for the figures at most (beyond, thinned evenly): 20 s
/// at 1 kHz is drawn from every period, as before.
pub const SERIES_CAP: usize = 20_000;

/// Events kept for the summary at most (the first ones); the rest are
/// counted.
pub const EVENTS_CAP: usize = 10_000;

/// What a pass over a recording has gathered so far.
pub struct Fold {
    /// The first plant configuration, `null` until one comes.
    pub config: Value,
    /// Its period, ns, checked ([`period_ns`]); `None` before it, or if
    /// it has none (wake-ups are then recorded uncorrected).
    period_ns: Option<u64>,
    /// The `seq` of the newest state taken.
    pub last_seq: Option<u64>,
    /// The recording starts mid-run: its first state need not be 0.
    pub mid_run: bool,
    epoch: Option<Option<u64>>,
    /// The `seq` the next state should have.
    expected: u64,
    /// Periods of the newest plant run.
    pub cycles: u64,
    pub misses: u64,
    pub gaps: u64,
    pub last_accepted: Option<u64>,
    pub errors: Option<TrackingErrors>,
    pub series: Decimated<PeriodRecord>,
    pub histograms: [LatencyHistogram; 9],
    pub torques: u64,
    pub events: Vec<Value>,
    pub events_dropped: u64,
    pub safe_mode_entries: u64,
    csv: Option<TrajectoryCsv>,
    /// Where the recording's latency windows go, and them once one came
    /// (a recording made before the channel has none).
    windows_csv: Option<std::path::PathBuf>,
    pub windows: Option<Windows>,
}

impl Fold {
    /// An empty fold, writing trajectory.csv to `csv` and the
    /// recording's latency windows to `windows_csv` if given.
    pub fn new(csv: Option<TrajectoryCsv>, windows_csv: Option<std::path::PathBuf>) -> Self {
        Self {
            config: Value::Null,
            period_ns: None,
            last_seq: None,
            mid_run: false,
            epoch: None,
            expected: 0,
            cycles: 0,
            misses: 0,
            gaps: 0,
            last_accepted: None,
            errors: None,
            series: Decimated::new(SERIES_CAP),
            histograms: HISTOGRAMS.map(LatencyHistogram::new),
            torques: 0,
            events: Vec::new(),
            events_dropped: 0,
            safe_mode_entries: 0,
            csv,
            windows_csv,
            windows: None,
        }
    }

    /// Takes one message.
    pub fn take(&mut self, m: &Raw) -> Result<()> {
        if m.channel == Channel::Torque {
            self.torques += 1;
        }
        let v: Value = serde_json::from_slice(&m.data)
            .map_err(|e| anyhow::anyhow!("a message on {} is not JSON: {e}", m.channel.topic()))?;
        match m.channel {
            Channel::State => self.state(&v)?,
            Channel::Latency => self.latency(&v),
            Channel::Torque => {
                let ns = |k: &str| v[k].as_u64().unwrap_or(0);
                let h = &mut self.histograms;
                h[3].record(ns("receive_ns").saturating_sub(ns("state_publish_ns")));
                h[4].record(ns("computed_ns").saturating_sub(ns("receive_ns")));
                h[5].record(ns("publish_ns").saturating_sub(ns("receive_ns")));
                // The link's hops, where the law ran on a board (0
                // otherwise, and where not known).
                let hops = flexloop_link::Hops {
                    sent_ns: ns("link_sent_ns"),
                    board_received_ns: ns("board_received_ns"),
                    board_law_ns: ns("board_law_ns"),
                    board_sent_ns: ns("board_sent_ns"),
                    received_ns: ns("link_received_ns"),
                };
                if hops.sent_ns > 0 && hops.is_ordered() {
                    h[6].record(hops.out_ns());
                    h[7].record(hops.board_law_ns);
                    h[8].record(hops.back_ns());
                }
            }
            Channel::Events => {
                self.safe_mode_entries += u64::from(v["kind"] == "safe_mode");
                if self.events.len() < EVENTS_CAP {
                    self.events.push(v);
                } else {
                    self.events_dropped += 1;
                }
            }
            Channel::Windows => {
                let row: WindowRow = serde_json::from_value(v).map_err(|e| {
                    anyhow::anyhow!("a message on {} is not a window: {e}", m.channel.topic())
                })?;
                if self.windows.is_none() {
                    self.windows = Some(Windows::new(WINDOW_S, self.windows_csv.take())?);
                }
                if let Some(w) = &mut self.windows {
                    w.row(row);
                }
            }
            Channel::Config if self.config.is_null() && v["source"] == "plant" => {
                self.period_ns = period_ns(&v["config"])?;
                self.config = v["config"].clone();
            }
            _ => {}
        }
        Ok(())
    }

    fn state(&mut self, m: &Value) -> Result<()> {
        let seq = m["seq"].as_u64().unwrap_or(0);
        // A restarted plant starts a new record.
        let epoch = Some(m["epoch"].as_u64());
        if self.epoch != epoch {
            // A recording that begins mid-run begins at its first state.
            self.expected = if self.epoch.is_none() && self.mid_run {
                seq
            } else {
                0
            };
            self.epoch = epoch;
            self.cycles = 0;
            self.errors = None;
            self.series.clear();
            if let Some(csv) = &mut self.csv {
                csv.restart()?;
            }
        }
        // Checked: a damaged `seq` near 2^64 is a gap, not an overflow.
        if self.expected.checked_add(self.cycles) != Some(seq) {
            self.gaps = self.gaps.saturating_add(1);
        }
        self.last_seq = Some(seq);
        self.misses += u64::from(m["missed"] == true);
        if m["missed"] != true {
            self.last_accepted = Some(seq);
        }
        let s = sample_of(m);
        if let Some(csv) = &mut self.csv {
            csv.row(&s)?;
        }
        let e = TrackingErrors::of(std::slice::from_ref(&s));
        self.errors = Some(match self.errors {
            None => e,
            Some(mut all) => {
                let pairs = [
                    (&mut all.joint_pos_deg, e.joint_pos_deg),
                    (&mut all.joint_vel_deg_s, e.joint_vel_deg_s),
                    (&mut all.tip_pos_m, e.tip_pos_m),
                    (&mut all.tip_vel_m_s, e.tip_vel_m_s),
                ];
                for (a, b) in pairs {
                    for i in 0..3 {
                        a.peak[i] = a.peak[i].max(b.peak[i]);
                    }
                    a.r#final = b.r#final;
                }
                all
            }
        });
        self.series.push(s);
        self.cycles += 1;
        Ok(())
    }

    fn latency(&mut self, m: &Value) {
        let lockstep = self.config["lockstep"] == true;
        let h = &mut self.histograms;
        let seq = m["seq"].as_u64().unwrap_or(0);
        if let Some(w) = m["plant_wakeup_ns"].as_u64()
            && let Some(period_ns) = self.period_ns
            && seq > 0
            && !lockstep
        {
            // At most MAX_NS / 10 µs values for one message, as the
            // plant's own histogram: the period was checked.
            h[0].record_corrected(w, period_ns);
        }
        if let Some(r) = m["round_trip_ns"].as_u64() {
            h[1].record(r);
        }
        if let Some(i) = m["plant_integration_ns"].as_u64() {
            h[2].record(i);
        }
    }

    /// The trajectory file, to finish or abandon.
    pub fn take_csv(&mut self) -> Option<TrajectoryCsv> {
        self.csv.take()
    }
}

/// The period of a plant configuration, ns: `None` if it has none (a
/// recording made before it was announced).
///
/// # Errors
/// A `period_s` that no run can have (a damaged or crafted file): not a
/// number, or outside the periods of [`crate::scenario::RATE_HZ`]. Such a
/// period would make the coordinated-omission correction record a
/// wake-up's lateness over and over, once per period in it.
fn period_ns(config: &Value) -> Result<Option<u64>> {
    let v = &config["period_s"];
    if v.is_null() {
        return Ok(None);
    }
    let rates = &crate::scenario::RATE_HZ;
    let (shortest, longest) = (1.0 / rates.end(), 1.0 / rates.start());
    match v.as_f64() {
        Some(p) if (shortest..=longest).contains(&p) => Ok(Some((p * 1e9).round() as u64)),
        _ => Err(anyhow::anyhow!(
            "the plant's configuration is damaged: `period_s` = {} is not a period a run can have ({} µs to {} s)",
            flexloop_recorder::printable(&v.to_string()),
            shortest * 1e6,
            longest
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_period_no_run_can_have_is_refused() {
        let p = |v: Value| period_ns(&serde_json::json!({ "period_s": v }));
        assert_eq!(p(0.001.into()).unwrap(), Some(1_000_000));
        assert_eq!(p(1e-5.into()).unwrap(), Some(10_000));
        assert_eq!(p(Value::Null).unwrap(), None);
        for bad in [
            Value::from(1e-9),
            Value::from(0.0),
            Value::from(-0.001),
            Value::from(2.0),
            Value::from(1e300),
            Value::from("0.001"),
        ] {
            let e = p(bad.clone()).unwrap_err().to_string();
            assert!(e.contains("period_s"), "{bad}: {e}");
        }
    }
}
