//! The crate's error type.

use core::fmt;

/// Which of the two processes a port set belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    /// The plant emulator: publishes states, receives torques.
    Plant,
    /// The controller: receives states, publishes torques.
    Controller,
    /// The recorder: reads torques, records and events.
    Recorder,
}

impl Role {
    /// `plant` or `controller`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Controller => "controller",
            Role::Recorder => "recorder",
        }
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Everything that can go wrong in this crate.
///
/// The variants returned by the publish and wait functions
/// ([`Publish`](IpcError::Publish), [`Receive`](IpcError::Receive),
/// [`Notify`](IpcError::Notify), [`Wait`](IpcError::Wait)) carry only
/// `&'static str`: building them never allocates. The others come from
/// `create` or [`cleanup_stale_nodes`](crate::cleanup_stale_nodes) and may
/// hold owned strings.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum IpcError {
    /// The instance name is empty, too long or has a character outside
    /// `A-Z a-z 0-9 _ - .`.
    InvalidInstance {
        /// The name as given.
        instance: String,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// Another process of the same role already holds the single publisher
    /// (or subscriber, notifier, listener) slot of the instance.
    AlreadyRunning {
        /// The role that is already taken.
        role: Role,
        /// The instance name.
        instance: String,
        /// The service whose slot is taken.
        service: String,
    },
    /// The service exists with another sample type or layout: the peer was
    /// built with another version of `flexloop-msgs`.
    IncompatibleType {
        /// The service name.
        service: String,
        /// Our sample's type name.
        ours: String,
        /// Our sample's size, bytes.
        ours_size: usize,
        /// The type name the existing service was created with, and its
        /// size, if it could be read.
        theirs: Option<(String, usize)>,
    },
    /// The service exists with quality-of-service settings (or an iceoryx2
    /// version) that ours do not accept.
    IncompatibleService {
        /// The service name.
        service: String,
        /// The mismatch, as iceoryx2 names it.
        reason: &'static str,
    },
    /// The runtime directory (iceoryx2's root) cannot be made, or is not
    /// this user's alone ([`crate::runtime_dir`]).
    RuntimeDir {
        /// What is wrong, naming the directory.
        reason: String,
    },
    /// Creating the iceoryx2 node failed.
    Node {
        /// The iceoryx2 error.
        reason: String,
    },
    /// Opening or creating a service, or one of its ports, failed.
    Create {
        /// The service name.
        service: String,
        /// What was being created (`service`, `publisher`, ...).
        what: &'static str,
        /// The iceoryx2 error.
        reason: String,
    },
    /// Listing or cleaning up the nodes failed.
    Cleanup {
        /// The iceoryx2 error.
        reason: &'static str,
    },
    /// Loaning or sending a sample failed.
    Publish(&'static str),
    /// Receiving a sample failed.
    Receive(&'static str),
    /// Sending the wake-up notification failed (the sample itself was
    /// sent).
    Notify(&'static str),
    /// Waiting for the wake-up notification failed.
    Wait(&'static str),
    /// Connecting to the peer's ports failed.
    Connect(&'static str),
}

impl fmt::Display for IpcError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IpcError::InvalidInstance { instance, reason } => {
                write!(f, "invalid instance name `{instance}`: {reason}")
            }
            IpcError::AlreadyRunning {
                role,
                instance,
                service,
            } => write!(
                f,
                "another {role} already publishes on instance `{instance}` (service `{service}` is taken); stop it or use another instance"
            ),
            IpcError::IncompatibleType {
                service,
                ours,
                ours_size,
                theirs: Some((theirs, theirs_size)),
            } => write!(
                f,
                "incompatible peer on `{service}`: it uses sample type `{theirs}` ({theirs_size} bytes), we use `{ours}` ({ours_size} bytes); build both processes from the same flexloop-msgs"
            ),
            IpcError::IncompatibleType {
                service,
                ours,
                ours_size,
                theirs: None,
            } => write!(
                f,
                "incompatible peer on `{service}`: its sample type is not our `{ours}` ({ours_size} bytes); build both processes from the same flexloop-msgs"
            ),
            IpcError::IncompatibleService { service, reason } => write!(
                f,
                "incompatible peer on `{service}`: the existing service does not match our settings ({reason}); build both processes from the same flexloop"
            ),
            IpcError::RuntimeDir { reason } => f.write_str(reason),
            IpcError::Node { reason } => write!(f, "cannot create the iceoryx2 node: {reason}"),
            IpcError::Create {
                service,
                what,
                reason,
            } => write!(f, "cannot create the {what} of `{service}`: {reason}"),
            IpcError::Cleanup { reason } => {
                write!(f, "cannot clean up stale iceoryx2 nodes: {reason}")
            }
            IpcError::Publish(reason) => write!(f, "cannot publish a sample: {reason}"),
            IpcError::Receive(reason) => write!(f, "cannot receive a sample: {reason}"),
            IpcError::Connect(reason) => write!(f, "cannot connect to the peer: {reason}"),
            IpcError::Notify(reason) => {
                write!(
                    f,
                    "sample sent, but the wake-up notification failed: {reason}"
                )
            }
            IpcError::Wait(reason) => write!(f, "cannot wait for a wake-up: {reason}"),
        }
    }
}

impl std::error::Error for IpcError {}
