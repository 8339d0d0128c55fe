//! A periodic timer on absolute deadlines that keeps the phase grid, and
//! that can wake early by a learned lead and spin to the release.
//!
//! A timer's wake-up is late by the kernel's and the hypervisor's
//! latency, tens of µs on a VM, and that lateness comes out of the loop's
//! deadline. A timer with a [`Lead`] asks to be woken that much before the
//! release (the [`LEAD_PERCENT`] quantile of its own lateness, learned,
//! within a bound) and polls the clock for the rest: the loop starts at
//! the release unless the wake-up was later than the lead, for the price
//! of the spin. Cyclic executives and drives that must start on a grid do
//! the same.

use crate::clock::Clock;
use crate::quantile::QuantileTracker;

/// The share of wake-ups a [`Lead`] means to be early for, per cent.
pub const LEAD_PERCENT: i64 = 90;
/// Wake-ups a [`Lead`] sees before it leads at all.
pub const LEAD_WARMUP: u32 = 16;
/// The most a loop's timer leads by, ns: on a VM a wake-up is late by
/// tens of µs, more is the tail a lead cannot buy back; the spin costs
/// about the lead less the typical lateness a period (at 1 kHz, a few per
/// cent of a core at most).
pub const MAX_LEAD_NS: u64 = 50_000;

/// The bound of a loop's lead at `period_ns`: [`MAX_LEAD_NS`], or a fifth
/// of a short period (20 µs at 10 kHz), so the spin stays a small part.
pub const fn max_lead_ns(period_ns: u64) -> u64 {
    let fifth = period_ns / 5;
    if fifth < MAX_LEAD_NS {
        fifth
    } else {
        MAX_LEAD_NS
    }
}

/// What one wake-up of the timer saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Wakeup {
    /// Period number of this release (0, 1, ...); periods skipped after an
    /// overrun are not numbered again.
    pub period: u64,
    /// The scheduled release time, ns.
    pub release_ns: u64,
    /// When the loop was let go to its period's work, ns: when the thread
    /// woke, or, with a [`Lead`], the release it spun to if it woke
    /// before it.
    pub woke_ns: u64,
    /// Periods skipped since the previous wake-up because it overran.
    pub skipped: u64,
    /// How long it polled the clock to the release after waking early, ns
    /// (0 without a lead).
    pub spun_ns: u64,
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
    lead: Option<Lead>,
}

/// What a timer that wakes early has learned of its own lateness, and
/// what its wake-ups came to. Small and `Copy`.
///
/// A timer's wake-up is late by the kernel's and the hypervisor's
/// latency, tens of µs on a VM, and that lateness comes out of the loop's
/// deadline. A timer with a lead ([`PeriodicTimer::with_lead`]) asks to
/// be woken that much before the release (the [`LEAD_PERCENT`] quantile
/// of its own lateness, learned, within a bound) and polls the clock for
/// the rest: the loop starts at the release unless the wake-up was later
/// than the lead, for the price of the spin. Cyclic executives and drives
/// that must start on a grid do the same.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Lead {
    max_ns: u64,
    late: QuantileTracker,
    seen: u32,
    /// Wake-ups before the release (the loop started on it).
    pub early: u64,
    /// Wake-ups after the release: later than the lead.
    pub late_wakeups: u64,
    /// Time spent polling to releases, ns.
    pub spun_ns: u64,
}

impl Lead {
    /// Nothing learned; a lead of at most `max_ns`.
    pub const fn new(max_ns: u64) -> Self {
        Self {
            max_ns,
            late: QuantileTracker::new(LEAD_PERCENT, 0),
            seen: 0,
            early: 0,
            late_wakeups: 0,
            spun_ns: 0,
        }
    }

    /// How early the timer asks to be woken now, ns: 0 while learning.
    pub fn lead_ns(&self) -> u64 {
        if self.seen < LEAD_WARMUP {
            return 0;
        }
        (self.late.value().max(0) as u64).min(self.max_ns)
    }

