//! [`PlantPorts`]: the plant process's ports, and what its wait for a
//! torque returns.

use core::cell::Cell;
use core::fmt::Debug;

use flexloop_msgs::{PeriodRecord, PlantState, RunEvent, TorqueCommand};
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;

use crate::error::{IpcError, Role};
use crate::event::EventPublisher;
use crate::io::{connect_all, publish, receive_err, send};
use crate::node::create_node;
use crate::pooled::Svc;
use crate::service::{
    Names, SUBSCRIBER_BUFFER, create_listener, create_notifier, create_publisher, create_subscriber,
};
use crate::sys;
use crate::timed::{Wait, Wakeup, wait_as};
use crate::wake::drain;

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
    /// How the wait got it (for [`Anticipation::observe`](crate::Anticipation::observe)).
    pub wakeup: Wakeup,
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
    /// With [`WakeStrategy::Spin`](crate::WakeStrategy::Spin) and no deadline it spins until the torque
    /// comes. No allocation, lock, log or panic.
    pub fn wait_torque(
        &self,
        want: AwaitedTorque,
        deadline_ns: Option<u64>,
        wake: impl Into<Wait>,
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
        let (torque, wakeup) = wait_as(
            self.torque_ready_fd,
            || drain(&self.torque_ready),
            || poll(&mut out),
            deadline_ns,
            wake.into(),
        )?;
        out.torque = torque;
        out.wakeup = wakeup;
        Ok(out)
    }

    /// Torques discarded (of any kind) by all `wait_torque` calls so far.
    pub fn stale_torques(&self) -> u64 {
        self.stale_total.get()
    }
}
