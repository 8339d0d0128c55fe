//! The period-aware wait ([`WakeStrategy::Timed`]): sleep on one's own
//! timer until a margin before the sample is due, then poll, and fall back
//! to the event when it is late.
//!
//! The loops are periodic, so a waiter knows when its next sample should
//! come: the controller's state one plant period after the last one's
//! release, the plant's torque a round trip after its own publish.
//! [`Anticipation`] learns from the samples before (their own publish
//! times, so also those that woke the waiter by their event) where in that
//! period the sample lands, as a median, and how early the waiter must be
//! awake to catch it polling (its own timer's lateness plus the sample's
//! earliness) as a high quantile ([`QUANTILE_PERCENT`]), both tracked by
//! steps scaled to their spread, so one wild sample moves neither far.
//! Where the loops' jitter has a heavy tail (a VM), a mean would be pulled
//! late by it and a mean plus deviations would spin through most of the
//! period (the trackers are [`QuantileTracker`]s). A [`Plan`] made from
//! it gives the wait
//! its three phases ([`wait_planned`]):
//!
//! 1. asleep in `ppoll` on the sample's event until `wake_ns` (not at
//!    all if that is less than [`MIN_SLEEP_NS`] away); a sample that
//!    comes before wakes the waiter by its event ([`Woke::Early`]);
//! 2. polling until `spin_until_ns` ([`Woke::OnTime`]: a hand-off at
//!    spin speed): the margin after `due_ns`, or to the sample's deadline
//!    when that is nearer than a wake-up could make ([`MIN_SLEEP_NS`]);
//! 3. asleep on the event again until the deadline ([`Woke::Late`]).
//!
//! The spin of phase 2 is what it costs: the margin and as much of the
//! late window as the sample takes, each period.
//!
//! ```
//! use flexloop_ipc::{Anticipation, Wakeup, Woke};
//! let mut a = Anticipation::new(100_000);
//! assert!(a.plan(1_000_000, None).is_none(), "no plan before it has learned");
//! // States released every 1 ms arrive 20 us after their release.
//! for k in 1..=32u64 {
//!     let release = k * 1_000_000;
//!     let woke = Wakeup { woke: Woke::Unplanned, ..Wakeup::default() };
//!     a.observe(release, release + 20_000, &woke);
//! }
//! let p = a.plan(33_000_000, Some(33_500_000)).unwrap();
//! assert_eq!(p.due_ns, 33_020_000);
//! assert!(p.wake_ns < p.due_ns && p.due_ns < p.spin_until_ns);
//! // At 10 kHz, with a deadline 50 us after the release, it polls to it.
//! let p = a.plan(33_000_000, Some(33_050_000)).unwrap();
//! assert_eq!(p.spin_until_ns, 33_050_000);
//! ```

use crate::error::IpcError;
use crate::sys::{self, Poll};
use crate::wake::{WakeStrategy, wait_on_fd};
use flexloop_rt::{MonotonicClock, PeriodicTimer, QuantileTracker};

/// The least margin, ns: what a wake-up on a quiet core costs at least.
pub const MIN_MARGIN_NS: u64 = 5_000;
/// The largest margin of a waiter that is not told its own, ns.
pub const DEFAULT_MAX_MARGIN_NS: u64 = 250_000;
/// The shortest sleep phase 1 takes, ns: a timer asked to wake the
/// waiter sooner wakes it late anyway (a wake-up costs tens of µs on a
/// VM), so the waiter polls from the start instead (the plant's torque,
/// due a round trip of some µs after its publish).
pub const MIN_SLEEP_NS: u64 = 50_000;
/// Samples observed before a first plan: until then, the event.
pub const WARMUP: u32 = 16;
/// A sample more than this far from where it was expected teaches
/// nothing (a paused process, a restarted peer), ns.
const IMPLAUSIBLE_NS: i64 = 1_000_000_000;
/// The share of samples a plan means to be awake for, per cent: the
/// rest wake the waiter by their event, as without a plan.
pub const QUANTILE_PERCENT: i64 = 90;
/// The share a tight plan means to be awake for, per cent: where a
/// sample woken by its event would miss the deadline.
pub const TIGHT_QUANTILE_PERCENT: i64 = 99;
/// What a wake-up by the event costs, from one CPU to the other on this
/// VM: 40–50 µs at the median, about twice that in the tail
/// (docs/realtime.md). A plan whose deadline comes sooner after the
/// sample is due is tight: a sample woken by its event would miss it.
pub const EVENT_WAKE_NS: u64 = 100_000;

