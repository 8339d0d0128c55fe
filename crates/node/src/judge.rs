//! [`StateJudge`]: whether a state the controller received may count.
//!
//! A state moves the controller's bookkeeping (the plant run it serves,
//! the last sequence number, the end of the run) only once it has passed
//! every check: a corrupt or foreign sample is refused and counted, and
//! the next genuine state is served as if it had never come. The checks
//! are what a real plant cannot break:
//! - its values are plausible and its size is the run's
//!   ([`state_is_plausible`]);
//! - its times are clock readings of the past, in order: the epoch (the
//!   plant's start) is not after now, nor after its own publish time;
//! - its simulated time is its period number times the period, as the
//!   plant computes it;
//! - within a plant run, the period number moves on by no more than the
//!   time since the last accepted state allows (twice the periods in it,
//!   plus [`JUMP_SLACK`]);
//! - a new plant run has a later epoch than the last state of the run
//!   served so far was published at (the old plant was gone when it
//!   started), and shows itself with its handshake, period 0, unless the
//!   old one has been declared gone;
//! - the end of the run (`PLANT_DONE`) is taken only from the run served.
//!
//! No arithmetic here can overflow: every sum saturates.
//!
//! ```
//! use flexloop_msgs::PlantState;
//! use flexloop_node::judge::{Refusal, StateJudge, Verdict};
//!
//! let mut judge = StateJudge::new(1e-3, 3);
//! let st = |seq: u64| PlantState {
//!     seq,
//!     epoch: 1_000,
//!     publish_ns: 2_000 + seq * 1_000_000,
//!     t: seq as f64 * 1e-3,
//!     n_coords: 3,
//!     ..PlantState::default()
//! };
//! assert_eq!(judge.judge(&st(0), 3_000, false), Verdict::NewPlant);
//! judge.book(&st(0), 3_000);
//! // A corrupt period number far ahead is refused and changes nothing.
//! let mut bad = st(1);
//! bad.seq = 1 << 40;
//! assert_eq!(judge.judge(&bad, 1_003_000, false), Verdict::Refused(Refusal::Time));
//! assert_eq!(judge.last(), Some((1_000, 0)));
//! assert_eq!(judge.judge(&st(1), 1_003_000, false), Verdict::Same { gap: 0 });
//! ```

use crate::task::state_is_plausible;
use flexloop_msgs::{PLANT_DONE, PlantState};
use serde::Serialize;

/// Periods a plant run's number may run ahead of the time since the last
/// accepted state, beyond twice the periods in that time: the plant's
/// release jitter and the controller's own wake-up, with room to spare.
pub const JUMP_SLACK: u64 = 16;

/// What a received state comes to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The next state of the plant run served; `gap` periods were never
    /// seen since the last.
    Same {
        /// Periods skipped.
        gap: u64,
    },
    /// The first state of a plant run not served before (the first of
    /// all, or a restarted plant).
    NewPlant,
    /// The plant run served says it is over.
    Done,
    /// Not to be counted.
    Refused(Refusal),
}

/// Why a state was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// A value not finite or out of physical range.
    Implausible,
    /// Not the run's number of coordinates (another `plant.elements`).
    Coordinates,
    /// A clock reading from the future, or a publish time before its
    /// plant's start.
    Clock,
    /// Its simulated time is not its period number times the period.
    Time,
    /// Not after the last state of its run (a repeat, or out of order).
    Stale,
    /// Further ahead than the time since the last state allows.
    Jump,
    /// A plant run older than the one served.
    OldEpoch,
    /// Another plant run while the one served is alive, not at its
    /// handshake, or started before that run's last state was published.
    UnannouncedEpoch,
    /// The end of a plant run other than the one served.
    ForeignDone,
}

impl Refusal {
    /// 1, 2, ...: the value of the `state_rejected` event.
    pub fn code(self) -> u32 {
        self as u32 + 1
    }
}

/// Refused states by [`Refusal`], as written to controller.json.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Refused {
    /// [`Refusal::Implausible`].
    pub implausible: u64,
    /// [`Refusal::Coordinates`].
    pub coordinates: u64,
    /// [`Refusal::Clock`].
    pub clock: u64,
    /// [`Refusal::Time`].
    pub time: u64,
    /// [`Refusal::Stale`].
    pub stale: u64,
    /// [`Refusal::Jump`].
    pub jump: u64,
    /// [`Refusal::OldEpoch`].
    pub old_epoch: u64,
    /// [`Refusal::UnannouncedEpoch`].
    pub unannounced_epoch: u64,
    /// [`Refusal::ForeignDone`].
    pub foreign_done: u64,
}

impl Refused {
    /// Counts one `r`.
    pub fn count(&mut self, r: Refusal) {
        let n = match r {
            Refusal::Implausible => &mut self.implausible,
            Refusal::Coordinates => &mut self.coordinates,
            Refusal::Clock => &mut self.clock,
            Refusal::Time => &mut self.time,
            Refusal::Stale => &mut self.stale,
            Refusal::Jump => &mut self.jump,
            Refusal::OldEpoch => &mut self.old_epoch,
            Refusal::UnannouncedEpoch => &mut self.unannounced_epoch,
            Refusal::ForeignDone => &mut self.foreign_done,
        };
        *n = n.saturating_add(1);
    }
}

