//! Thinning for display, decided by log time alone.
//!
//! Log time is cut into slots of one display period (`1 / max_rate_hz`),
//! counted from time zero; the first message of each slot passes and the
//! rest of that slot is dropped. The decision depends only on the log times
//! a channel has seen, never on the wall clock, so a recorded 1 kHz stream
//! and the same stream replayed give the same thinned output, and a 1 kHz
//! stream shows at the display rate however late its samples arrive.
//! Slots are fixed, so the rate does not drift below the target when the
//! stream's period does not divide the display period (a stream every 3 ms
//! still passes one message per 20 ms slot, 50 per second).

use std::sync::atomic::{AtomicU64, Ordering};

/// No slot passed yet. `log_time / period` reaches `u64::MAX` only for a
/// period of 1 ns at the last nanosecond of the `u64` range.
const NO_SLOT: u64 = u64::MAX;

/// The per-channel thinning state: the slot of the last message that
/// passed. Shared through `&self` (an atomic), so several threads may log
/// on one channel. The recorder thins its 3D scene with it too.
///
/// ```
/// let t = flexloop_live::Thinner::new(flexloop_live::period_ns(50.0).unwrap());
/// let shown = (0..1000u64).filter(|k| t.admit(k * 1_000_000)).count();
/// assert_eq!(shown, 50);
/// ```
#[derive(Debug)]
pub struct Thinner {
    /// Display period in nanoseconds, at least 1.
    period_ns: u64,
    last_slot: AtomicU64,
}

impl Thinner {
    /// A thinner that passes at most one message per `period_ns` of log
    /// time (`period_ns` at least 1).
    pub fn new(period_ns: u64) -> Self {
        Self {
            period_ns: period_ns.max(1),
            last_slot: AtomicU64::new(NO_SLOT),
        }
    }

    /// Whether the message logged at `log_time_ns` is shown. A message in a
    /// slot other than the last shown one passes; so a log time that goes
    /// backwards (a new run on the same view) starts thinning anew instead
    /// of being dropped until time catches up.
    pub fn admit(&self, log_time_ns: u64) -> bool {
        let slot = log_time_ns / self.period_ns;
        self.last_slot.swap(slot, Ordering::Relaxed) != slot
    }
}

/// The display period in nanoseconds for `max_rate_hz`, or `None` for a
/// rate that is not finite and positive or is above 1 GHz (a period under
/// one nanosecond).
pub fn period_ns(max_rate_hz: f64) -> Option<u64> {
    if !(max_rate_hz > 0.0) || !max_rate_hz.is_finite() || max_rate_hz > 1e9 {
        return None;
    }
    // Rounded, so 50 Hz is exactly 20 ms and 3 Hz is 333,333,333 ns.
    Some((1e9 / max_rate_hz).round() as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// How many of `count` messages `spacing_ns` apart from `start_ns` pass.
    fn passed(thinner: &Thinner, start_ns: u64, spacing_ns: u64, count: u64) -> Vec<u64> {
        (0..count)
            .map(|i| start_ns + i * spacing_ns)
            .filter(|&t| thinner.admit(t))
            .collect()
    }

    #[test]
    fn a_1_khz_stream_passes_one_message_per_20_ms_slot() {
        let thinner = Thinner::new(period_ns(50.0).unwrap());
        let shown = passed(&thinner, 0, 1_000_000, 1000);
        let expected: Vec<u64> = (0..50).map(|k| k * 20_000_000).collect();
        assert_eq!(shown, expected);
    }

    #[test]
    fn slots_do_not_drift_when_the_stream_period_does_not_divide_them() {
        // 3 ms spacing, 20 ms slots: one message per slot, 50 in one second,
        // where "20 ms after the last shown one" would give 48 (every 21 ms).
        let thinner = Thinner::new(period_ns(50.0).unwrap());
        let shown = passed(&thinner, 0, 3_000_000, 334);
        assert_eq!(shown.len(), 50);
        for pair in shown.windows(2) {
            assert_eq!(pair[1] / 20_000_000, pair[0] / 20_000_000 + 1);
        }
    }

    #[test]
    fn a_stream_slower_than_the_display_rate_passes_whole() {
        let thinner = Thinner::new(period_ns(50.0).unwrap());
        assert_eq!(passed(&thinner, 5, 25_000_000, 40).len(), 40);
    }

    #[test]
    fn a_repeated_log_time_passes_once() {
        let thinner = Thinner::new(period_ns(100.0).unwrap());
        assert!(thinner.admit(42));
        assert!(!thinner.admit(42));
    }

    #[test]
    fn time_going_backwards_starts_anew() {
        let thinner = Thinner::new(period_ns(50.0).unwrap());
        assert!(thinner.admit(10_000_000_000));
        assert!(thinner.admit(0));
        assert!(!thinner.admit(1_000_000));
    }

    #[test]
    fn rates_that_are_not_finite_and_positive_are_rejected() {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 2e9] {
            assert_eq!(period_ns(bad), None, "{bad}");
        }
        assert_eq!(period_ns(50.0), Some(20_000_000));
        assert_eq!(period_ns(1e9), Some(1));
    }
}