/// When a wait expects its sample, from [`Anticipation::plan`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Plan {
    /// When the sample is expected, CLOCK_MONOTONIC ns.
    pub due_ns: u64,
    /// When the waiter's own timer wakes it to poll: `due_ns` less the
    /// margin.
    pub wake_ns: u64,
    /// When it stops polling and sleeps on the event: `due_ns` plus the
    /// margin, or the sample's deadline if that is nearer than a sleep
    /// could wake for ([`MIN_SLEEP_NS`]).
    pub spin_until_ns: u64,
}

/// How a wait got its sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Woke {
    /// With no plan: the strategy's own wait (spin, event, hybrid, or a
    /// timed wait still learning).
    #[default]
    Unplanned,
    /// There when the wait began (the peer answered while this side was
    /// still publishing), or when it was about to sleep.
    Ready,
    /// Before the waiter's timer: by the sample's event.
    Early,
    /// While polling: a hand-off at spin speed.
    OnTime,
    /// After the late window, by the event (or not at all by the
    /// deadline).
    Late,
}

/// What a wait did, for [`Anticipation::observe`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Wakeup {
    /// How it got its sample.
    pub woke: Woke,
    /// How late the waiter's own timer woke it, ns, if it slept to it.
    pub timer_late_ns: Option<u64>,
    /// How long it polled, ns.
    pub spun_ns: u64,
}

/// What a waiter's timed waits came to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WakeCounts {
    /// Samples taken while polling.
    pub on_time: u64,
    /// Samples there when the wait began.
    pub ready: u64,
    /// Samples that came before the waiter's timer (woken by the event).
    pub early: u64,
    /// Samples that came after the late window (woken by the event).
    pub late: u64,
    /// Samples taken without a plan.
    pub unplanned: u64,
    /// Time spent polling, ns.
    pub spun_ns: u64,
}

/// What a waiter has learned of when its samples come ([module
/// docs](self)). Small and `Copy`; no allocation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Anticipation {
    max_margin_ns: u64,
    /// Median of the sample's publish time less the anchor, ns.
    offset: QuantileTracker,
    /// The [`QUANTILE_PERCENT`] quantile of how early the waiter must be
    /// awake (its timer's lateness plus the sample's earliness), ns.
    need: QuantileTracker,
    /// The same need's [`TIGHT_QUANTILE_PERCENT`] quantile.
    tight_need: QuantileTracker,
    /// The timer's mean lateness, for samples that came before it.
    timer_late_ns: i64,
    seen: u32,
    counts: WakeCounts,
}

impl Anticipation {
    /// Nothing learned yet; margins bounded by `max_margin_ns` (at least
    /// [`MIN_MARGIN_NS`]); a quarter of the period is a good bound.
    pub const fn new(max_margin_ns: u64) -> Self {
        Self {
            max_margin_ns: if max_margin_ns < MIN_MARGIN_NS {
                MIN_MARGIN_NS
            } else {
                max_margin_ns
            },
            offset: QuantileTracker::new(50, 0),
            need: QuantileTracker::new(QUANTILE_PERCENT, 0),
            tight_need: QuantileTracker::new(TIGHT_QUANTILE_PERCENT, 0),
            timer_late_ns: 0,
            seen: 0,
            counts: WakeCounts {
                on_time: 0,
                ready: 0,
                early: 0,
                late: 0,
                unplanned: 0,
                spun_ns: 0,
            },
        }
    }