/// The plant run served: its epoch, the last accepted state's period
/// number and publish time, and when it was received.
#[derive(Debug, Clone, Copy)]
struct Served {
    epoch: u64,
    seq: u64,
    publish_ns: u64,
    received_ns: u64,
}

/// Judges received states against the run's period and size and the
/// plant run served so far; see the [module](self).
#[derive(Debug, Clone)]
pub struct StateJudge {
    period_s: f64,
    period_ns: u64,
    coords: usize,
    served: Option<Served>,
}

impl StateJudge {
    /// For a run of period `period_s` whose plant sends `coords`
    /// coordinates.
    pub fn new(period_s: f64, coords: usize) -> Self {
        // At least 1 ns: the run's validation bounds the period well above.
        let period_ns = ((period_s * 1e9).round() as u64).max(1);
        Self {
            period_s,
            period_ns,
            coords,
            served: None,
        }
    }

    /// The plant run served and its last accepted period: (epoch, seq).
    pub fn last(&self) -> Option<(u64, u64)> {
        self.served.map(|s| (s.epoch, s.seq))
    }

    /// What `st`, received at `now_ns` (CLOCK_MONOTONIC), comes to. `gone`:
    /// the run served has been declared gone (no state for the liveness
    /// time), so another may start anywhere. Changes nothing: a state
    /// that counts is then [`StateJudge::book`]ed.
    pub fn judge(&self, st: &PlantState, now_ns: u64, gone: bool) -> Verdict {
        if st.n_coords as usize != self.coords {
            return Verdict::Refused(Refusal::Coordinates);
        }
        if !state_is_plausible(st, self.coords) {
            return Verdict::Refused(Refusal::Implausible);
        }
        if st.epoch > now_ns || st.publish_ns > now_ns || st.publish_ns < st.epoch {
            return Verdict::Refused(Refusal::Clock);
        }
        // Exactly as the plant computes it (`k as f64 * period`).
        if st.t != st.seq as f64 * self.period_s {
            return Verdict::Refused(Refusal::Time);
        }
        let done = st.flags & PLANT_DONE != 0;
        let Some(s) = self.served else {
            return if done {
                Verdict::Refused(Refusal::ForeignDone)
            } else {
                Verdict::NewPlant
            };
        };
        if st.epoch == s.epoch {
            if st.seq <= s.seq {
                return Verdict::Refused(Refusal::Stale);
            }
            let periods = now_ns.saturating_sub(s.received_ns) / self.period_ns;
            let allowed = periods
                .saturating_mul(2)
                .saturating_add(JUMP_SLACK)
                .saturating_add(1);
            let ahead = st.seq - s.seq;
            if ahead > allowed {
                return Verdict::Refused(Refusal::Jump);
            }
            return if done {
                Verdict::Done
            } else {
                Verdict::Same { gap: ahead - 1 }
            };
        }
        if st.epoch < s.epoch {
            return Verdict::Refused(Refusal::OldEpoch);
        }
        if done {
            return Verdict::Refused(Refusal::ForeignDone);
        }
        if st.epoch <= s.publish_ns || (st.seq != 0 && !gone) {
            return Verdict::Refused(Refusal::UnannouncedEpoch);
        }
        Verdict::NewPlant
    }

