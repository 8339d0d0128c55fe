//! The samples the plant emulator and the controller exchange through
//! iceoryx2 shared memory: `#[repr(C)]`, plain arrays (no pointers, no
//! nalgebra types), a versioned `type_name` on each, sizes asserted at
//! compile time. iceoryx2's sample header carries no timestamp, so each
//! sample carries its own sequence number and CLOCK_MONOTONIC times.
//!
//! Arrays are sized for the largest model (NE = 8: 67 coordinates); a
//! sample says how many entries are in use. Bump the version in the type
//! name whenever a layout changes: a peer with another version is refused
//! at connection.

#![deny(missing_docs)]

pub mod record;

use iceoryx2::prelude::ZeroCopySend;
pub use record::{FIELDS, Field, Kind, PeriodRecord};

/// Generalized coordinates of the largest supported model (NE = 8).
pub const MAX_COORDS: usize = 67;

/// Layout version, part of every type name.
pub const LAYOUT_VERSION: u32 = 3;

/// [`PlantState::flags`]: the plant applies its own safe torque (no
/// controller, or it missed too many deadlines).
pub const PLANT_SAFE: u32 = 1;
/// [`PlantState::flags`]: a controller took over from safe mode; its
/// torque is being slewed in.
pub const PLANT_RESUMING: u32 = 2;
/// [`PlantState::flags`]: the trajectory was abandoned at a safe-mode
/// stop (set from then on): the controller holds [`PlantState::hold_q`].
pub const PLANT_STOPPED: u32 = 4;
/// [`PlantState::flags`]: the plant's run is over (its last sample, sent
/// after the loop, also when a signal ended it): the controller ends.
pub const PLANT_DONE: u32 = 8;

/// What the plant publishes at the release of period k.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("flexloop::PlantState::v3")]
pub struct PlantState {
    /// Period number k (0, 1, 2, ...).
    pub seq: u64,
    /// This plant run's identity (its start time, CLOCK_MONOTONIC ns): a
    /// restarted plant starts again at seq 0 under a new epoch.
    pub epoch: u64,
    /// Scheduled release time of period k, CLOCK_MONOTONIC ns.
    pub release_ns: u64,
    /// When this sample was published, CLOCK_MONOTONIC ns.
    pub publish_ns: u64,
    /// Simulated time k T, s.
    pub t: f64,
    /// Coordinates in use (3 + 8 NE).
    pub n_coords: u32,
    /// Plant status bits: [`PLANT_SAFE`], [`PLANT_RESUMING`],
    /// [`PLANT_STOPPED`], [`PLANT_DONE`] (0: normal).
    pub flags: u32,
    /// With [`PLANT_STOPPED`]: the joint angles, rad, a controller taking
    /// over is to hold (in safe mode where the arm is now; after a
    /// takeover, where it was then). docs/reliability.md.
    pub hold_q: [f64; 3],
    /// Generalized coordinates; the first `n_coords` are valid.
    pub q: [f64; MAX_COORDS],
    /// Their rates.
    pub qd: [f64; MAX_COORDS],
    /// End-point position, m.
    pub tip: [f64; 3],
    /// End-point velocity, m/s.
    pub tip_vel: [f64; 3],
}

/// What the controller publishes in answer to state k.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("flexloop::TorqueCommand::v3")]
pub struct TorqueCommand {
    /// The state's period number k this torque answers.
    pub seq: u64,
    /// The epoch of the plant whose state this answers.
    pub plant_epoch: u64,
    /// The state's publish time, copied back (for the round trip), ns.
    pub state_publish_ns: u64,
    /// When the controller received the state, CLOCK_MONOTONIC ns.
    pub receive_ns: u64,
    /// When the control law finished, ns.
    pub computed_ns: u64,
    /// When this sample was published, ns.
    pub publish_ns: u64,
    /// Joint torques, N m.
    pub torque: [f64; 3],
    /// Controller stage (1 tracking, 2 impedance).
    pub stage: u32,
    /// Controller step flags (flexloop_control::StepFlags).
    pub flags: u32,
    /// With the law on a board (`flexloop run --pil`), the link's hops,
    /// on the controller's clock (the board's times mapped to it:
    /// `flexloop_link::BoardClock`), ns; all 0 when the law is the
    /// host's, or the hops are not known (a state sent again). The
    /// controller began to write the state to the board.
    pub link_sent_ns: u64,
    /// The board had the whole state.
    pub board_received_ns: u64,
    /// The law's step on the board: a duration, ns.
    pub board_law_ns: u64,
    /// The board sent the torque.
    pub board_sent_ns: u64,
    /// The controller had the whole torque.
    pub link_received_ns: u64,
}

