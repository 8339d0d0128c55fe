//! The two port sets: [`PlantPorts`] and [`ControllerPorts`].

use core::cell::Cell;
use core::fmt::Debug;

use flexloop_msgs::{PeriodRecord, PlantState, RunEvent, TorqueCommand};
use iceoryx2::node::Node;
use iceoryx2::port::listener::{Listener, ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::{Notifier, NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::{Subscriber, SubscriberCreateError};
use iceoryx2::port::update_connections::{ConnectionFailure, UpdateConnections};
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::prelude::{
    MessagingPattern, NodeBuilder, NodeName, ServiceName, SignalHandlingMode, ZeroCopySend,
};
use iceoryx2::service::Service as _;
use iceoryx2::service::builder::event::{EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use iceoryx2::service::static_config::message_type_details::{TypeDetail, TypeVariant};

use crate::error::{IpcError, Role};
use crate::sys::{self, Poll};
use crate::wake::WakeStrategy;

/// iceoryx2's `ipc::Service` with an allocation-free sample policy
/// ([`crate::pooled`]).
pub(crate) type Svc = crate::pooled::PooledIpc;

/// Longest accepted instance name, bytes.
pub const MAX_INSTANCE_LEN: usize = 64;
const _: () = assert!(
    MAX_INSTANCE_LEN == 64,
    "update the message in validate_instance"
);

// Quality of service. Both processes build every service with exactly these
// values; iceoryx2 refuses to open a service whose settings do not satisfy
// the opener's.
/// One publisher per sample service: a second plant (or controller) on the
/// same instance is refused.
pub const MAX_PUBLISHERS: usize = 1;
/// One subscriber on the state service: the controller.
pub const MAX_SUBSCRIBERS: usize = 1;
/// Subscribers of the torque service: the plant and the recorder.
pub const TORQUE_SUBSCRIBERS: usize = 2;
/// The recorder's subscriber buffer on the torque, record and event
/// services: samples it may fall behind by before it loses the oldest (4 s
/// at 1 kHz). The services are created this deep (the peer's subscriber
/// keeps a buffer of 1); each publisher's shared memory holds this many
/// samples per subscriber, reserved once when the publisher is created.
pub const RECORDER_BUFFER: usize = 4096;
/// A late subscriber gets nothing old.
pub const HISTORY: usize = 0;
/// With safe overflow, a new sample replaces an unread one: latest wins.
pub const SUBSCRIBER_BUFFER: usize = 1;
/// Each sample is copied out and released at once.
pub const SUBSCRIBER_BORROWED: usize = 1;
/// The publisher loans one sample at a time.
pub const PUBLISHER_LOANS: usize = 1;
/// Processes that may have a service open at once (the two peers, plus a
/// refused second plant or controller while it fails, plus slack).
pub const MAX_NODES: usize = 8;
/// One notifier (the publisher's process) and one listener per event
/// service.
pub const MAX_NOTIFIERS: usize = 1;
/// One listener per event service (the subscriber's process).
pub const MAX_LISTENERS: usize = 1;
/// Only the default event id 0 is used.
pub const EVENT_ID_MAX: usize = 1;

/// The service names of an instance, built once in `create`.
pub(crate) struct Names {
    pub(crate) instance: String,
    state: (ServiceName, String),
    pub(crate) torque: (ServiceName, String),
    state_ready: (ServiceName, String),
    torque_ready: (ServiceName, String),
    pub(crate) record: (ServiceName, String),
    pub(crate) plant_events: (ServiceName, String),
    pub(crate) controller_events: (ServiceName, String),
}

impl Names {
    pub(crate) fn new(instance: &str) -> Result<Self, IpcError> {
        validate_instance(instance)?;
        let name = |suffix: &str| -> Result<(ServiceName, String), IpcError> {
            let s = format!("flexloop/{instance}/{suffix}");
            match ServiceName::new(&s) {
                Ok(n) => Ok((n, s)),
                Err(e) => Err(IpcError::Create {
                    service: s,
                    what: "service name",
                    reason: format!("{e:?}"),
                }),
            }
        };
        Ok(Self {
            instance: instance.to_owned(),
            state: name("state")?,
            torque: name("torque")?,
            state_ready: name("state-ready")?,
            torque_ready: name("torque-ready")?,
            record: name("record")?,
            plant_events: name("plant-events")?,
            controller_events: name("controller-events")?,
        })
    }
}

fn validate_instance(instance: &str) -> Result<(), IpcError> {
    let invalid = |reason| {
        Err(IpcError::InvalidInstance {
            instance: instance.to_owned(),
            reason,
        })
    };
    if instance.is_empty() {
        return invalid("it is empty");
    }
    if instance.len() > MAX_INSTANCE_LEN {
        return invalid("it is longer than 64 bytes");
    }
    if !instance
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'))
    {
        return invalid("only ASCII letters, digits, `_`, `-` and `.` are allowed");
    }
    Ok(())
}

pub(crate) fn create_node(role: Role) -> Result<Node<Svc>, IpcError> {
    crate::quiet_iceoryx2_logs();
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
        .config(crate::iceoryx2_config())
        // We never call `Node::wait`; leave SIGINT/SIGTERM to the program.
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Svc>()
        .map_err(|e| IpcError::Node {
            reason: format!("{e:?}"),
        })
}

/// The type name and size our side uses for `T`: what iceoryx2 compares.
fn our_type<T: ZeroCopySend>() -> (String, usize) {
    // `TypeDetail::new` is the safe way to read the `type_name` the
    // `ZeroCopySend` derive generated.
    let detail = TypeDetail::new::<T>(TypeVariant::FixedSize);
    (detail.type_name().to_string(), detail.size())
}

/// The payload type name and size of the existing publish-subscribe service
/// `name`, if it can be read.
fn existing_payload(name: &ServiceName) -> Option<(String, usize)> {
    let details = Svc::details(
        name,
        crate::iceoryx2_config(),
        MessagingPattern::PublishSubscribe,
    )
    .ok()??;
    let payload = &details
        .static_details
        .publish_subscribe()
        .message_type_details()
        .payload;
    Some((payload.type_name().to_string(), payload.size()))
}

fn pubsub_mismatch(e: PublishSubscribeOpenError) -> Option<&'static str> {
    use PublishSubscribeOpenError as E;
    Some(match e {
        E::IncompatibleMessagingPattern => "IncompatibleMessagingPattern",
        E::IncompatibleAttributes => "IncompatibleAttributes",
        E::DoesNotSupportRequestedMinBufferSize => "DoesNotSupportRequestedMinBufferSize",
        E::DoesNotSupportRequestedMinHistorySize => "DoesNotSupportRequestedMinHistorySize",
        E::DoesNotSupportRequestedMinSubscriberBorrowedSamples => {
            "DoesNotSupportRequestedMinSubscriberBorrowedSamples"
        }
        E::DoesNotSupportRequestedAmountOfPublishers => "DoesNotSupportRequestedAmountOfPublishers",
        E::DoesNotSupportRequestedAmountOfSubscribers => {
            "DoesNotSupportRequestedAmountOfSubscribers"
        }
        E::DoesNotSupportRequestedAmountOfNodes => "DoesNotSupportRequestedAmountOfNodes",
        E::IncompatibleOverflowBehavior => "IncompatibleOverflowBehavior",
        E::VersionMismatch => "VersionMismatch (another iceoryx2 version)",
        _ => return None,
    })
}

fn event_mismatch(e: EventOpenError) -> Option<&'static str> {
    use EventOpenError as E;
    Some(match e {
        E::IncompatibleMessagingPattern => "IncompatibleMessagingPattern",
        E::IncompatibleAttributes => "IncompatibleAttributes",
        E::IncompatibleDeadline => "IncompatibleDeadline",
        E::IncompatibleNotifierCreatedEvent => "IncompatibleNotifierCreatedEvent",
        E::IncompatibleNotifierDroppedEvent => "IncompatibleNotifierDroppedEvent",
        E::IncompatibleNotifierDeadEvent => "IncompatibleNotifierDeadEvent",
        E::DoesNotSupportRequestedAmountOfNotifiers => "DoesNotSupportRequestedAmountOfNotifiers",
        E::DoesNotSupportRequestedAmountOfListeners => "DoesNotSupportRequestedAmountOfListeners",
        E::DoesNotSupportRequestedMaxEventId => "DoesNotSupportRequestedMaxEventId",
        E::DoesNotSupportRequestedAmountOfNodes => "DoesNotSupportRequestedAmountOfNodes",
        E::VersionMismatch => "VersionMismatch (another iceoryx2 version)",
        _ => return None,
    })
}

/// How many subscribers a sample service of type `T` takes, and how deep
/// their buffers may be: the state goes to the controller alone (buffer
/// 1); torques also go to the recorder, and records and events only to it.
pub(crate) trait ServiceShape {
    /// Subscribers at most.
    const SUBSCRIBERS: usize;
    /// The deepest subscriber buffer.
    const MAX_BUFFER: usize;
}

impl ServiceShape for PlantState {
    const SUBSCRIBERS: usize = MAX_SUBSCRIBERS;
    const MAX_BUFFER: usize = SUBSCRIBER_BUFFER;
}

impl ServiceShape for TorqueCommand {
    const SUBSCRIBERS: usize = TORQUE_SUBSCRIBERS;
    const MAX_BUFFER: usize = RECORDER_BUFFER;
}

impl ServiceShape for PeriodRecord {
    const SUBSCRIBERS: usize = 1;
    const MAX_BUFFER: usize = RECORDER_BUFFER;
}

impl ServiceShape for RunEvent {
    const SUBSCRIBERS: usize = 1;
    const MAX_BUFFER: usize = crate::recorder::EVENT_BUFFER;
}

pub(crate) fn open_pubsub<T: Debug + ZeroCopySend + ServiceShape>(
    node: &Node<Svc>,
    (name, name_str): &(ServiceName, String),
) -> Result<PubSubFactory<Svc, T, ()>, IpcError> {
    let result = node
        .service_builder(name)
        .publish_subscribe::<T>()
        .max_publishers(MAX_PUBLISHERS)
        .max_subscribers(T::SUBSCRIBERS)
        .history_size(HISTORY)
        .subscriber_max_buffer_size(T::MAX_BUFFER)
        .subscriber_max_borrowed_samples(SUBSCRIBER_BORROWED)
        .enable_safe_overflow(true)
        .max_nodes(MAX_NODES)
        .open_or_create();
    result.map_err(|e| {
        if let PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(open) = e {
            if open == PublishSubscribeOpenError::IncompatibleTypes {
                let (ours, ours_size) = our_type::<T>();
                return IpcError::IncompatibleType {
                    service: name_str.clone(),
                    ours,
                    ours_size,
                    theirs: existing_payload(name),
                };
            }
            if let Some(reason) = pubsub_mismatch(open) {
                return IpcError::IncompatibleService {
                    service: name_str.clone(),
                    reason,
                };
            }
        }
        IpcError::Create {
            service: name_str.clone(),
            what: "publish-subscribe service",
            reason: format!("{e:?}"),
        }
    })
}

fn open_event(
    node: &Node<Svc>,
    (name, name_str): &(ServiceName, String),
) -> Result<EventFactory<Svc>, IpcError> {
    let result = node
        .service_builder(name)
        .event()
        .max_notifiers(MAX_NOTIFIERS)
        .max_listeners(MAX_LISTENERS)
        .max_nodes(MAX_NODES)
        .event_id_max_value(EVENT_ID_MAX)
        .disable_deadline()
        .disable_notifier_created_event()
        .disable_notifier_dropped_event()
        .disable_notifier_dead_event()
        .open_or_create();
    result.map_err(|e| {
        if let EventOpenOrCreateError::EventOpenError(open) = e
            && let Some(reason) = event_mismatch(open)
        {
            return IpcError::IncompatibleService {
                service: name_str.clone(),
                reason,
            };
        }
        IpcError::Create {
            service: name_str.clone(),
            what: "event service",
            reason: format!("{e:?}"),
        }
    })
}

pub(crate) fn taken(role: Role, names: &Names, service: &str) -> IpcError {
    IpcError::AlreadyRunning {
        role,
        instance: names.instance.clone(),
        service: service.to_owned(),
    }
}

pub(crate) fn create_publisher<T: Debug + ZeroCopySend + ServiceShape>(
    role: Role,
    names: &Names,
    node: &Node<Svc>,
    service: &(ServiceName, String),
) -> Result<Publisher<Svc, T, ()>, IpcError> {
    let factory = open_pubsub::<T>(node, service)?;
    factory
        .publisher_builder()
        .max_loaned_samples(PUBLISHER_LOANS)
        .create()
        .map_err(|e| match e {
            PublisherCreateError::ExceedsMaxSupportedPublishers => taken(role, names, &service.1),
            e => IpcError::Create {
                service: service.1.clone(),
                what: "publisher",
                reason: format!("{e:?}"),
            },
        })
}

pub(crate) fn create_subscriber<T: Debug + ZeroCopySend + ServiceShape>(
    role: Role,
    names: &Names,
    node: &Node<Svc>,
    service: &(ServiceName, String),
    buffer: usize,
) -> Result<Subscriber<Svc, T, ()>, IpcError> {
    let factory = open_pubsub::<T>(node, service)?;
    factory
        .subscriber_builder()
        .buffer_size(buffer)
        .create()
        .map_err(|e| match e {
            SubscriberCreateError::ExceedsMaxSupportedSubscribers => taken(role, names, &service.1),
            e => IpcError::Create {
                service: service.1.clone(),
                what: "subscriber",
                reason: format!("{e:?}"),
            },
        })
}

fn create_notifier(
    role: Role,
    names: &Names,
    node: &Node<Svc>,
    service: &(ServiceName, String),
) -> Result<Notifier<Svc>, IpcError> {
    let factory = open_event(node, service)?;
    factory.notifier_builder().create().map_err(|e| match e {
        NotifierCreateError::ExceedsMaxSupportedNotifiers => taken(role, names, &service.1),
        e => IpcError::Create {
            service: service.1.clone(),
            what: "notifier",
            reason: format!("{e:?}"),
        },
    })
}

fn create_listener(
    role: Role,
    names: &Names,
    node: &Node<Svc>,
    service: &(ServiceName, String),
) -> Result<Listener<Svc>, IpcError> {
    let factory = open_event(node, service)?;
    factory.listener_builder().create().map_err(|e| match e {
        ListenerCreateError::ExceedsMaxSupportedListeners => taken(role, names, &service.1),
        e => IpcError::Create {
            service: service.1.clone(),
            what: "listener",
            reason: format!("{e:?}"),
        },
    })
}

// ---------------------------------------------------------------------------
// Hot path: no allocation, no lock of ours, no logging, no panic below.

fn connection_err(e: ConnectionFailure) -> &'static str {
    match e {
        ConnectionFailure::FailedToEstablishConnection(_) => {
            "the connection to the peer could not be established"
        }
        ConnectionFailure::UnableToMapSendersDataSegment(_) => {
            "the peer's data segment could not be mapped"
        }
    }
}

