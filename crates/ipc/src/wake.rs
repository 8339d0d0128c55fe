//! How a waiting side learns that a sample arrived: the strategies
//! ([`WakeStrategy`]) and the wait that follows them ([`wait_on_fd`],
//! [`wait_on_listener`]), which every port of this crate makes.

use core::fmt;
use core::str::FromStr;

use iceoryx2::port::listener::{Listener, ListenerWaitError};

use crate::error::IpcError;
use crate::pooled::Svc;
use crate::sys::{self, Poll};

/// How `wait_*` learns that a sample arrived.
///
/// The strategy is chosen per call; the ports always carry both the
/// sample channel and its event channel, so the two processes may use
/// different strategies.
///
/// Parsed from and displayed as `spin`, `event`, `hybrid` (default spin
/// time), `hybrid:<ns>` or `timed`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WakeStrategy {
    /// Busy-poll the subscriber and the clock: lowest latency, one core at
    /// 100 %.
    Spin,
    /// Sleep on the event service until notified or the deadline passes:
    /// no CPU while waiting, one context switch of latency.
    Event,
    /// Spin for `spin_ns` nanoseconds, then sleep on the event service for
    /// the rest of the wait.
    Hybrid {
        /// How long to spin before going to sleep, ns.
        spin_ns: u64,
    },
    /// Sleep on the waiter's own timer until a learned margin before the
    /// sample is due, poll through a late window, then sleep on the event
    /// ([`crate::timed`]): a hand-off at spin speed for the CPU of the
    /// margin. Needs a [`Plan`](crate::Plan) with each wait; without one
    /// (while learning) it waits as `Event`. A timed loop's release timer
    /// also wakes early by its learned lateness ([`crate::release_timer`]).
    Timed,
}

impl WakeStrategy {
    /// The spin time of a bare `hybrid`, ns.
    pub const DEFAULT_HYBRID_SPIN_NS: u64 = 50_000;

    /// `Hybrid` with [`Self::DEFAULT_HYBRID_SPIN_NS`].
    pub const HYBRID: WakeStrategy = WakeStrategy::Hybrid {
        spin_ns: Self::DEFAULT_HYBRID_SPIN_NS,
    };
}

impl Default for WakeStrategy {
    /// `timed`: a hand-off at spin speed for a few per cent of a core,
    /// measured best on this project's VM against the others, with each
    /// loop on a CPU of its own at a real-time priority (docs/realtime.md,
    /// "The wait"; on a shared CPU, or under the normal scheduler, use
    /// `Event`: a poller there keeps its peer from running).
    fn default() -> Self {
        Self::Timed
    }
}

impl fmt::Display for WakeStrategy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            WakeStrategy::Spin => f.write_str("spin"),
            WakeStrategy::Event => f.write_str("event"),
            WakeStrategy::Hybrid {
                spin_ns: Self::DEFAULT_HYBRID_SPIN_NS,
            } => f.write_str("hybrid"),
            WakeStrategy::Hybrid { spin_ns } => write!(f, "hybrid:{spin_ns}"),
            WakeStrategy::Timed => f.write_str("timed"),
        }
    }
}

/// A string that names no [`WakeStrategy`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseWakeStrategyError {
    input: String,
}

impl fmt::Display for ParseWakeStrategyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "unknown wake strategy `{}` (expected `spin`, `event`, `hybrid`, `hybrid:<spin ns>` or `timed`)",
            self.input
        )
    }
}

impl std::error::Error for ParseWakeStrategyError {}

impl FromStr for WakeStrategy {
    type Err = ParseWakeStrategyError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim();
        let lower = t.to_ascii_lowercase();
        match lower.as_str() {
            "spin" => return Ok(WakeStrategy::Spin),
            "event" => return Ok(WakeStrategy::Event),
            "hybrid" => return Ok(WakeStrategy::HYBRID),
            "timed" => return Ok(WakeStrategy::Timed),
            _ => {}
        }
        if let Some(ns) = lower.strip_prefix("hybrid:")
            && let Ok(spin_ns) = ns.trim().replace('_', "").parse::<u64>()
        {
            return Ok(WakeStrategy::Hybrid { spin_ns });
        }
        Err(ParseWakeStrategyError {
            input: s.to_owned(),
        })
    }
}

// Hot path: no allocation, no lock of ours, no logging, no panic below.

