//! What each loop hands back when it ends: its histograms, counters and
//! events (the records went to a [`crate::RecordSink`] as they came). The application writes them out (JSON, CSV,
//! .hgrm, plots); nothing here formats or writes anything.

use crate::safety::{GuardCounts, Transition};
use flexloop_rt::{AllocProbe, LatencyHistogram, RtReport};
use serde::Serialize;

/// Something that happened to the loop, at period `cycle`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Event {
    /// The period.
    pub cycle: u64,
    /// Its simulated time, s.
    pub t: f64,
    /// What happened.
    pub kind: Transition,
}

/// Events kept per run; later ones are counted, not kept (the buffer is
/// allocated before the loop).
pub const MAX_EVENTS: usize = 256;

/// The plant's counters, as written to plant.json.
#[derive(Debug, Clone, Default, Serialize)]
pub struct PlantCounters {
    /// Periods whose torque missed the deadline.
    pub deadline_misses: u64,
    /// Late torques for older periods, discarded.
    pub stale_samples: u64,
    /// Repeats of an accepted torque, discarded.
    pub repeated_samples: u64,
    /// Torques for future periods or another plant run, discarded.
    pub out_of_order_samples: u64,
    /// Rejected and limited torques, safe mode and takeovers.
    #[serde(flatten)]
    pub guard: GuardCounts,
    /// The last period a torque was accepted for.
    pub last_accepted_cycle: Option<u64>,
    /// Faults injected here: dropped, delayed, corrupted states, stalls.
    pub injected: [u64; 4],
    /// Events beyond [`MAX_EVENTS`], not kept.
    pub events_dropped: u64,
}

/// The allocations a loop made after its handshake period (0 expected),
/// charged to the section of the loop body where they happened.
#[derive(Debug, Clone, Default, Serialize)]
pub struct LoopAllocations {
    /// All of them.
    pub total: u64,
    /// Per section of the loop body, in the body's order.
    pub by_section: Vec<(&'static str, u64)>,
    /// The cycle and section of the first one, if any.
    pub first: Option<(u64, &'static str)>,
}

impl LoopAllocations {
    /// What `probe` counted (after the loop: this allocates).
    pub fn of<const S: usize>(probe: &AllocProbe<S>) -> Self {
        Self {
            total: probe.total(),
            by_section: probe.by_section().collect(),
            first: probe.first(),
        }
    }
}

/// What the plant process measured and recorded.
#[derive(Debug)]
pub struct PlantOutput {
    /// Periods run (each record went to the run's [`crate::RecordSink`]).
    pub periods: usize,
    /// Wake-up latency against the scheduled release (coordinated-omission
    /// corrected), state-publish to torque-receive round trip, and
    /// integration time of one period.
    pub histograms: [LatencyHistogram; 3],
    /// Misses, rejections, safe mode.
    pub counters: PlantCounters,
    /// Safe-mode entries and resumes, in order.
    pub events: Vec<Event>,
    /// Periods the timer skipped after overruns.
    pub skipped_periods: u64,
    /// Allocations made inside the loop (counting allocator; 0 expected).
    pub allocations: LoopAllocations,
    /// What the real-time setup got.
    pub rt: RtReport,
    /// A SIGINT or SIGTERM ended the run before its last period.
    pub stopped_early: bool,
    /// What the torque waits learned and came to (a timed wait's margin).
    pub wait: flexloop_ipc::Anticipation,
    /// What the release timer's lead learned and came to (a timed wait's
    /// loop only).
    pub release_lead: Option<flexloop_rt::Lead>,
}

/// Why the controller's loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerEnd {
    /// It answered the plant's last period.
    Finished,
    /// No state came for the liveness time.
    PlantGone,
    /// SIGINT or SIGTERM.
    Stopped,
}

/// The controller's counters, as written to controller.json.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ControllerCounters {
    /// States answered with a torque.
    pub answered: u64,
    /// States skipped: sequence numbers never seen (a late controller or
    /// a dropped state).
    pub gaps: u64,
    /// Repeats of the last state, discarded.
    pub repeated_samples: u64,
    /// States older than the last one, discarded.
    pub out_of_order_samples: u64,
    /// States refused, not answered (all kinds; by kind in `refused`).
    pub rejected_states: u64,
    /// States refused by kind ([`crate::judge::Refusal`]).
    pub refused: crate::judge::Refused,
    /// Plant runs (epochs) served; more than 1 after a plant restart.
    pub plants_seen: u64,
    /// The last state received: (plant epoch, period, simulated time s).
    pub last_state: Option<(u64, u64, f64)>,
    /// Faults injected here: dropped, delayed, corrupted torques, stalls.
    pub injected: [u64; 4],
}

/// What the controller process measured.
#[derive(Debug)]
pub struct ControllerOutput {
    /// State latency (plant publish to controller receive), control law
    /// time, and controller total (receive to torque publish); with the
    /// law on a board, then the link's hops
    /// ([`crate::LINK_HOPS`]).
    pub histograms: Vec<LatencyHistogram>,
    /// Answers, gaps, rejections.
    pub counters: ControllerCounters,
    /// Why the loop ended.
    pub ended: ControllerEnd,
    /// Allocations made inside the loop (0 expected).
    pub allocations: LoopAllocations,
    /// What the real-time setup got.
    pub rt: RtReport,
    /// What the state waits learned and came to (a timed wait's margin).
    pub wait: flexloop_ipc::Anticipation,
}
