//! The board's clock on the host's: how the bridge puts the board's times
//! of a torque (ticks of a clock it does not share) on its own clock, and
//! splits the link's round trip into its hops: the state's way out, the
//! board's work (the law within it), the torque's way back.
//!
//! The clocks differ by an offset θ (host = board + θ), which neither end
//! knows. Each exchange bounds it from below: the state's first byte
//! cannot reach the board before the host began to write it, so θ ≥
//! sent − arrived. [`BoardClock`] keeps the largest bound seen. It falls
//! short of θ by the smallest first-byte latency seen (one byte's
//! hand-off: tens of µs on the emulated UART), so the way out reads short
//! and the way back long by at most that; the board's own times are
//! exact.
//!
//! On QEMU without `-icount` the board's clock is the host's monotonic
//! clock shifted, so θ is constant. A real board's crystal drifts (tens
//! of ppm); there the bound would have to be kept over a sliding window,
//! which this does not do.
//!
//! ```
//! use flexloop_link::{BoardClock, Torque};
//! let mut clock = BoardClock::new(25); // 25 ticks a µs
//! let t = Torque {
//!     k: 0, torque: [0.0; 3], stage: 1, flags: 0,
//!     // the board: first byte at 1 ms of its clock, 20 ms to take the
//!     // state in, 0.2 ms to answer, 0.15 ms of it the law
//!     arrived_ticks: 25_000, receive_ticks: 500_000, reply_ticks: 5_000, law_ticks: 3_750,
//! };
//! // the host: wrote at 5 s, had the torque 24 ms later
//! let h = clock.hops(5_000_000_000, 5_024_000_000, &t).unwrap();
//! assert_eq!(h.out_ns(), 20_000_000);
//! assert_eq!(h.board_ns(), 200_000);
//! assert_eq!(h.board_law_ns, 150_000);
//! assert_eq!(h.back_ns(), 3_800_000);
//! assert_eq!(h.out_ns() + h.board_ns() + h.back_ns(), 24_000_000);
//! ```

use crate::Torque;

/// One exchange's times on the host's clock, ns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Hops {
    /// The host began to write the state.
    pub sent_ns: u64,
    /// The board had the whole state (its closing 0).
    pub board_received_ns: u64,
    /// The law's step on the board (a duration).
    pub board_law_ns: u64,
    /// The board sent the torque.
    pub board_sent_ns: u64,
    /// The host had the whole torque.
    pub received_ns: u64,
}

impl Hops {
    /// Whether the four times follow one another, as those of one
    /// exchange must ([`BoardClock::hops`] makes only such; one read back
    /// from a file may not be).
    pub fn is_ordered(&self) -> bool {
        self.sent_ns <= self.board_received_ns
            && self.board_received_ns <= self.board_sent_ns
            && self.board_sent_ns <= self.received_ns
    }

    /// The state's way out: written to whole on the board (0 where the
    /// times are out of order).
    pub fn out_ns(&self) -> u64 {
        self.board_received_ns.saturating_sub(self.sent_ns)
    }

    /// The board's work: whole state to torque sent (the law within it).
    pub fn board_ns(&self) -> u64 {
        self.board_sent_ns.saturating_sub(self.board_received_ns)
    }

    /// The torque's way back: sent to whole on the host.
    pub fn back_ns(&self) -> u64 {
        self.received_ns.saturating_sub(self.board_sent_ns)
    }
}

/// The board's clock as the host sees it: its rate (from the board's
/// [`crate::Status::Ready`]) and the offset learned from the exchanges.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoardClock {
    ticks_per_us: u32,
    /// The largest lower bound on host − board seen, ns.
    offset_ns: Option<i128>,
}

impl BoardClock {
    /// A clock of `ticks_per_us` ticks a µs, offset not yet known. A rate
    /// of 0 is taken as 1 (no board has a slower clock; the times are
    /// then checked against the round trip).
    pub const fn new(ticks_per_us: u32) -> Self {
        Self {
            ticks_per_us: if ticks_per_us == 0 { 1 } else { ticks_per_us },
            offset_ns: None,
        }
    }

    /// `ticks` of the board's clock in ns.
    pub fn ns(&self, ticks: u64) -> u64 {
        let ns = u128::from(ticks) * 1000 / u128::from(self.ticks_per_us);
        u64::try_from(ns).unwrap_or(u64::MAX)
    }

    /// The offset learned so far (host − board, ns), if any.
    pub fn offset_ns(&self) -> Option<i128> {
        self.offset_ns
    }

