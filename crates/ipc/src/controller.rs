//! [`ControllerPorts`]: the controller process's ports, and what its wait
//! for a state returns.

use core::fmt::Debug;

use flexloop_msgs::{PlantState, RunEvent, TorqueCommand};
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;

use crate::error::{IpcError, Role};
use crate::event::EventPublisher;
use crate::io::{connect_all, publish, receive_err};
use crate::node::create_node;
use crate::pooled::Svc;
use crate::service::{
    Names, SUBSCRIBER_BUFFER, create_listener, create_notifier, create_publisher, create_subscriber,
};
use crate::sys;
use crate::timed::{Wait, Wakeup, wait_as};
use crate::wake::drain;

/// The outcome of [`ControllerPorts::wait_state`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StateWait {
    /// The newest acceptable state; `None` if the deadline passed first.
    pub state: Option<PlantState>,
    /// States equal to the last one accepted, discarded.
    pub repeated: u32,
    /// States older than the last one accepted (same epoch), discarded.
    pub out_of_order: u32,
    /// How the wait got it (for [`Anticipation::observe`](crate::Anticipation::observe)).
    pub wakeup: Wakeup,
}

/// The controller process's ports on one instance: receives
/// [`PlantState`]s, publishes [`TorqueCommand`]s (mirror of
/// [`PlantPorts`](crate::PlantPorts)).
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
    /// Fails like [`PlantPorts::create`](crate::PlantPorts::create), with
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
        wake: impl Into<Wait>,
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
        let (state, wakeup) = wait_as(
            self.state_ready_fd,
            || drain(&self.state_ready),
            || poll(&mut out),
            deadline_ns,
            wake.into(),
        )?;
        out.state = state;
        out.wakeup = wakeup;
        Ok(out)
    }

    /// Publishes `t` (zero-copy), then notifies `torque-ready`. Same
    /// guarantees as
    /// [`PlantPorts::publish_state`](crate::PlantPorts::publish_state).
    pub fn publish_torque(&self, t: &TorqueCommand) -> Result<(), IpcError> {
        publish(&self.torque_pub, &self.torque_ready, t)
    }

    /// Connects to the plant's ports that exist now, as
    /// [`PlantPorts::connect_peers`](crate::PlantPorts::connect_peers).
    /// Call it after the first answer to a plant: a plant creates all its
    /// ports before it publishes.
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