impl Default for PlantState {
    fn default() -> Self {
        Self {
            seq: 0,
            epoch: 0,
            release_ns: 0,
            publish_ns: 0,
            t: 0.0,
            n_coords: 0,
            flags: 0,
            hold_q: [0.0; 3],
            q: [0.0; MAX_COORDS],
            qd: [0.0; MAX_COORDS],
            tip: [0.0; 3],
            tip_vel: [0.0; 3],
        }
    }
}

impl Default for TorqueCommand {
    fn default() -> Self {
        Self {
            seq: 0,
            plant_epoch: 0,
            state_publish_ns: 0,
            receive_ns: 0,
            computed_ns: 0,
            publish_ns: 0,
            torque: [0.0; 3],
            stage: 1,
            flags: 0,
            link_sent_ns: 0,
            board_received_ns: 0,
            board_law_ns: 0,
            board_sent_ns: 0,
            link_received_ns: 0,
        }
    }
}

/// Flexible coordinates of the largest supported model (NE = 8).
pub const MAX_FLEX: usize = MAX_COORDS - 3;

/// [`RunEvent::source`]: the plant process.
pub const SOURCE_PLANT: u32 = 1;
/// [`RunEvent::source`]: the controller process.
pub const SOURCE_CONTROLLER: u32 = 2;

/// What a [`RunEvent`] announces.
pub mod event_kind {
    /// A piece of the run's configuration (JSON text, in order; the
    /// pieces of one process concatenated are one JSON document). Sent
    /// before the handshake.
    pub const CONFIG: u32 = 1;
    /// The plant's watchdog tripped: safe mode.
    pub const SAFE_MODE: u32 = 2;
    /// A controller answered in safe mode: it takes over.
    pub const RESUME: u32 = 3;
    /// The takeover's torque is fully slewed in: normal control.
    pub const RESUMED: u32 = 4;
    /// A torque missed its deadline (`value`: misses so far).
    pub const DEADLINE_MISS: u32 = 5;
    /// The handshake is over; the periodic loop starts.
    pub const STARTED: u32 = 6;
    /// The loop ended (`value`: periods run; `text`: why).
    pub const ENDED: u32 = 7;
    /// The controller saw a sequence gap (`value`: states skipped).
    pub const STATE_GAP: u32 = 8;
    /// The controller rejected an implausible state.
    pub const STATE_REJECTED: u32 = 9;
    /// The controller's stage changed (`value`: the new stage).
    pub const STAGE: u32 = 10;
    /// A new plant run (epoch) was picked up by the controller.
    pub const NEW_PLANT: u32 = 11;
}

/// Bytes of text a [`RunEvent`] carries.
pub const EVENT_TEXT: usize = 440;

/// Something a loop announces as it happens (mode changes, misses, the
/// configuration at start), for the recorder. Rare, fixed-size.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("flexloop::RunEvent::v1")]
pub struct RunEvent {
    /// This source's event number (0, 1, 2, ...): a gap is an event lost.
    pub seq: u64,
    /// The period it happened in.
    pub cycle: u64,
    /// When, CLOCK_MONOTONIC ns.
    pub time_ns: u64,
    /// Simulated time, s.
    pub t: f64,
    /// A number whose meaning depends on the kind.
    pub value: f64,
    /// [`SOURCE_PLANT`] or [`SOURCE_CONTROLLER`].
    pub source: u32,
    /// One of [`event_kind`].
    pub kind: u32,
    /// Bytes of `text` in use (UTF-8).
    pub text_len: u32,
    /// Unused, zero.
    pub reserved: u32,
    /// Text (a configuration piece, a reason).
    pub text: [u8; EVENT_TEXT],
}

impl RunEvent {
    /// An event without text.
    pub fn new(source: u32, kind: u32, cycle: u64, t: f64, value: f64) -> Self {
        Self {
            seq: 0,
            cycle,
            time_ns: 0,
            t,
            value,
            source,
            kind,
            text_len: 0,
            reserved: 0,
            text: [0; EVENT_TEXT],
        }
    }

    /// Sets the text to (the first [`EVENT_TEXT`] bytes of) `s`, cut at a
    /// character boundary; returns how many bytes were taken.
    pub fn set_text(&mut self, s: &str) -> usize {
        let mut n = s.len().min(EVENT_TEXT);
        while !s.is_char_boundary(n) {
            n -= 1;
        }
        self.text[..n].copy_from_slice(&s.as_bytes()[..n]);
        self.text_len = n as u32;
        n
    }

