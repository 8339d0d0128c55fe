//! A periodic timer on absolute deadlines that keeps the phase grid.

use crate::clock::Clock;

/// What one wake-up of the timer saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Wakeup {
    /// Period number of this release (0, 1, ...); periods skipped after an
    /// overrun are not numbered again.
    pub period: u64,
    /// The scheduled release time, ns.
    pub release_ns: u64,
    /// When the thread actually woke, ns.
    pub woke_ns: u64,
    /// Periods skipped since the previous wake-up because it overran.
    pub skipped: u64,
}

impl Wakeup {
    /// Wake-up latency against the scheduled release, ns.
    pub fn lateness_ns(&self) -> u64 {
        self.woke_ns.saturating_sub(self.release_ns)
    }
}

/// Releases at start + k T. If the loop overruns so that whole periods
/// have passed, the timer jumps to the next release still ahead on the
/// same grid and counts the periods it skipped.
#[derive(Debug, Clone)]
pub struct PeriodicTimer<C: Clock> {
    clock: C,
    start_ns: u64,
    period_ns: u64,
    next: u64,
    skipped_total: u64,
}

impl<C: Clock> PeriodicTimer<C> {
    /// A timer whose first release is `start_ns`, with period `period_ns`
    /// (> 0).
    pub fn new(clock: C, start_ns: u64, period_ns: u64) -> Self {
        Self {
            clock,
            start_ns,
            period_ns: period_ns.max(1),
            next: 0,
            skipped_total: 0,
        }
    }

    /// The clock.
    pub fn clock(&self) -> &C {
        &self.clock
    }

    /// The clock, mutably (tests advance a mock).
    pub fn clock_mut(&mut self) -> &mut C {
        &mut self.clock
    }

    /// Total periods skipped so far.
    pub fn skipped_total(&self) -> u64 {
        self.skipped_total
    }

    /// Sleeps until the next release and reports it. No allocation.
    pub fn wait(&mut self) -> Wakeup {
        let now = self.clock.now_ns();
        let mut release = self.start_ns + self.next * self.period_ns;
        let mut skipped = 0;
        // A release already a whole period in the past is skipped: keep the
        // grid, drop the periods the overrun ate.
        if now >= release + self.period_ns {
            let behind = (now - release) / self.period_ns;
            skipped = behind;
            self.next += behind;
            release = self.start_ns + self.next * self.period_ns;
        }
        self.clock.sleep_until(release);
        let woke = self.clock.now_ns();
        let w = Wakeup {
            period: self.next,
            release_ns: release,
            woke_ns: woke,
            skipped,
        };
        self.skipped_total += skipped;
        self.next += 1;
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::MockClock;

    #[test]
    fn releases_sit_on_the_grid_despite_lateness() {
        let mut t = PeriodicTimer::new(
            MockClock {
                now: 0,
                lateness: 300,
            },
            1_000,
            1_000,
        );
        for k in 0..5u64 {
            let w = t.wait();
            assert_eq!(w.release_ns, 1_000 + 1_000 * k);
            assert_eq!(w.lateness_ns(), 300);
            assert_eq!(w.skipped, 0);
        }
    }

    #[test]
    fn an_overrun_skips_whole_periods_and_keeps_the_phase() {
        let mut t = PeriodicTimer::new(MockClock::default(), 0, 1_000);
        assert_eq!(t.wait().release_ns, 0);
        // The loop body takes 3.5 periods.
        t.clock_mut().now += 3_500;
        let w = t.wait();
        assert_eq!(w.skipped, 2, "{w:?}");
        assert_eq!(w.release_ns, 3_000);
        assert_eq!(w.woke_ns, 3_500, "released late, not re-phased");
        let w = t.wait();
        assert_eq!((w.release_ns, w.skipped), (4_000, 0));
        assert_eq!(t.skipped_total(), 2);
    }
}