pub(crate) fn loan_err(e: LoanError) -> &'static str {
    match e {
        LoanError::OutOfMemory => "the data segment is out of memory",
        LoanError::ExceedsMaxLoans => "too many samples are loaned",
        LoanError::ExceedsMaxLoanSize => "the sample exceeds the maximum loan size",
        LoanError::InternalFailure => "internal iceoryx2 failure while loaning",
    }
}

pub(crate) fn send_err(e: SendError) -> &'static str {
    match e {
        SendError::ConnectionBrokenSinceSenderNoLongerExists => "the publisher no longer exists",
        SendError::ConnectionCorrupted => "the connection to the subscriber is corrupted",
        SendError::LoanError(e) => loan_err(e),
        SendError::ConnectionError(e) => connection_err(e),
        SendError::UnableToDeliver => "the sample could not be delivered",
        SendError::InternalError => "internal iceoryx2 failure while sending",
    }
}

/// Connects every port to the peer ports that exist now. iceoryx2 does it
/// lazily on a port's next publish, notify or receive after a peer
/// appears, and allocates there; a process that calls this once its peer
/// is known to be up keeps that work out of its loop.
fn connect_all(ports: &[&dyn UpdateConnections]) -> Result<(), IpcError> {
    for p in ports {
        p.update_connections()
            .map_err(|e| IpcError::Connect(connection_err(e)))?;
    }
    Ok(())
}