    /// The text in use (empty if it is not UTF-8).
    pub fn text(&self) -> &str {
        let n = (self.text_len as usize).min(EVENT_TEXT);
        core::str::from_utf8(&self.text[..n]).unwrap_or("")
    }
}

// The wire layout: any change must bump the type names' version. The
// sizes, and every shared field's offset (so that a reorder that keeps the
// size fails to compile too).
macro_rules! pin_offsets {
    ($t:ty { $($field:ident @ $offset:expr),* $(,)? }) => {
        $(const _: () = assert!(
            core::mem::offset_of!($t, $field) == $offset,
            concat!("the layout of ", stringify!($t), "::", stringify!($field),
                " changed: bump LAYOUT_VERSION and the type names, then these offsets")
        );)*
    };
}
pin_offsets!(PlantState {
    seq @ 0, epoch @ 8, release_ns @ 16, publish_ns @ 24, t @ 32,
    n_coords @ 40, flags @ 44, hold_q @ 48, q @ 72, qd @ 608, tip @ 1144,
    tip_vel @ 1168,
});
pin_offsets!(TorqueCommand {
    seq @ 0, plant_epoch @ 8, state_publish_ns @ 16, receive_ns @ 24,
    computed_ns @ 32, publish_ns @ 40, torque @ 48, stage @ 72, flags @ 76,
    link_sent_ns @ 80, board_received_ns @ 88, board_law_ns @ 96,
    board_sent_ns @ 104, link_received_ns @ 112,
});
pin_offsets!(RunEvent {
    seq @ 0, cycle @ 8, time_ns @ 16, t @ 24, value @ 32, source @ 40,
    kind @ 44, text_len @ 48, reserved @ 52, text @ 56,
});
pin_offsets!(PeriodRecord {
    t @ 0, q @ 8, qd @ 32, qf @ 56, qfd @ 568, tip @ 1080, tip_vel @ 1104,
    tip_des @ 1128, tip_vel_des @ 1152, q_des @ 1176, qd_des @ 1200,
    torque @ 1224, stage @ 1248, plant_mode @ 1252, link2_tip_v @ 1256,
    link2_tip_v_rate @ 1264, link3_tip_slope @ 1272,
    link3_tip_slope_rate @ 1280, seq @ 1288, epoch @ 1296,
    release_ns @ 1304, state_publish_ns @ 1312, wakeup_ns @ 1320,
    round_trip_ns @ 1328, integration_ns @ 1336, missed @ 1344,
    n_flex @ 1348,
});
const _: () =
    assert!(core::mem::size_of::<PlantState>() == 8 * 5 + 4 * 2 + 8 * (2 * MAX_COORDS + 9));
const _: () = assert!(core::mem::size_of::<TorqueCommand>() == 8 * 6 + 8 * 3 + 4 * 2 + 8 * 5);
const _: () = assert!(core::mem::align_of::<PlantState>() == 8);
const _: () =
    assert!(core::mem::size_of::<PeriodRecord>() == 8 * 12 + 4 * 4 + 8 * (9 * 3 + 2 * MAX_FLEX));
const _: () = assert!(core::mem::size_of::<RunEvent>() == 8 * 5 + 4 * 4 + EVENT_TEXT);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_names_carry_the_layout_version() {
        let v = format!("::v{LAYOUT_VERSION}");
        // SAFETY-free use: type_name is a plain accessor the derive generates.
        #[allow(unsafe_code)]
        let (a, b) = unsafe { (PlantState::type_name(), TorqueCommand::type_name()) };
        assert!(a.ends_with(&v) && b.ends_with(&v), "{a} {b}");
        #[allow(unsafe_code)]
        let (c, d) = unsafe { (PeriodRecord::type_name(), RunEvent::type_name()) };
        assert!(c.ends_with("::v2") && d.ends_with("::v1"), "{c} {d}");
    }

    #[test]
    fn event_text_is_cut_at_a_character_boundary() {
        let mut e = RunEvent::new(SOURCE_PLANT, event_kind::CONFIG, 0, 0.0, 0.0);
        let long = "é".repeat(EVENT_TEXT);
        let n = e.set_text(&long);
        assert!(n <= EVENT_TEXT && n.is_multiple_of(2));
        assert_eq!(e.text(), &long[..n]);
    }
}
