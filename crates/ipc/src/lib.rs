#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

mod controller;
mod error;
mod event;
mod io;
mod node;
mod plant;
mod pooled;
mod recorder;
pub mod runtime_dir;
mod service;
mod sys;
pub mod timed;
mod wake;

pub use controller::{ControllerPorts, StateWait};
pub use error::{IpcError, Role};
pub use event::EventPublisher;
pub use node::{
    CleanupReport, cleanup_stale_nodes, cleanup_stale_nodes_report, iceoryx2_config,
    quiet_iceoryx2_logs,
};
pub use plant::{AwaitedTorque, PlantPorts, TorqueWait};
pub use pooled::{Pooled, PooledIpc};
pub use recorder::{Recorded, RecorderPorts};
pub use service::{
    EVENT_BUFFER, MAX_INSTANCE_LEN, RECORDER_BUFFER, event_service_builder, pubsub_service_builder,
};
pub use timed::{
    Anticipation, Plan, Wait, WakeCounts, Wakeup, Woke, release_timer, wait_as,
    wait_on_listener_as, wait_planned,
};
pub use wake::{ParseWakeStrategyError, WakeStrategy, wait_on_fd, wait_on_listener};

/// The quality of service every flexloop service is built with (latest
/// value: history 0, a buffer of 1 with safe overflow), for tools that
/// build services of their own to compare against, such as the raw
/// ping-pong of `flexloop bench` (which builds them with
/// [`pubsub_service_builder`] and [`event_service_builder`]).
pub mod qos {
    pub use crate::service::{
        EVENT_ID_MAX, HISTORY, MAX_LISTENERS, MAX_NODES, MAX_NOTIFIERS, MAX_PUBLISHERS,
        MAX_SUBSCRIBERS, PUBLISHER_LOANS, SUBSCRIBER_BORROWED, SUBSCRIBER_BUFFER,
    };
}

/// CLOCK_MONOTONIC now, in nanoseconds (`clock_gettime`, no allocation).
/// The time base of every `deadline_ns` and of the time stamps in the
/// samples.
pub fn monotonic_ns() -> u64 {
    sys::monotonic_ns()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_clock_moves_forward() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(a > 0 && b >= a);
    }
}