pub(crate) fn receive_err(e: ReceiveError) -> &'static str {
    match e {
        ReceiveError::ExceedsMaxBorrows => "too many samples are borrowed",
        ReceiveError::ConnectionFailure(e) => connection_err(e),
    }
}

fn notify_err(e: NotifierNotifyError) -> &'static str {
    match e {
        NotifierNotifyError::EventIdOutOfBounds => "the event id is out of bounds",
        NotifierNotifyError::MissedDeadline => "the event deadline was missed",
        NotifierNotifyError::UnableToAcquireElapsedTime => "the elapsed time is unavailable",
        NotifierNotifyError::InvalidListenerKey => "the listener key is invalid",
    }
}

/// Publishes `value` zero-copy: loan a chunk of shared memory, write, send,
/// then wake the peer's listener.
fn publish<T: Debug + ZeroCopySend + Copy>(
    publisher: &Publisher<Svc, T, ()>,
    notifier: &Notifier<Svc>,
    value: &T,
) -> Result<(), IpcError> {
    send(publisher, value)?;
    notifier
        .notify()
        .map_err(|e| IpcError::Notify(notify_err(e)))?;
    Ok(())
}

/// Loans a chunk of shared memory, writes `value`, sends it (no wake-up).
fn send<T: Debug + ZeroCopySend + Copy>(
    publisher: &Publisher<Svc, T, ()>,
    value: &T,
) -> Result<(), IpcError> {
    let sample = publisher
        .loan_uninit()
        .map_err(|e| IpcError::Publish(loan_err(e)))?;
    let sample = sample.write_payload(*value);
    sample.send().map_err(|e| IpcError::Publish(send_err(e)))?;
    Ok(())
}

