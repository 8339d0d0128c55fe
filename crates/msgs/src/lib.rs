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

use iceoryx2::prelude::ZeroCopySend;

/// Generalized coordinates of the largest supported model (NE = 8).
pub const MAX_COORDS: usize = 67;

/// Layout version, part of every type name.
pub const LAYOUT_VERSION: u32 = 2;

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
#[type_name("flexloop::PlantState::v2")]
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
#[type_name("flexloop::TorqueCommand::v2")]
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
        }
    }
}

// The wire layout: any change must bump the type names' version.
const _: () =
    assert!(core::mem::size_of::<PlantState>() == 8 * 5 + 4 * 2 + 8 * (2 * MAX_COORDS + 9));
const _: () = assert!(core::mem::size_of::<TorqueCommand>() == 8 * 6 + 8 * 3 + 4 * 2);
const _: () = assert!(core::mem::align_of::<PlantState>() == 8);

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
    }
}
