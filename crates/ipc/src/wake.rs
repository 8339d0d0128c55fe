//! How a waiting side learns that a sample arrived.

use core::fmt;
use core::str::FromStr;

/// How `wait_*` learns that a sample arrived.
///
/// The strategy is chosen per call; the ports always carry both the
/// sample channel and its event channel, so the two processes may use
/// different strategies.
///
/// Parsed from and displayed as `spin`, `event`, `hybrid` (default spin
/// time) or `hybrid:<ns>`.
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
    /// `hybrid` with the default spin time.
    fn default() -> Self {
        Self::HYBRID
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
            "unknown wake strategy `{}` (expected `spin`, `event`, `hybrid` or `hybrid:<spin ns>`)",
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_three_names() {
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
    }

    #[test]
    fn display_round_trips() {
        for w in [
            WakeStrategy::Spin,
            WakeStrategy::Event,
            WakeStrategy::HYBRID,
            WakeStrategy::Hybrid { spin_ns: 1234 },
        ] {
            assert_eq!(w.to_string().parse::<WakeStrategy>(), Ok(w));
        }
        assert_eq!(WakeStrategy::default().to_string(), "hybrid");
    }
}