/// A loop's publisher of [`RunEvent`]s (`flexloop/<instance>/plant-events`
/// or `controller-events`), read by the recorder. It numbers the events
/// and stamps their time; no wake-up, no allocation after the first
/// publish, never blocks.
pub struct EventPublisher {
    publisher: Publisher<Svc, RunEvent, ()>,
    next: Cell<u64>,
}

impl Debug for EventPublisher {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("EventPublisher")
    }
}

impl EventPublisher {
    /// Publishes `e` (its `time_ns` set to now). Without a recorder the
    /// event is dropped.
    pub fn publish(&self, e: &RunEvent) -> Result<(), IpcError> {
        let mut e = *e;
        e.time_ns = sys::monotonic_ns();
        e.seq = self.next.get();
        self.next.set(e.seq + 1);
        send(&self.publisher, &e)
    }

    fn new(publisher: Publisher<Svc, RunEvent, ()>) -> Self {
        Self {
            publisher,
            next: Cell::new(0),
        }
    }
}

/// Consumes pending notifications so that the next `ppoll` sleeps.
fn drain(listener: &Listener<Svc>) -> Result<(), IpcError> {
    match listener.try_wait(|_| {}) {
        Ok(_) | Err(ListenerWaitError::InterruptSignal) => Ok(()),
        Err(ListenerWaitError::ContractViolation) => {
            Err(IpcError::Wait("the listener reported a contract violation"))
        }
        Err(ListenerWaitError::InternalFailure) => {
            Err(IpcError::Wait("internal iceoryx2 failure in the listener"))
        }
    }
}