    /// When the sample of `anchor_ns` (the next release, one's own
    /// publish) is due and when to wake for it; `None` while learning.
    /// `deadline_ns` is when the sample is of no more use (the torque's
    /// deadline): if the late window would end nearer to it than a sleep
    /// can wake for, the waiter polls to it instead, as a sleep would
    /// wake after it anyway (at 10 kHz; at 1 kHz it is far). A deadline
    /// sooner after `due_ns` than [`EVENT_WAKE_NS`] makes the plan tight:
    /// it keeps the [`tight_margin_ns`](Self::tight_margin_ns).
    pub fn plan(&self, anchor_ns: u64, deadline_ns: Option<u64>) -> Option<Plan> {
        if self.seen < WARMUP {
            return None;
        }
        let due_ns = anchor_ns.saturating_add_signed(self.offset.value());
        let tight = deadline_ns.is_some_and(|d| d.saturating_sub(due_ns) < EVENT_WAKE_NS);
        let margin = if tight {
            self.tight_margin_ns()
        } else {
            self.margin_ns()
        };
        let mut spin_until_ns = due_ns.saturating_add(margin);
        if let Some(d) =
            deadline_ns.filter(|&d| d > spin_until_ns && d - spin_until_ns < MIN_SLEEP_NS)
        {
            spin_until_ns = d;
        }
        Some(Plan {
            due_ns,
            wake_ns: due_ns.saturating_sub(margin),
            spin_until_ns,
        })
    }

    /// The wait `strategy` makes for the sample of `anchor_ns` with its
    /// `deadline_ns` ([`plan`](Self::plan)): a timed one with this plan
    /// (none while learning, or without an anchor), any other as it is.
    pub fn wait(
        &self,
        strategy: WakeStrategy,
        anchor_ns: Option<u64>,
        deadline_ns: Option<u64>,
    ) -> Wait {
        let plan = match strategy {
            WakeStrategy::Timed => anchor_ns.and_then(|a| self.plan(a, deadline_ns)),
            _ => None,
        };
        Wait { strategy, plan }
    }

    /// The margin a plan keeps before the sample is due, ns: the need's
    /// quantile and [`MIN_MARGIN_NS`], within the bound.
    pub fn margin_ns(&self) -> u64 {
        self.bounded(self.need.value())
    }

    /// The margin of a tight plan, ns: as [`margin_ns`](Self::margin_ns)
    /// with the need's [`TIGHT_QUANTILE_PERCENT`] quantile.
    pub fn tight_margin_ns(&self) -> u64 {
        self.bounded(self.tight_need.value())
    }

    fn bounded(&self, need_ns: i64) -> u64 {
        let m = need_ns.saturating_add(MIN_MARGIN_NS as i64);
        (m.max(0) as u64).clamp(MIN_MARGIN_NS, self.max_margin_ns)
    }

    /// Where samples land after their anchor (the median), ns.
    pub fn offset_ns(&self) -> i64 {
        self.offset.value()
    }

    /// The waits' counts so far.
    pub fn counts(&self) -> WakeCounts {
        self.counts
    }

