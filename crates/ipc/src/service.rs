//! The instance's iceoryx2 services: the quality of service both
//! processes build them with, their names, opening them and the ports on
//! them, and what each refusal from iceoryx2 means.

use core::fmt::Debug;

use flexloop_msgs::{PeriodRecord, PlantState, RunEvent, TorqueCommand};
use iceoryx2::node::Node;
use iceoryx2::port::listener::{Listener, ListenerCreateError};
use iceoryx2::port::notifier::{Notifier, NotifierCreateError};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::{Subscriber, SubscriberCreateError};
use iceoryx2::prelude::{IceoryxSend, MessagingPattern, ServiceName, ZeroCopySend};
use iceoryx2::service::Service as _;
use iceoryx2::service::builder::event::{
    Builder as EventBuilder, EventOpenError, EventOpenOrCreateError,
};
use iceoryx2::service::builder::publish_subscribe::{
    Builder as PubSubBuilder, PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use iceoryx2::service::static_config::message_type_details::{TypeDetail, TypeVariant};

use crate::error::{IpcError, Role};
use crate::node::iceoryx2_config;
use crate::pooled::Svc;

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
/// The recorder's buffer on each event service: events it may fall behind
/// by (they are rare: mode changes, misses, the configuration at start).
pub const EVENT_BUFFER: usize = 256;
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
    pub(crate) state: (ServiceName, String),
    pub(crate) torque: (ServiceName, String),
    pub(crate) state_ready: (ServiceName, String),
    pub(crate) torque_ready: (ServiceName, String),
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
        iceoryx2_config().ok()?,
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
    const MAX_BUFFER: usize = EVENT_BUFFER;
}

/// The builder of the publish-subscribe service `name` with payload `T`,
/// set to flexloop's quality of service ([`crate::qos`]): one publisher,
/// at most `max_subscribers` subscribers with buffers of at most
/// `max_buffer` samples, history 0, safe overflow (latest wins), at most
/// [`MAX_NODES`] nodes. Call `open_or_create` on it.
///
/// Every sample service of this crate is opened through it (with the
/// subscribers and buffer depth of its sample type); it is public so that
/// benchmarks of the bare transport, such as the raw ping-pong of
/// `flexloop bench`, build theirs the same way, with any payload (a byte
/// slice `[u8]` too).
pub fn pubsub_service_builder<T: Debug + IceoryxSend + ?Sized>(
    node: &Node<Svc>,
    name: &ServiceName,
    max_subscribers: usize,
    max_buffer: usize,
) -> PubSubBuilder<T, (), Svc> {
    node.service_builder(name)
        .publish_subscribe::<T>()
        .max_publishers(MAX_PUBLISHERS)
        .max_subscribers(max_subscribers)
        .history_size(HISTORY)
        .subscriber_max_buffer_size(max_buffer)
        .subscriber_max_borrowed_samples(SUBSCRIBER_BORROWED)
        .enable_safe_overflow(true)
        .max_nodes(MAX_NODES)
}

/// The builder of the event service `name`, set to flexloop's quality of
/// service ([`crate::qos`]): one notifier, one listener, event ids up to
/// [`EVENT_ID_MAX`], at most [`MAX_NODES`] nodes, no deadline and no
/// notifier created, dropped or dead events. Call `open_or_create` on it.
///
/// Every wake-up service of this crate is opened through it; public for
/// the same reason as [`pubsub_service_builder`].
pub fn event_service_builder(node: &Node<Svc>, name: &ServiceName) -> EventBuilder<Svc> {
    node.service_builder(name)
        .event()
        .max_notifiers(MAX_NOTIFIERS)
        .max_listeners(MAX_LISTENERS)
        .max_nodes(MAX_NODES)
        .event_id_max_value(EVENT_ID_MAX)
        .disable_deadline()
        .disable_notifier_created_event()
        .disable_notifier_dropped_event()
        .disable_notifier_dead_event()
}

pub(crate) fn open_pubsub<T: Debug + ZeroCopySend + ServiceShape>(
    node: &Node<Svc>,
    (name, name_str): &(ServiceName, String),
) -> Result<PubSubFactory<Svc, T, ()>, IpcError> {
    let result =
        pubsub_service_builder::<T>(node, name, T::SUBSCRIBERS, T::MAX_BUFFER).open_or_create();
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
    let result = event_service_builder(node, name).open_or_create();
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

pub(crate) fn create_notifier(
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

pub(crate) fn create_listener(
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
        assert_eq!(our_type::<PlantState>().0, "flexloop::PlantState::v3");
        assert_eq!(our_type::<TorqueCommand>().0, "flexloop::TorqueCommand::v3");
    }
}