/// Calls `poll` until it yields a value or `deadline_ns` passes, waking as
/// `wake` says, sleeping (event, or hybrid after its spin) on `listener`.
///
/// This is the wait every port of this crate makes; it is public so that
/// benchmarks of the bare transport wait exactly the same way. `poll` is
/// always called at least once, also when the deadline has already passed.
///
/// No lost wake-up: the publisher sends the sample before it notifies, and
/// a notification stays pending in the listener's socket until drained, so
/// a sample that lands between `poll` and `ppoll` makes `ppoll` return at
/// once; `poll` runs again after every drain. No allocation.
pub fn wait_on_listener<T>(
    listener: &Listener<Svc>,
    poll: impl FnMut() -> Result<Option<T>, IpcError>,
    deadline_ns: Option<u64>,
    wake: WakeStrategy,
) -> Result<Option<T>, IpcError> {
    let fd = sys::raw_fd(listener);
    wait_on_fd(fd, || drain(listener), poll, deadline_ns, wake)
}

/// [`wait_on_listener`]'s strategy on any pollable file descriptor `fd`
/// (a socket, say): spin on `poll`, or sleep in `ppoll` on `fd` until it is
/// readable or the deadline passes, calling `drain` after each readable
/// wake-up and `poll` after every wake-up. No allocation.
pub fn wait_on_fd<T>(
    fd: i32,
    mut drain: impl FnMut() -> Result<(), IpcError>,
    mut poll: impl FnMut() -> Result<Option<T>, IpcError>,
    deadline_ns: Option<u64>,
    wake: WakeStrategy,
) -> Result<Option<T>, IpcError> {
    let spin_until = match wake {
        WakeStrategy::Spin => None,
        WakeStrategy::Event => Some(0),
        WakeStrategy::Hybrid { spin_ns } => Some(sys::monotonic_ns().saturating_add(spin_ns)),
    };
    loop {
        if let Some(v) = poll()? {
            return Ok(Some(v));
        }
        let now = sys::monotonic_ns();
        if deadline_ns.is_some_and(|d| now >= d) {
            return Ok(None);
        }
        match spin_until {
            Some(t) if now >= t => break,
            _ => core::hint::spin_loop(),
        }
    }
    loop {
        let timeout = match deadline_ns {
            Some(d) => {
                let now = sys::monotonic_ns();
                if now >= d {
                    return Ok(None);
                }
                Some(d - now)
            }
            None => None,
        };
        match sys::wait_readable(fd, timeout) {
            Ok(Poll::Readable) => drain()?,
            Ok(Poll::TimedOutOrInterrupted) => {}
            Err(reason) => return Err(IpcError::Wait(reason)),
        }
        if let Some(v) = poll()? {
            return Ok(Some(v));
        }
    }
}