    /// Learns from a sample of `anchor_ns` published at `publish_ns` that
    /// a wait got as `wakeup` says. Only samples the loop accepted should
    /// teach: a corrupt one is not the peer's rhythm.
    pub fn observe(&mut self, anchor_ns: u64, publish_ns: u64, wakeup: &Wakeup) {
        let c = &mut self.counts;
        match wakeup.woke {
            Woke::Unplanned => c.unplanned += 1,
            Woke::Ready => c.ready += 1,
            Woke::Early => c.early += 1,
            Woke::OnTime => c.on_time += 1,
            Woke::Late => c.late += 1,
        }
        c.spun_ns = c.spun_ns.saturating_add(wakeup.spun_ns);
        let offset = publish_ns.wrapping_sub(anchor_ns) as i64;
        if self.seen > 0 && (offset - self.offset.value()).abs() > IMPLAUSIBLE_NS {
            return;
        }
        if let Some(late) = wakeup.timer_late_ns {
            let late = late.min(IMPLAUSIBLE_NS as u64) as i64;
            self.timer_late_ns += (late - self.timer_late_ns) / 8;
        }
        if self.seen == 0 {
            self.offset.reset(offset);
        }
        // Earliness against the prediction that was (or would have been)
        // made, plus the timer's lateness (this wait's, else the mean).
        let early = self.offset.value() - offset;
        let late = wakeup
            .timer_late_ns
            .map_or(self.timer_late_ns, |l| l.min(IMPLAUSIBLE_NS as u64) as i64);
        self.need.observe(early + late);
        self.tight_need.observe(early + late);
        self.offset.observe(offset);
        self.seen = self.seen.saturating_add(1);
    }
}

impl Default for Anticipation {
    /// [`Anticipation::new`] with [`DEFAULT_MAX_MARGIN_NS`].
    fn default() -> Self {
        Self::new(DEFAULT_MAX_MARGIN_NS)
    }
}

/// The periodic release timer of a loop that waits by `strategy`, its
/// first release at `start_ns`: a [`WakeStrategy::Timed`] loop knows the
/// period on its own side too, so its timer wakes early by its learned
/// lateness and spins to the release ([`PeriodicTimer::with_lead`], within
/// [`flexloop_rt::max_lead_ns`]); any other sleeps to the release.
pub fn release_timer(
    strategy: WakeStrategy,
    start_ns: u64,
    period_ns: u64,
) -> PeriodicTimer<MonotonicClock> {
    let timer = PeriodicTimer::new(MonotonicClock, start_ns, period_ns);
    match strategy {
        WakeStrategy::Timed => timer.with_lead(flexloop_rt::max_lead_ns(period_ns)),
        _ => timer,
    }
}

/// How a port waits: a strategy, and for [`WakeStrategy::Timed`] the plan
/// of this wait (without one, a timed wait is an event wait).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Wait {
    /// The strategy.
    pub strategy: WakeStrategy,
    /// This wait's plan, used by [`WakeStrategy::Timed`] only.
    pub plan: Option<Plan>,
}

impl From<WakeStrategy> for Wait {
    fn from(strategy: WakeStrategy) -> Self {
        Self {
            strategy,
            plan: None,
        }
    }
}

/// Waits on `fd` as `wait` says: [`wait_planned`] for a timed wait with a
/// plan, else [`wait_on_fd`] with the strategy (a timed one without a plan
/// waits on the event); what the wait did besides. The ports wait so;
/// public so that benchmarks of the bare transport wait the same way. No
/// allocation.
pub fn wait_as<T>(
    fd: i32,
    drain: impl FnMut() -> Result<(), IpcError>,
    poll: impl FnMut() -> Result<Option<T>, IpcError>,
    deadline_ns: Option<u64>,
    wait: Wait,
) -> Result<(Option<T>, Wakeup), IpcError> {
    match (wait.strategy, wait.plan) {
        (WakeStrategy::Timed, Some(plan)) => wait_planned(fd, drain, poll, deadline_ns, plan),
        (strategy, _) => {
            let v = wait_on_fd(fd, drain, poll, deadline_ns, strategy)?;
            Ok((v, Wakeup::default()))
        }
    }
}

