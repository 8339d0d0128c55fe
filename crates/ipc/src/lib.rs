#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

mod error;
mod pooled;
mod ports;
mod recorder;
mod sys;
mod wake;

use std::sync::{Once, OnceLock};

use iceoryx2::config::Config;
use iceoryx2::node::{NodeCleanupFailure, NodeListFailure};
use iceoryx2::prelude::{CallbackProgression, FilePath, LogLevel, Node, NodeState, SemanticString};

pub use error::{IpcError, Role};
pub use pooled::{Pooled, PooledIpc};
pub use ports::{
    AwaitedTorque, ControllerPorts, EventPublisher, MAX_INSTANCE_LEN, PlantPorts, RECORDER_BUFFER,
    StateWait, TorqueWait, wait_on_fd, wait_on_listener,
};
pub use recorder::{EVENT_BUFFER, Recorded, RecorderPorts};

/// The quality of service every flexloop service is built with (latest
/// value: history 0, a buffer of 1 with safe overflow), for tools that
/// build services of their own to compare against, such as the raw
/// ping-pong of `flexloop bench`.
pub mod qos {
    pub use crate::ports::{
        EVENT_ID_MAX, HISTORY, MAX_LISTENERS, MAX_NODES, MAX_NOTIFIERS, MAX_PUBLISHERS,
        MAX_SUBSCRIBERS, PUBLISHER_LOANS, SUBSCRIBER_BORROWED, SUBSCRIBER_BUFFER,
    };
}
pub use wake::{ParseWakeStrategyError, WakeStrategy};

/// CLOCK_MONOTONIC now, in nanoseconds (`clock_gettime`, no allocation).
/// The time base of every `deadline_ns` and of the time stamps in the
/// samples.
pub fn monotonic_ns() -> u64 {
    sys::monotonic_ns()
}

/// The iceoryx2 configuration both processes use: iceoryx2's built-in
/// defaults, built in code. No `iceoryx2.toml` is looked up, so iceoryx2
/// prints no "no config file" warning and a stray config file cannot make
/// the two processes disagree.
pub fn iceoryx2_config() -> &'static Config {
    static CONFIG: OnceLock<Config> = OnceLock::new();
    CONFIG.get_or_init(Config::default)
}

/// Sets iceoryx2 up for a quiet start, once per process; `create` and
/// [`cleanup_stale_nodes`] call it, call it yourself before using iceoryx2
/// directly.
///
/// * Lowers iceoryx2's log level to `Error` (or sets what `IOX2_LOG_LEVEL`
///   says, if set), so that iceoryx2 never logs from the real-time path.
///   Call `iceoryx2::prelude::set_log_level` afterwards to override.
/// * Sets iceoryx2's *global* configuration to its defaults from an empty
///   file (`/dev/null`), unless it was set up already. The ports use
///   [`iceoryx2_config`], but iceoryx2 falls back to the global
///   configuration when it cleans up a dead node whose details are gone,
///   and loading that one looks for `iceoryx2.toml` files and warns when
///   there is none.
pub fn quiet_iceoryx2_logs() {
    static INIT: Once = Once::new();
    INIT.call_once(|| {
        iceoryx2::prelude::set_log_level_from_env_or(LogLevel::Error);
        if let Ok(empty) = FilePath::new(b"/dev/null") {
            // An empty TOML file is the default configuration. A failure
            // only means the global config stays lazy: ours is unaffected.
            let _ = Config::setup_global_config_from_file(&empty);
        }
    });
}

/// Removes the shared-memory resources of dead iceoryx2 nodes (processes
/// killed with SIGKILL, or that crashed), so that their publisher slots
/// are free again; returns how many nodes were cleaned.
///
/// Creating ports also cleans dead nodes on the way (iceoryx2's
/// `cleanup_dead_nodes_on_creation`), so this is for tools and explicit
/// resets. Every dead node under flexloop's iceoryx2 configuration is
/// removed, not only flexloop's. Nodes that cannot be cleaned (another
/// user's, another iceoryx2 version's, one being cleaned by another process
/// right now, or one left half-removed by a process killed while it was
/// removing itself) are skipped; [`cleanup_stale_nodes_report`] counts
/// them.
pub fn cleanup_stale_nodes() -> Result<usize, IpcError> {
    cleanup_stale_nodes_report().map(|r| r.cleaned)
}

/// What [`cleanup_stale_nodes_report`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CleanupReport {
    /// Dead nodes whose resources were removed.
    pub cleaned: usize,
    /// Dead nodes whose resources could not be removed from this process.
    pub failed: usize,
}

/// [`cleanup_stale_nodes`], also counting the dead nodes it could not
/// remove.
pub fn cleanup_stale_nodes_report() -> Result<CleanupReport, IpcError> {
    quiet_iceoryx2_logs();
    let mut report = CleanupReport::default();
    let mut interrupted = false;
    Node::<ports::Svc>::list(iceoryx2_config(), |state| {
        if let NodeState::Dead(view) = state {
            match view.try_remove_stale_resources() {
                Ok(()) => report.cleaned += 1,
                // Someone else did it or is doing it.
                Err(
                    NodeCleanupFailure::ResourcesAlreadyCleanedUp
                    | NodeCleanupFailure::AnotherInstanceIsCleaningUpTheNode,
                ) => {}
                Err(NodeCleanupFailure::Interrupt) => {
                    interrupted = true;
                    return CallbackProgression::Stop;
                }
                Err(
                    NodeCleanupFailure::InsufficientPermissions
                    | NodeCleanupFailure::VersionMismatch
                    | NodeCleanupFailure::InternalError,
                ) => report.failed += 1,
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| IpcError::Cleanup {
        reason: match e {
            NodeListFailure::InsufficientPermissions => {
                "insufficient permissions to list the nodes"
            }
            NodeListFailure::Interrupt => "interrupted by a signal while listing the nodes",
            NodeListFailure::InternalError => "internal iceoryx2 failure while listing the nodes",
        },
    })?;
    if interrupted {
        return Err(IpcError::Cleanup {
            reason: "interrupted by a signal while removing a dead node",
        });
    }
    Ok(report)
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