// ---------------------------------------------------------------------------

/// Which torque [`PlantPorts::wait_torque`] waits for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AwaitedTorque {
    /// The state number it must answer.
    pub seq: u64,
    /// This plant's epoch ([`PlantState::epoch`]).
    pub epoch: u64,
    /// The state number of the last torque accepted (to tell repeats from
    /// late answers).
    pub last_accepted: Option<u64>,
}

/// The outcome of [`PlantPorts::wait_torque`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TorqueWait {
    /// The torque answering the awaited state; `None` if the deadline
    /// passed first.
    pub torque: Option<TorqueCommand>,
    /// Late torques answering older states, discarded.
    pub stale: u32,
    /// Repeats of the last accepted torque, discarded.
    pub repeated: u32,
    /// Torques for a state not yet published or for another plant epoch,
    /// discarded.
    pub out_of_order: u32,
}

/// The outcome of [`ControllerPorts::wait_state`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StateWait {
    /// The newest acceptable state; `None` if the deadline passed first.
    pub state: Option<PlantState>,
    /// States equal to the last one accepted, discarded.
    pub repeated: u32,
    /// States older than the last one accepted (same epoch), discarded.
    pub out_of_order: u32,
}

/// The plant process's ports on one instance: publishes [`PlantState`]s on
/// `flexloop/<instance>/state` (and wakes the controller through
/// `flexloop/<instance>/state-ready`), receives [`TorqueCommand`]s from
/// `flexloop/<instance>/torque` (woken through
/// `flexloop/<instance>/torque-ready`).
///
/// Only one `PlantPorts` per instance can exist at a time, system-wide.
/// Dropping it releases the instance. Not `Send`: create it on the thread
/// that uses it.
pub struct PlantPorts {
    // Ports are dropped before the node (declaration order).
    state_pub: Publisher<Svc, PlantState, ()>,
    state_ready: Notifier<Svc>,
    torque_sub: Subscriber<Svc, TorqueCommand, ()>,
    torque_ready: Listener<Svc>,
    torque_ready_fd: i32,
    record_pub: Publisher<Svc, PeriodRecord, ()>,
    events: EventPublisher,
    stale_total: Cell<u64>,
    instance: String,
    _node: Node<Svc>,
}

impl Debug for PlantPorts {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("PlantPorts")
            .field("instance", &self.instance)
            .field("stale_total", &self.stale_total.get())
            .finish_non_exhaustive()
    }
}

impl PlantPorts {
    /// Opens (or creates) the instance's four services and the plant's
    /// ports on them. The controller may start before or after.
    ///
    /// Fails with [`IpcError::AlreadyRunning`] if another plant holds the
    /// instance, [`IpcError::IncompatibleType`] or
    /// [`IpcError::IncompatibleService`] if the peer was built with other
    /// samples or settings, [`IpcError::InvalidInstance`] for a bad name.
    /// Resources of dead processes (killed with SIGKILL) are cleaned up
    /// here on the way (iceoryx2 does this when a node is created).
    pub fn create(instance: &str) -> Result<Self, IpcError> {
        let names = Names::new(instance)?;
        let role = Role::Plant;
        let node = create_node(role)?;
        // The publisher first: a second plant fails on it with the clear
        // error before touching anything else.
        let state_pub = create_publisher::<PlantState>(role, &names, &node, &names.state)?;
        let state_ready = create_notifier(role, &names, &node, &names.state_ready)?;
        let torque_sub = create_subscriber::<TorqueCommand>(
            role,
            &names,
            &node,
            &names.torque,
            SUBSCRIBER_BUFFER,
        )?;
        let torque_ready = create_listener(role, &names, &node, &names.torque_ready)?;
        let torque_ready_fd = sys::raw_fd(&torque_ready);
        let record_pub = create_publisher::<PeriodRecord>(role, &names, &node, &names.record)?;
        let events = EventPublisher::new(create_publisher::<RunEvent>(
            role,
            &names,
            &node,
            &names.plant_events,
        )?);
        Ok(Self {
            state_pub,
            state_ready,
            torque_sub,
            torque_ready,
            torque_ready_fd,
            record_pub,
            events,
            stale_total: Cell::new(0),
            instance: names.instance,
            _node: node,
        })
    }

    /// The instance name.
    pub fn instance(&self) -> &str {
        &self.instance
    }