/// The three phases of a planned wait ([module docs](self)) on the event
/// descriptor `fd`, calling `drain` after each readable wake-up and `poll`
/// after every wake-up; `None` at the deadline. No allocation.
///
/// No lost wake-up: pending notifications are drained before each sleep,
/// and polled after, so a sample that lands after the drain leaves one,
/// and the sleep returns at once. A sample already there costs one poll.
pub fn wait_planned<T>(
    fd: i32,
    mut drain: impl FnMut() -> Result<(), IpcError>,
    mut poll: impl FnMut() -> Result<Option<T>, IpcError>,
    deadline_ns: Option<u64>,
    plan: Plan,
) -> Result<(Option<T>, Wakeup), IpcError> {
    let mut w = Wakeup::default();
    let sleep_until = deadline_ns.map_or(plan.wake_ns, |d| d.min(plan.wake_ns));
    // Phase 1: asleep until the timer, unless the sample comes first.
    w.woke = Woke::Ready;
    if let Some(v) = poll()? {
        return Ok((Some(v), w));
    }
    loop {
        let now = sys::monotonic_ns();
        if now.saturating_add(MIN_SLEEP_NS) > sleep_until {
            break;
        }
        // Only before a sleep: the notifications of samples taken while
        // polling go, and a sample that lands after leaves its own.
        drain()?;
        if let Some(v) = poll()? {
            return Ok((Some(v), w));
        }
        w.woke = Woke::Early;
        match sys::wait_readable(fd, Some(sleep_until - now)) {
            Ok(Poll::Readable) => {
                drain()?;
                if let Some(v) = poll()? {
                    return Ok((Some(v), w));
                }
            }
            Ok(Poll::TimedOutOrInterrupted) => {
                let now = sys::monotonic_ns();
                if now >= sleep_until {
                    w.timer_late_ns = Some(now - sleep_until);
                    break;
                }
            }
            Err(reason) => return Err(IpcError::Wait(reason)),
        }
    }
    // Phase 2: polling through the late window.
    w.woke = Woke::OnTime;
    let spin_from = sys::monotonic_ns();
    let spin_until = deadline_ns.map_or(plan.spin_until_ns, |d| d.min(plan.spin_until_ns));
    loop {
        let got = poll()?;
        let now = sys::monotonic_ns();
        w.spun_ns = now.saturating_sub(spin_from);
        if got.is_some() {
            return Ok((got, w));
        }
        if now >= spin_until {
            break;
        }
        core::hint::spin_loop();
    }
    // Phase 3: late; on the event until the deadline.
    w.woke = Woke::Late;
    let v = wait_on_fd(fd, drain, poll, deadline_ns, WakeStrategy::Event)?;
    Ok((v, w))
}

