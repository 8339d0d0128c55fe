//! Helpers shared by the integration tests.

#![allow(dead_code)]

use std::sync::atomic::{AtomicU32, Ordering};

use flexloop_ipc::monotonic_ns;
use flexloop_msgs::{PlantState, TorqueCommand};

/// An instance name no other test (in this or another process) uses.
pub fn unique_instance(tag: &str) -> String {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    format!("t{}-{tag}-{n}", std::process::id())
}

/// A generous guard against hangs; no test asserts on time.
pub const GUARD_NS: u64 = 10_000_000_000;

/// `monotonic_ns() + GUARD_NS`.
pub fn guard() -> Option<u64> {
    Some(monotonic_ns() + GUARD_NS)
}

/// A state with recognisable content.
pub fn state(seq: u64) -> PlantState {
    let mut s = PlantState {
        seq,
        release_ns: 10 + seq,
        publish_ns: monotonic_ns(),
        t: seq as f64 * 1e-3,
        n_coords: 3,
        ..PlantState::default()
    };
    s.q[0] = seq as f64;
    s.qd[2] = -(seq as f64);
    s.tip = [1.0, 2.0, seq as f64];
    s
}

/// The torque answering `s`.
pub fn torque(s: &PlantState) -> TorqueCommand {
    TorqueCommand {
        seq: s.seq,
        state_publish_ns: s.publish_ns,
        receive_ns: monotonic_ns(),
        torque: [s.seq as f64, 0.5, -0.5],
        ..TorqueCommand::default()
    }
}

/// A torque for `seq` with nothing else set.
pub fn torque_for(seq: u64) -> TorqueCommand {
    TorqueCommand {
        seq,
        ..TorqueCommand::default()
    }
}

/// What the plant awaits for state `seq` of epoch 0 (the tests' epoch),
/// with no torque accepted before.
pub fn want(seq: u64) -> flexloop_ipc::AwaitedTorque {
    flexloop_ipc::AwaitedTorque {
        seq,
        epoch: 0,
        last_accepted: None,
    }
}