    /// Takes `st`, received at `now_ns`, as the last state of the run
    /// served (after a [`Verdict::Same`] or [`Verdict::NewPlant`]).
    pub fn book(&mut self, st: &PlantState, now_ns: u64) {
        self.served = Some(Served {
            epoch: st.epoch,
            seq: st.seq,
            publish_ns: st.publish_ns,
            received_ns: now_ns,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: f64 = 1e-3;
    const MS: u64 = 1_000_000;

    /// State `seq` of the plant run started at `epoch` ns, published on
    /// its period grid.
    fn st(epoch: u64, seq: u64) -> PlantState {
        PlantState {
            seq,
            epoch,
            publish_ns: (epoch + 1).saturating_add(seq.saturating_mul(MS)),
            t: seq as f64 * T,
            n_coords: 3,
            ..PlantState::default()
        }
    }

    /// A judge serving plant run `epoch` up to state 100, received at
    /// its publish time; returns that time.
    fn serving(epoch: u64) -> (StateJudge, u64) {
        let mut j = StateJudge::new(T, 3);
        let s = st(epoch, 100);
        assert_eq!(j.judge(&s, s.publish_ns, false), Verdict::NewPlant);
        j.book(&s, s.publish_ns);
        (j, s.publish_ns)
    }

    #[test]
    fn the_next_states_of_the_run_count_with_their_gaps() {
        let (j, now) = serving(1_000);
        assert_eq!(
            j.judge(&st(1_000, 101), now + MS, false),
            Verdict::Same { gap: 0 }
        );
        // Five periods later, four skipped.
        assert_eq!(
            j.judge(&st(1_000, 105), now + 5 * MS, false),
            Verdict::Same { gap: 4 }
        );
        // After a 10 s stall of the controller, 10,000 periods on.
        assert_eq!(
            j.judge(&st(1_000, 10_100), now + 10_000 * MS, false),
            Verdict::Same { gap: 9_999 }
        );
    }

    #[test]
    fn a_state_the_time_since_the_last_does_not_allow_is_refused() {
        let (j, now) = serving(1_000);
        // A huge period number with a time that matches it: the jump.
        let mut s = st(1_000, 1 << 40);
        s.publish_ns = now;
        assert_eq!(
            j.judge(&s, now + MS, false),
            Verdict::Refused(Refusal::Jump)
        );
        // u64::MAX: no overflow anywhere.
        let mut s = st(1_000, u64::MAX);
        s.publish_ns = now;
        assert_eq!(
            j.judge(&s, now + MS, false),
            Verdict::Refused(Refusal::Jump)
        );
        // Just inside: 2 periods of time, 2 * 2 + 16 + 1 ahead.
        let at = now + 2 * MS;
        let published = |seq| PlantState {
            publish_ns: at,
            ..st(1_000, seq)
        };
        assert_eq!(
            j.judge(&published(121), at, false),
            Verdict::Same { gap: 20 }
        );
        assert_eq!(
            j.judge(&published(122), at, false),
            Verdict::Refused(Refusal::Jump)
        );
    }

    #[test]
    fn a_corrupt_field_is_refused_by_its_own_check() {
        let (j, now) = serving(1_000);
        let at = now + MS;
        let mut s = st(1_000, 101);
        s.seq = 1 << 40; // t no longer matches
        assert_eq!(j.judge(&s, at, false), Verdict::Refused(Refusal::Time));
        let mut s = st(1_000, 101);
        s.q[0] = f64::NAN;
        assert_eq!(
            j.judge(&s, at, false),
            Verdict::Refused(Refusal::Implausible)
        );
        let mut s = st(1_000, 101);
        s.n_coords = 67;
        assert_eq!(
            j.judge(&s, at, false),
            Verdict::Refused(Refusal::Coordinates)
        );
        let mut s = st(1_000, 101);
        s.publish_ns = at + 1;
        assert_eq!(j.judge(&s, at, false), Verdict::Refused(Refusal::Clock));
        let mut s = st(1_000, 101);
        s.epoch = s.publish_ns + 1;
        assert_eq!(
            j.judge(&s, u64::MAX, false),
            Verdict::Refused(Refusal::Clock)
        );
        assert_eq!(
            j.judge(&st(1_000, 100), at, false),
            Verdict::Refused(Refusal::Stale)
        );
    }

    #[test]
    fn an_older_run_is_refused_and_a_newer_one_only_at_its_handshake_or_once_ours_is_gone() {
        let (j, now) = serving(1_000_000_000);
        let later = now + 5 * MS;
        // An older epoch, even at its handshake.
        assert_eq!(
            j.judge(&st(999, 0), later, false),
            Verdict::Refused(Refusal::OldEpoch)
        );
        // A newer one mid-run while ours is alive.
        assert_eq!(
            j.judge(&st(now + MS, 3), later, false),
            Verdict::Refused(Refusal::UnannouncedEpoch)
        );
        // Started before our last state was published: not a restart.
        assert_eq!(
            j.judge(&st(now - 1, 0), later, false),
            Verdict::Refused(Refusal::UnannouncedEpoch)
        );
        // A restart: after our last state, at its handshake.
        assert_eq!(j.judge(&st(now + MS, 0), later, false), Verdict::NewPlant);
        // Once ours is gone, a newer run anywhere.
        assert_eq!(j.judge(&st(now + MS, 3), later, true), Verdict::NewPlant);
    }

    #[test]
    fn the_end_is_taken_only_from_the_run_served() {
        let (j, now) = serving(1_000_000_000);
        let done = |mut s: PlantState| {
            s.flags |= PLANT_DONE;
            s
        };
        let at = now + MS;
        assert_eq!(
            j.judge(&done(st(1_000_000_000, 101)), at, false),
            Verdict::Done
        );
        assert_eq!(
            j.judge(&done(st(999, 101)), at, false),
            Verdict::Refused(Refusal::OldEpoch)
        );
        assert_eq!(
            j.judge(&done(st(now + 1, 0)), at, true),
            Verdict::Refused(Refusal::ForeignDone)
        );
        let mut far = done(st(1_000_000_000, 1 << 40));
        far.publish_ns = now;
        assert_eq!(j.judge(&far, at, false), Verdict::Refused(Refusal::Jump));
        // Before any run is served, an end is nobody's.
        let fresh = StateJudge::new(T, 3);
        assert_eq!(
            fresh.judge(&done(st(5, 0)), 10 * MS, false),
            Verdict::Refused(Refusal::ForeignDone)
        );
    }
}