/// [`wait_as`] on an iceoryx2 listener's descriptor, draining the listener
/// (as [`wait_on_listener`](crate::wait_on_listener) does for a strategy).
pub fn wait_on_listener_as<T>(
    listener: &iceoryx2::port::listener::Listener<crate::pooled::Svc>,
    poll: impl FnMut() -> Result<Option<T>, IpcError>,
    deadline_ns: Option<u64>,
    wait: Wait,
) -> Result<(Option<T>, Wakeup), IpcError> {
    let fd = sys::raw_fd(listener);
    wait_as(fd, || crate::wake::drain(listener), poll, deadline_ns, wait)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn taught(offsets_ns: impl Iterator<Item = i64>, late_ns: u64) -> Anticipation {
        let mut a = Anticipation::new(200_000);
        for (k, off) in offsets_ns.enumerate() {
            let anchor = 1_000_000_000 + k as u64 * 1_000_000;
            let w = Wakeup {
                woke: Woke::OnTime,
                timer_late_ns: Some(late_ns),
                spun_ns: 1_000,
            };
            a.observe(anchor, anchor.saturating_add_signed(off), &w);
        }
        a
    }

    #[test]
    fn a_steady_peer_is_expected_where_it_lands_with_the_least_margin_above_the_timers_lateness() {
        let a = taught(std::iter::repeat_n(30_000, 200), 0);
        assert_eq!(a.offset_ns(), 30_000);
        assert_eq!(a.margin_ns(), MIN_MARGIN_NS);
        let late = taught(std::iter::repeat_n(30_000, 200), 20_000);
        let m = late.margin_ns();
        assert!((25_000..=26_000).contains(&m), "{m}");
        assert_eq!(late.counts().on_time, 200);
        assert_eq!(late.counts().spun_ns, 200_000);
    }

    #[test]
    fn jitter_widens_the_margin_within_its_bounds() {
        // Alternately 10 us early and late: a margin of tens of us.
        let jittery = taught(
            (0..400).map(|k| 30_000 + if k % 2 == 0 { 10_000 } else { -10_000 }),
            0,
        );
        let m = jittery.margin_ns();
        assert!((20_000..=80_000).contains(&m), "{m}");
        // Wild jitter is capped at the bound.
        let wild = taught((0..400).map(|k| if k % 2 == 0 { 900_000 } else { 0 }), 0);
        assert_eq!(wild.margin_ns(), 200_000);
    }

    #[test]
    fn it_plans_only_after_learning_and_an_implausible_sample_teaches_nothing() {
        let few = taught(std::iter::repeat_n(30_000, WARMUP as usize - 1), 0);
        assert_eq!(few.plan(5, None), None);
        let mut a = taught(std::iter::repeat_n(30_000, 100), 0);
        let before = a;
        // A paused peer: seconds off.
        a.observe(10, 10 + 5_000_000_000, &Wakeup::default());
        assert_eq!(a.offset_ns(), before.offset_ns());
        assert_eq!(a.margin_ns(), before.margin_ns());
        assert_eq!(a.counts().unplanned, 1, "counted all the same");
        let p = a.plan(2_000_000, None).unwrap();
        assert_eq!(p.due_ns, 2_030_000);
        assert_eq!(p.wake_ns, 2_030_000 - MIN_MARGIN_NS);
        assert_eq!(p.spin_until_ns, 2_030_000 + MIN_MARGIN_NS);
        // Near zero, nothing wraps.
        assert_eq!(a.plan(0, None).unwrap().wake_ns, 30_000 - MIN_MARGIN_NS);
        // Only a timed wait with an anchor gets the plan.
        assert_eq!(
            a.wait(WakeStrategy::Timed, Some(2_000_000), None).plan,
            Some(p)
        );
        assert_eq!(a.wait(WakeStrategy::Timed, None, None).plan, None);
        assert_eq!(
            a.wait(WakeStrategy::Event, Some(2_000_000), None).plan,
            None
        );
    }

    #[test]
    fn the_late_window_runs_to_a_deadline_nearer_than_a_sleep_can_wake_for() {
        let a = taught(std::iter::repeat_n(30_000, 100), 0);
        let margin = a.margin_ns();
        let far = a.plan(2_000_000, Some(2_500_000)).unwrap();
        assert_eq!(far.spin_until_ns, 2_030_000 + margin, "1 kHz: the margin");
        let near = a.plan(2_000_000, Some(2_050_000)).unwrap();
        assert_eq!(near.spin_until_ns, 2_050_000, "10 kHz: to the deadline");
        assert_eq!(near.due_ns, far.due_ns);
        // A deadline inside the margin is the wait's own bound, not the plan's.
        let past = a.plan(2_000_000, Some(2_030_000)).unwrap();
        assert_eq!(past.spin_until_ns, 2_030_000 + a.tight_margin_ns());
    }

    #[test]
    fn a_tight_deadline_keeps_the_wider_margin_of_the_high_quantile() {
        // One sample in 20 comes 20 us early: the p90 margin is the least,
        // the p99 one covers it.
        let a = taught(
            (0..2_000).map(|k| if k % 20 == 0 { 10_000 } else { 30_000 }),
            0,
        );
        assert!(a.margin_ns() < 10_000, "{}", a.margin_ns());
        assert!(a.tight_margin_ns() > 15_000, "{}", a.tight_margin_ns());
        let loose = a.plan(2_000_000, Some(2_500_000)).unwrap();
        let tight = a.plan(2_000_000, Some(2_080_000)).unwrap();
        assert_eq!(loose.due_ns - loose.wake_ns, a.margin_ns());
        assert_eq!(tight.due_ns - tight.wake_ns, a.tight_margin_ns());
        assert_eq!(a.plan(2_000_000, None), Some(loose), "no deadline: loose");
    }
}