    /// Publishes `s` (zero-copy: loan a shared-memory chunk, write, send),
    /// then notifies `state-ready`. If no controller is connected the
    /// sample is dropped (history 0). No lock, log or panic; one small
    /// heap allocation inside iceoryx2 0.10's loan, and more on the first
    /// call after a peer appears (iceoryx2 connects lazily): see the crate
    /// docs, "Real time".
    pub fn publish_state(&self, s: &PlantState) -> Result<(), IpcError> {
        publish(&self.state_pub, &self.state_ready, s)
    }

    /// Connects to the controller's ports that exist now (its subscriber,
    /// listener and publisher), which iceoryx2 would otherwise do, and
    /// allocate for, on the next publish or receive. Call it once the
    /// controller has answered: all its ports exist then, and the loop
    /// after it does not allocate.
    pub fn connect_peers(&self) -> Result<(), IpcError> {
        connect_all(&[
            &self.state_pub,
            &self.state_ready,
            &self.torque_sub,
            &self.record_pub,
            &self.events.publisher,
        ])
    }

    /// Publishes period k's record for the recorder (no wake-up: the
    /// recorder polls). Without a recorder the sample is dropped. Never
    /// blocks: a recorder that falls behind loses its oldest records.
    pub fn publish_record(&self, r: &PeriodRecord) -> Result<(), IpcError> {
        send(&self.record_pub, r)
    }

    /// The plant's event publisher.
    pub fn events(&self) -> &EventPublisher {
        &self.events
    }

    /// Waits for the torque answering `want` (state `want.seq` of plant
    /// epoch `want.epoch`) until CLOCK_MONOTONIC `deadline_ns` (or forever
    /// if `None`); `torque` is `None` at the deadline. Every other torque
    /// received is discarded and counted by kind in [`TorqueWait`] (and in
    /// [`Self::stale_torques`]): a repeat of the last accepted one, a late
    /// answer to an older state, or one out of order (a future state, or
    /// another plant epoch's).
    ///
    /// The subscriber is checked at least once, also with a past deadline.
    /// With [`WakeStrategy::Spin`] and no deadline it spins until the torque
    /// comes. No allocation, lock, log or panic.
    pub fn wait_torque(
        &self,
        want: AwaitedTorque,
        deadline_ns: Option<u64>,
        wake: WakeStrategy,
    ) -> Result<TorqueWait, IpcError> {
        let mut out = TorqueWait::default();
        let poll = |out: &mut TorqueWait| loop {
            match self.torque_sub.receive() {
                Ok(Some(sample)) => {
                    let t = *sample.payload();
                    drop(sample);
                    if t.plant_epoch == want.epoch && t.seq == want.seq {
                        return Ok(Some(t));
                    }
                    if t.plant_epoch != want.epoch || t.seq > want.seq {
                        out.out_of_order = out.out_of_order.saturating_add(1);
                    } else if want.last_accepted == Some(t.seq) {
                        out.repeated = out.repeated.saturating_add(1);
                    } else {
                        out.stale = out.stale.saturating_add(1);
                    }
                    self.stale_total
                        .set(self.stale_total.get().saturating_add(1));
                }
                Ok(None) => return Ok(None),
                Err(e) => return Err(IpcError::Receive(receive_err(e))),
            }
        };
        let torque = wait_on_fd(
            self.torque_ready_fd,
            || drain(&self.torque_ready),
            || poll(&mut out),
            deadline_ns,
            wake,
        )?;
        out.torque = torque;
        Ok(out)
    }

    /// Torques discarded (of any kind) by all `wait_torque` calls so far.
    pub fn stale_torques(&self) -> u64 {
        self.stale_total.get()
    }
}

/// The controller process's ports on one instance: receives
/// [`PlantState`]s, publishes [`TorqueCommand`]s (mirror of
/// [`PlantPorts`]).
///
/// Only one `ControllerPorts` per instance can exist at a time,
/// system-wide. Not `Send`: create it on the thread that uses it.
pub struct ControllerPorts {
    // Ports are dropped before the node (declaration order).
    torque_pub: Publisher<Svc, TorqueCommand, ()>,
    torque_ready: Notifier<Svc>,
    state_sub: Subscriber<Svc, PlantState, ()>,
    state_ready: Listener<Svc>,
    state_ready_fd: i32,
    events: EventPublisher,
    instance: String,
    _node: Node<Svc>,
}

impl Debug for ControllerPorts {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("ControllerPorts")
            .field("instance", &self.instance)
            .finish_non_exhaustive()
    }
}

