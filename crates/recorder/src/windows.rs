//! A long run's deadline misses and latency, window by window (a minute
//! by default): what a soak asks of it. One accumulator for every place
//! that makes the windows from the period records: the plant process's
//! latency_windows.csv, the recording's `/flexloop/latency_windows`
//! channel (written by the recorder) and `flexloop report`'s, so the
//! three agree row for row.
//!
//! ```
//! use flexloop_msgs::PeriodRecord;
//! use flexloop_recorder::windows::LatencyWindows;
//!
//! let mut w = LatencyWindows::new(1.0);
//! let mut closed = Vec::new();
//! for k in 0..2500u64 {
//!     let r = PeriodRecord {
//!         t: k as f64 * 1e-3,
//!         wakeup_ns: 5_000,
//!         round_trip_ns: 40_000,
//!         missed: u32::from(k % 100 == 0),
//!         ..PeriodRecord::default()
//!     };
//!     closed.extend(w.add(&r));
//! }
//! closed.extend(w.finish());
//! assert_eq!(closed.len(), 3);
//! assert_eq!((closed[0].periods, closed[0].misses), (1000, 10));
//! assert_eq!(closed[2].periods, 500, "the last window is cut short");
//! ```

use flexloop_msgs::PeriodRecord;
use flexloop_rt::LatencyHistogram;
use serde::{Deserialize, Serialize};

/// The window's length unless a run says otherwise, s.
pub const WINDOW_S: f64 = 60.0;

/// One window's figures.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct WindowRow {
    /// Its number, from 0: the run's time over the window's length.
    pub window: u64,
    /// Its first period's time, s.
    pub t_start: f64,
    /// Periods in it.
    pub periods: u64,
    /// Periods whose torque missed the deadline.
    pub misses: u64,
    /// Periods answered in time (the round trip's count; its figures are
    /// 0 when none was).
    pub answered: u64,
    /// The plant's wake-up lateness, µs: 99th percentile.
    pub wakeup_p99_us: f64,
    /// Largest wake-up lateness, µs.
    pub wakeup_max_us: f64,
    /// Round trip of the answered periods, µs: median.
    pub round_trip_p50_us: f64,
    /// 99th percentile.
    pub round_trip_p99_us: f64,
    /// Largest.
    pub round_trip_max_us: f64,
}

/// The windows of a run, fed period by period. Allocates only in
/// [`Self::new`]: [`Self::add`] and [`Self::finish`] record into fixed
/// histograms.
#[derive(Debug)]
pub struct LatencyWindows {
    length_s: f64,
    /// The current window: number, first time, periods, misses.
    current: Option<(u64, f64, u64, u64)>,
    wakeup: LatencyHistogram,
    round_trip: LatencyHistogram,
}

impl LatencyWindows {
    /// Windows of `length_s` seconds of the run's time (finite and
    /// positive; anything else is taken as [`WINDOW_S`]).
    pub fn new(length_s: f64) -> Self {
        let length_s = if length_s.is_finite() && length_s > 0.0 {
            length_s
        } else {
            WINDOW_S
        };
        Self {
            length_s,
            current: None,
            wakeup: LatencyHistogram::new("window_wakeup"),
            round_trip: LatencyHistogram::new("window_round_trip"),
        }
    }

    /// A window's length, s.
    pub fn length_s(&self) -> f64 {
        self.length_s
    }

    /// Counts period record `r`; the window it ended, if `r` is the first
    /// of another (a later one, or an earlier one: a new plant's run
    /// starts at 0 again).
    pub fn add(&mut self, r: &PeriodRecord) -> Option<WindowRow> {
        // Saturates: a NaN or negative time counts as window 0.
        let n = (r.t / self.length_s) as u64;
        let closed = match self.current {
            Some((w, ..)) if w != n => self.finish(),
            _ => None,
        };
        let cur = self.current.get_or_insert((n, r.t, 0, 0));
        cur.2 += 1;
        if r.missed != 0 {
            cur.3 += 1;
        }
        self.wakeup.record(r.wakeup_ns);
        // A missed period has no round trip (u64::MAX in the record).
        if r.missed == 0 && r.round_trip_ns != u64::MAX {
            self.round_trip.record(r.round_trip_ns);
        }
        closed
    }

    /// Ends the current window (at the run's end: it may be short) and
    /// gives its row; `None` if no period came since the last.
    pub fn finish(&mut self) -> Option<WindowRow> {
        let (window, t_start, periods, misses) = self.current.take()?;
        let (w, rt) = (self.wakeup.percentiles(), self.round_trip.percentiles());
        let answered = rt.count > 0;
        let row = WindowRow {
            window,
            t_start,
            periods,
            misses,
            wakeup_p99_us: w.p99,
            wakeup_max_us: w.max,
            answered: rt.count,
            round_trip_p50_us: if answered { rt.p50 } else { 0.0 },
            round_trip_p99_us: if answered { rt.p99 } else { 0.0 },
            round_trip_max_us: if answered { rt.max } else { 0.0 },
        };
        self.wakeup.reset();
        self.round_trip.reset();
        Some(row)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(t: f64, missed: bool) -> PeriodRecord {
        PeriodRecord {
            t,
            wakeup_ns: 3_000,
            round_trip_ns: if missed { u64::MAX } else { 50_000 },
            missed: u32::from(missed),
            ..PeriodRecord::default()
        }
    }

    #[test]
    fn a_new_plant_starting_at_zero_closes_the_window_and_bad_times_do_not_panic() {
        let mut w = LatencyWindows::new(1.0);
        assert!(w.add(&rec(0.5, false)).is_none());
        assert!(w.add(&rec(1.5, true)).is_some());
        // Back to 0: the window of 1 s closes with its one missed period.
        let back = w.add(&rec(0.0, false)).unwrap();
        assert_eq!((back.window, back.periods, back.misses), (1, 1, 1));
        assert_eq!((back.answered, back.round_trip_p99_us), (0, 0.0));
        assert!(w.add(&rec(f64::NAN, false)).is_none(), "NaN is window 0");
        assert!(w.add(&rec(-3.0, false)).is_none());
        let last = w.finish().unwrap();
        assert_eq!((last.window, last.periods), (0, 3));
        assert!(w.finish().is_none());
        assert_eq!(LatencyWindows::new(f64::NAN).length_s(), WINDOW_S);
    }
}