/// Consumes pending notifications so that the next `ppoll` sleeps.
pub(crate) fn drain(listener: &Listener<Svc>) -> Result<(), IpcError> {
    match listener.try_wait(|_| {}) {
        Ok(_) | Err(ListenerWaitError::InterruptSignal) => Ok(()),
        Err(ListenerWaitError::ContractViolation) => {
            Err(IpcError::Wait("the listener reported a contract violation"))
        }
        Err(ListenerWaitError::InternalFailure) => {
            Err(IpcError::Wait("internal iceoryx2 failure in the listener"))
        }
    }
}

/// Calls `poll` until it yields a value or `deadline_ns` passes, waking as
/// `wake` says, sleeping (event, or hybrid after its spin) on `listener`.
///
/// This is the wait every port of this crate makes; it is public so that
/// benchmarks of the bare transport wait exactly the same way. `poll` is
/// always called at least once, also when the deadline has already passed.
///
/// No lost wake-up: the publisher sends the sample before it notifies, and
/// a notification stays pending in the listener's socket until drained, so
/// a sample that lands between `poll` and `ppoll` makes `ppoll` return at
/// once; `poll` runs again after every drain. No allocation.
pub fn wait_on_listener<T>(
    listener: &Listener<Svc>,
    poll: impl FnMut() -> Result<Option<T>, IpcError>,
    deadline_ns: Option<u64>,
    wake: WakeStrategy,
) -> Result<Option<T>, IpcError> {
    let fd = sys::raw_fd(listener);
    wait_on_fd(fd, || drain(listener), poll, deadline_ns, wake)
}

/// [`wait_on_listener`]'s strategy on any pollable file descriptor `fd`
/// (a socket, say): spin on `poll`, or sleep in `ppoll` on `fd` until it is
/// readable or the deadline passes, calling `drain` after each readable
/// wake-up and `poll` after every wake-up. No allocation.
pub fn wait_on_fd<T>(
    fd: i32,
    mut drain: impl FnMut() -> Result<(), IpcError>,
    mut poll: impl FnMut() -> Result<Option<T>, IpcError>,
    deadline_ns: Option<u64>,
    wake: WakeStrategy,
) -> Result<Option<T>, IpcError> {
    let spin_until = match wake {
        WakeStrategy::Spin => None,
        // Without a plan (crate::timed::wait_any), a timed wait is an
        // event wait.
        WakeStrategy::Event | WakeStrategy::Timed => Some(0),
        WakeStrategy::Hybrid { spin_ns } => Some(sys::monotonic_ns().saturating_add(spin_ns)),
    };
    loop {
        if let Some(v) = poll()? {
            return Ok(Some(v));
        }
        let now = sys::monotonic_ns();
        if deadline_ns.is_some_and(|d| now >= d) {
            return Ok(None);
        }
        match spin_until {
            Some(t) if now >= t => break,
            _ => core::hint::spin_loop(),
        }
    }
    loop {
        let timeout = match deadline_ns {
            Some(d) => {
                let now = sys::monotonic_ns();
                if now >= d {
                    return Ok(None);
                }
                Some(d - now)
            }
            None => None,
        };
        match sys::wait_readable(fd, timeout) {
            Ok(Poll::Readable) => drain()?,
            Ok(Poll::TimedOutOrInterrupted) => {}
            Err(reason) => return Err(IpcError::Wait(reason)),
        }
        if let Some(v) = poll()? {
            return Ok(Some(v));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_four_names() {
        assert_eq!("spin".parse(), Ok(WakeStrategy::Spin));
        assert_eq!("Event".parse(), Ok(WakeStrategy::Event));
        assert_eq!(
            "hybrid".parse(),
            Ok(WakeStrategy::Hybrid { spin_ns: 50_000 })
        );
        assert_eq!(
            "hybrid:20_000".parse(),
            Ok(WakeStrategy::Hybrid { spin_ns: 20_000 })
        );
        let e = "sleep".parse::<WakeStrategy>().unwrap_err().to_string();
        assert!(e.contains("`sleep`") && e.contains("spin"), "{e}");
        assert!("hybrid:".parse::<WakeStrategy>().is_err());
        assert_eq!("timed".parse(), Ok(WakeStrategy::Timed));
    }

    #[test]
    fn display_round_trips() {
        for w in [
            WakeStrategy::Spin,
            WakeStrategy::Event,
            WakeStrategy::HYBRID,
            WakeStrategy::Hybrid { spin_ns: 1234 },
            WakeStrategy::Timed,
        ] {
            assert_eq!(w.to_string().parse::<WakeStrategy>(), Ok(w));
        }
        assert_eq!(WakeStrategy::default().to_string(), "timed");
    }
}