impl ControllerPorts {
    /// Opens (or creates) the instance's four services and the
    /// controller's ports on them. The plant may start before or after.
    ///
    /// Fails like [`PlantPorts::create`], with
    /// [`IpcError::AlreadyRunning`] naming the controller role.
    pub fn create(instance: &str) -> Result<Self, IpcError> {
        let names = Names::new(instance)?;
        let role = Role::Controller;
        let node = create_node(role)?;
        let torque_pub = create_publisher::<TorqueCommand>(role, &names, &node, &names.torque)?;
        let torque_ready = create_notifier(role, &names, &node, &names.torque_ready)?;
        let state_sub =
            create_subscriber::<PlantState>(role, &names, &node, &names.state, SUBSCRIBER_BUFFER)?;
        let state_ready = create_listener(role, &names, &node, &names.state_ready)?;
        let state_ready_fd = sys::raw_fd(&state_ready);
        let events = EventPublisher::new(create_publisher::<RunEvent>(
            role,
            &names,
            &node,
            &names.controller_events,
        )?);
        Ok(Self {
            torque_pub,
            torque_ready,
            state_sub,
            state_ready,
            state_ready_fd,
            events,
            instance: names.instance,
            _node: node,
        })
    }

    /// The instance name.
    pub fn instance(&self) -> &str {
        &self.instance
    }

    /// Waits for a state newer than `after` (`(epoch, seq)` of the last
    /// state accepted; `None`: any) until CLOCK_MONOTONIC `deadline_ns` (or
    /// forever if `None`); `state` is `None` at the deadline. A state of
    /// another epoch (a restarted plant, which starts again at seq 0) is
    /// accepted; states of the same epoch that are not newer are discarded
    /// and counted in [`StateWait`]. The subscriber is checked at least
    /// once, also with a past deadline. No allocation, lock, log or panic.
    pub fn wait_state(
        &self,
        after: Option<(u64, u64)>,
        deadline_ns: Option<u64>,
        wake: WakeStrategy,
    ) -> Result<StateWait, IpcError> {
        let mut out = StateWait::default();
        let poll = |out: &mut StateWait| {
            let mut newest: Option<PlantState> = None;
            loop {
                match self.state_sub.receive() {
                    Ok(Some(sample)) => {
                        let s = sample.payload();
                        match after {
                            Some((epoch, seq)) if s.epoch == epoch && s.seq == seq => {
                                out.repeated = out.repeated.saturating_add(1);
                            }
                            Some((epoch, seq)) if s.epoch == epoch && s.seq < seq => {
                                out.out_of_order = out.out_of_order.saturating_add(1);
                            }
                            _ => newest = Some(*s),
                        }
                    }
                    Ok(None) => return Ok(newest),
                    Err(e) => return Err(IpcError::Receive(receive_err(e))),
                }
            }
        };
        let state = wait_on_fd(
            self.state_ready_fd,
            || drain(&self.state_ready),
            || poll(&mut out),
            deadline_ns,
            wake,
        )?;
        out.state = state;
        Ok(out)
    }

    /// Publishes `t` (zero-copy), then notifies `torque-ready`. Same
    /// guarantees as [`PlantPorts::publish_state`].
    pub fn publish_torque(&self, t: &TorqueCommand) -> Result<(), IpcError> {
        publish(&self.torque_pub, &self.torque_ready, t)
    }

    /// Connects to the plant's ports that exist now, as
    /// [`PlantPorts::connect_peers`]. Call it after the first answer to a
    /// plant: a plant creates all its ports before it publishes.
    pub fn connect_peers(&self) -> Result<(), IpcError> {
        connect_all(&[
            &self.torque_pub,
            &self.torque_ready,
            &self.state_sub,
            &self.events.publisher,
        ])
    }

    /// The controller's event publisher.
    pub fn events(&self) -> &EventPublisher {
        &self.events
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instance_names_are_checked() {
        assert!(validate_instance("arm-1_a.b").is_ok());
        assert!(validate_instance(&"x".repeat(MAX_INSTANCE_LEN)).is_ok());
        for bad in ["", "a/b", "a b", "ü", &"x".repeat(MAX_INSTANCE_LEN + 1)] {
            let e = validate_instance(bad).unwrap_err();
            assert!(matches!(e, IpcError::InvalidInstance { .. }), "{bad}");
            assert!(e.to_string().contains("invalid instance name"), "{e}");
        }
    }

    #[test]
    fn our_type_names_are_the_versioned_ones() {
        assert_eq!(our_type::<PlantState>().0, "flexloop::PlantState::v2");
        assert_eq!(our_type::<TorqueCommand>().0, "flexloop::TorqueCommand::v2");
    }
}