    /// Learns from a sleep to `target_ns` that woke at `woke_ns`.
    fn observe(&mut self, target_ns: u64, woke_ns: u64) {
        let late = woke_ns.saturating_sub(target_ns).min(i64::MAX as u64) as i64;
        self.late.observe(late);
        self.seen = self.seen.saturating_add(1);
    }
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
            lead: None,
        }
    }

    /// The same timer, waking early by a learned lead of at most
    /// `max_lead_ns` and spinning to each release ([`Lead`]).
    pub fn with_lead(mut self, max_lead_ns: u64) -> Self {
        self.lead = Some(Lead::new(max_lead_ns));
        self
    }

    /// What the lead has learned and come to; `None` without one.
    pub fn lead(&self) -> Option<&Lead> {
        self.lead.as_ref()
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
        let mut spun_ns = 0;
        let woke = match self.lead.as_mut() {
            None => {
                self.clock.sleep_until(release);
                self.clock.now_ns()
            }
            Some(lead) => {
                let target = release.saturating_sub(lead.lead_ns());
                let slept = now < target;
                self.clock.sleep_until(target);
                let woke = self.clock.now_ns();
                // A sleep that never began (an overrun) says nothing of
                // the timer's lateness.
                if slept {
                    lead.observe(target, woke);
                }
                if woke < release {
                    self.clock.spin_until(release);
                    spun_ns = release - woke;
                    lead.early += 1;
                    lead.spun_ns = lead.spun_ns.saturating_add(spun_ns);
                    self.clock.now_ns()
                } else {
                    lead.late_wakeups += 1;
                    woke
                }
            }
        };
        let w = Wakeup {
            period: self.next,
            release_ns: release,
            woke_ns: woke,
            skipped,
            spun_ns,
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
    fn a_lead_learns_the_lateness_and_starts_the_loop_on_the_release() {
        let clock = MockClock {
            now: 0,
            lateness: 20_000,
        };
        let mut t = PeriodicTimer::new(clock, 1_000_000, 1_000_000).with_lead(50_000);
        let mut last = None;
        for _ in 0..400 {
            last = Some(t.wait());
        }
        let w = last.unwrap();
        // It wakes about 20 us early and polls a little to the release.
        assert!(w.lateness_ns() <= 1_000, "{w:?}");
        assert!(w.spun_ns <= 1_000, "{w:?}");
        let lead = *t.lead().unwrap();
        assert!((19_000..=21_000).contains(&lead.lead_ns()), "{lead:?}");
        assert_eq!(lead.early + lead.late_wakeups, 400);
        assert!(lead.late_wakeups >= u64::from(LEAD_WARMUP), "{lead:?}");
        // Bounded: a lead of at most 5 us leaves 15 us of the lateness.
        let clock = MockClock {
            now: 0,
            lateness: 20_000,
        };
        let mut t = PeriodicTimer::new(clock, 1_000_000, 1_000_000).with_lead(5_000);
        let w = (0..400).map(|_| t.wait()).last().unwrap();
        assert_eq!(w.lateness_ns(), 15_000);
        assert_eq!(t.lead().unwrap().lead_ns(), 5_000);
        // On the grid all the while.
        assert_eq!(w.release_ns, 1_000_000 + 399 * 1_000_000);
    }

    #[test]
    fn a_lead_is_not_taught_by_an_overrun() {
        let mut t = PeriodicTimer::new(MockClock::default(), 0, 1_000).with_lead(500);
        for _ in 0..100 {
            t.wait();
        }
        let before = *t.lead().unwrap();
        assert!(
            before.lead_ns() <= 250,
            "an on-time timer needs no lead: {before:?}"
        );
        t.clock_mut().now += 3_500;
        let w = t.wait();
        assert_eq!(w.skipped, 2);
        assert_eq!(
            t.lead().unwrap().lead_ns(),
            before.lead_ns(),
            "{:?}",
            t.lead()
        );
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
