//! The iceoryx2 node of a process: the configuration it runs under, a
//! quiet start, creating it, and cleaning up after dead nodes.

use std::sync::{Once, OnceLock};

use iceoryx2::config::Config;
use iceoryx2::node::{NodeCleanupFailure, NodeListFailure};
use iceoryx2::prelude::{
    CallbackProgression, FilePath, LogLevel, Node, NodeBuilder, NodeName, NodeState,
    SemanticString, SignalHandlingMode,
};

use crate::error::{IpcError, Role};
use crate::pooled::Svc;

/// The iceoryx2 configuration every flexloop process uses: iceoryx2's
/// built-in defaults, built in code, with its root in this user's private
/// runtime directory and the user's id in its files' prefix
/// ([`crate::runtime_dir`]). No `iceoryx2.toml` is looked up, so iceoryx2
/// prints no "no config file" warning and a stray config file cannot make
/// the processes disagree.
///
/// # Errors
/// [`IpcError::RuntimeDir`]: the runtime directory cannot be made, or is
/// not this user's alone (the same answer on every call).
pub fn iceoryx2_config() -> Result<&'static Config, IpcError> {
    static CONFIG: OnceLock<Result<Config, String>> = OnceLock::new();
    CONFIG
        .get_or_init(build_config)
        .as_ref()
        .map_err(|reason| IpcError::RuntimeDir {
            reason: reason.clone(),
        })
}

fn build_config() -> Result<Config, String> {
    let base = crate::runtime_dir::runtime_dir()?;
    let mut root = base.join("iceoryx2").into_os_string().into_encoded_bytes();
    root.push(b'/');
    let root = iceoryx2::prelude::Path::new(&root).map_err(|e| {
        format!(
            "the runtime directory {} is too long a path for iceoryx2 ({e:?})",
            base.display()
        )
    })?;
    let prefix = crate::runtime_dir::file_prefix();
    let prefix = iceoryx2::prelude::FileName::new(prefix.as_bytes())
        .map_err(|e| format!("cannot name iceoryx2's files {prefix}...: {e:?}"))?;
    let mut config = Config::default();
    config.global.set_root_path(&root);
    config.global.prefix = prefix;
    Ok(config)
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
    Node::<Svc>::list(iceoryx2_config()?, |state| {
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

/// The node of a `role`'s process, under [`iceoryx2_config`].
pub(crate) fn create_node(role: Role) -> Result<Node<Svc>, IpcError> {
    quiet_iceoryx2_logs();
    let name = match role {
        Role::Plant => "flexloop-plant",
        Role::Controller => "flexloop-controller",
        Role::Recorder => "flexloop-recorder",
    };
    let name = NodeName::new(name).map_err(|e| IpcError::Node {
        reason: format!("{e:?}"),
    })?;
    NodeBuilder::new()
        .name(&name)
        .config(iceoryx2_config()?)
        // We never call `Node::wait`; leave SIGINT/SIGTERM to the program.
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Svc>()
        .map_err(|e| IpcError::Node {
            reason: format!("{e:?}"),
        })
}