    /// Takes one exchange: the host began to write the state `t` answers
    /// at `sent_ns`, and had `t` whole at `received_ns` (its own clock).
    /// Learns from it, and gives its hops; `None` if the board's times do
    /// not fit in the round trip (a board whose clock is not the rate it
    /// said, or a torque that is not this state's answer).
    pub fn hops(&mut self, sent_ns: u64, received_ns: u64, t: &Torque) -> Option<Hops> {
        if received_ns < sent_ns || t.law_ticks > t.reply_ticks {
            return None;
        }
        let arrived = i128::from(self.ns(t.arrived_ticks));
        let bound = i128::from(sent_ns) - arrived;
        let offset = self.offset_ns.map_or(bound, |o| o.max(bound));
        let board_received = arrived + offset + i128::from(self.ns(u64::from(t.receive_ticks)));
        let board_sent = board_received + i128::from(self.ns(u64::from(t.reply_ticks)));
        // The bound makes the way out at least the state's transfer; a
        // torque the board claims to have sent after the host had it
        // does not fit.
        if board_sent > i128::from(received_ns) {
            return None;
        }
        self.offset_ns = Some(offset);
        Some(Hops {
            sent_ns,
            board_received_ns: u64::try_from(board_received).ok()?,
            board_law_ns: self.ns(u64::from(t.law_ticks)),
            board_sent_ns: u64::try_from(board_sent).ok()?,
            received_ns,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hops_out_of_order_are_told_and_never_wrap() {
        let h = Hops {
            sent_ns: 10,
            board_received_ns: 5,
            board_law_ns: 1,
            board_sent_ns: 7,
            received_ns: 6,
        };
        assert!(!h.is_ordered());
        assert_eq!((h.out_ns(), h.board_ns(), h.back_ns()), (0, 2, 0));
        let ok = Hops {
            sent_ns: 1,
            received_ns: 9,
            ..h
        };
        assert!(ok.is_ordered());
        assert_eq!(ok.out_ns() + ok.board_ns() + ok.back_ns(), 8);
    }

    fn torque(arrived_us: u64, receive_us: u32, reply_us: u32, law_us: u32) -> Torque {
        Torque {
            k: 0,
            torque: [0.0; 3],
            stage: 1,
            flags: 0,
            law_ticks: law_us * 25,
            arrived_ticks: arrived_us * 25,
            receive_ticks: receive_us * 25,
            reply_ticks: reply_us * 25,
        }
    }

    /// A board 7 s behind the host, whose first bytes come 60 to 200 µs
    /// after the host writes: the offset converges on the smallest
    /// latency, and the hops always add up to the round trip.
    #[test]
    fn the_offset_is_the_tightest_bound_and_the_hops_add_up() {
        let theta: u64 = 7_000_000_000;
        let mut clock = BoardClock::new(25);
        for (i, latency_us) in [200u64, 60, 150, 90].into_iter().enumerate() {
            let sent = theta + 1_000_000_000 + i as u64 * 40_000_000;
            let arrived_us = (sent - theta) / 1000 + latency_us;
            let t = torque(arrived_us, 20_000, 300, 150);
            // The torque's last byte comes 3 ms after the board sent it.
            let received = sent + (latency_us + 20_000 + 300 + 3_000) * 1000;
            let h = clock.hops(sent, received, &t).unwrap();
            assert_eq!(h.out_ns() + h.board_ns() + h.back_ns(), received - sent);
            assert_eq!((h.board_ns(), h.board_law_ns), (300_000, 150_000));
            // Short of the truth by the smallest latency seen so far.
            let best = [200u64, 60, 150, 90][..=i].iter().min().copied().unwrap();
            assert_eq!(
                h.out_ns(),
                (latency_us - best + 20_000) * 1000,
                "exchange {i}"
            );
            assert_eq!(
                clock.offset_ns(),
                Some(i128::from(theta) - i128::from(best) * 1000)
            );
        }
    }

    #[test]
    fn times_that_do_not_fit_the_round_trip_are_refused() {
        let mut clock = BoardClock::new(25);
        // The board's work alone is longer than the round trip.
        assert_eq!(
            clock.hops(1_000_000, 1_100_000, &torque(10, 50, 200, 10)),
            None
        );
        // The law longer than the board's whole answer.
        assert_eq!(
            clock.hops(1_000_000, 9_000_000, &torque(10, 50, 20, 30)),
            None
        );
        // Received before sent.
        assert_eq!(clock.hops(2_000_000, 1_000_000, &torque(10, 1, 1, 1)), None);
        // Nothing was learned from them.
        assert_eq!(clock.offset_ns(), None);
        // Extreme ticks do not overflow.
        let h = clock.hops(
            u64::MAX / 2,
            u64::MAX / 2 + 10_000,
            &torque(u64::MAX / 25, 1, 1, 1),
        );
        assert!(h.is_some_and(|h| h.out_ns() + h.board_ns() + h.back_ns() == 10_000));
    }

    #[test]
    fn a_zero_rate_is_taken_as_one_tick_a_microsecond() {
        let clock = BoardClock::new(0);
        assert_eq!(clock.ns(5), 5_000);
    }
}
