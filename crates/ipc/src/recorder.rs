//! [`RecorderPorts`]: the recorder's read-only view of an instance.

use core::fmt::Debug;

use flexloop_msgs::{PeriodRecord, RunEvent, TorqueCommand};
use iceoryx2::node::Node;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::ZeroCopySend;

use crate::error::{IpcError, Role};
use crate::io::receive_err;
use crate::node::create_node;
use crate::pooled::Svc;
use crate::service::{
    EVENT_BUFFER, Names, RECORDER_BUFFER, ServiceShape, create_subscriber, open_pubsub,
};
use iceoryx2::service::port_factory::PortFactory;

/// The recorder's ports on one instance: subscribers, with deep buffers,
/// to `flexloop/<instance>/torque`, `record`, `plant-events` and
/// `controller-events`. It reads at its own pace; the publishers never
/// wait for it (safe overflow: a full buffer loses its oldest sample,
/// which the recorder sees as a gap in the sequence numbers).
///
/// Create it before the plant and controller end their handshake: they
/// connect to the subscribers that exist then, and a subscriber that
/// appears later makes their next publish connect to it, which allocates
/// inside their loop. One recorder per instance.
pub struct RecorderPorts {
    torque: Subscriber<Svc, TorqueCommand, ()>,
    record: Subscriber<Svc, PeriodRecord, ()>,
    plant_events: Subscriber<Svc, RunEvent, ()>,
    controller_events: Subscriber<Svc, RunEvent, ()>,
    instance: String,
    late: bool,
    _node: Node<Svc>,
}

impl Debug for RecorderPorts {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("RecorderPorts")
            .field("instance", &self.instance)
            .finish_non_exhaustive()
    }
}

/// Everything that arrived since the last [`RecorderPorts::drain`].
// Handed to a callback by value, one at a time; boxing would allocate.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Recorded {
    /// A controller's torque.
    Torque(TorqueCommand),
    /// The plant's record of one period.
    Record(PeriodRecord),
    /// An event of the plant or the controller.
    Event(RunEvent),
}

impl RecorderPorts {
    /// Opens (or creates) the instance's services and subscribes to them.
    /// Fails with [`IpcError::AlreadyRunning`] if another recorder holds
    /// the instance.
    pub fn create(instance: &str) -> Result<Self, IpcError> {
        let names = Names::new(instance)?;
        let role = Role::Recorder;
        let node = create_node(role)?;
        // Publishers already there: the loops are running (or waiting
        // for each other).
        let late = open_pubsub::<PeriodRecord>(&node, &names.record)?
            .dynamic_config()
            .number_of_publishers()
            > 0
            || open_pubsub::<TorqueCommand>(&node, &names.torque)?
                .dynamic_config()
                .number_of_publishers()
                > 0;
        let sub = |s| create_subscriber::<PeriodRecord>(role, &names, &node, s, RECORDER_BUFFER);
        let record = sub(&names.record)?;
        let torque = create_subscriber::<TorqueCommand>(
            role,
            &names,
            &node,
            &names.torque,
            RECORDER_BUFFER,
        )?;
        let ev = |s| create_subscriber::<RunEvent>(role, &names, &node, s, EVENT_BUFFER);
        let plant_events = ev(&names.plant_events)?;
        let controller_events = ev(&names.controller_events)?;
        Ok(Self {
            torque,
            record,
            plant_events,
            controller_events,
            instance: names.instance,
            late,
            _node: node,
        })
    }

    /// Whether the plant or the controller had published on the instance
    /// before this recorder subscribed. If their loop had begun, their
    /// next publish connects to it, which allocates inside the loop
    /// (their summaries count it): start the recorder first.
    pub fn joined_running_loops(&self) -> bool {
        self.late
    }

    /// The instance name.
    pub fn instance(&self) -> &str {
        &self.instance
    }

    /// Hands every sample waiting in the buffers to `f`: events first (a
    /// configuration comes before the periods it configures), then
    /// records, then torques, each in publish order. Returns how many.
    pub fn drain(&self, mut f: impl FnMut(Recorded)) -> Result<usize, IpcError> {
        let mut n = drain_one(&self.plant_events, |e| f(Recorded::Event(e)))?;
        n += drain_one(&self.controller_events, |e| f(Recorded::Event(e)))?;
        n += drain_one(&self.record, |r| f(Recorded::Record(r)))?;
        n += drain_one(&self.torque, |t| f(Recorded::Torque(t)))?;
        Ok(n)
    }

    /// Connects to the publishers that exist now (iceoryx2 would do it on
    /// the next receive).
    pub fn connect(&self) -> Result<(), IpcError> {
        for p in [
            &self.torque as &dyn UpdateConnections,
            &self.record,
            &self.plant_events,
            &self.controller_events,
        ] {
            p.update_connections()
                .map_err(|_| IpcError::Connect("the recorder could not connect"))?;
        }
        Ok(())
    }
}

fn drain_one<T: Debug + ZeroCopySend + Copy + ServiceShape>(
    sub: &Subscriber<Svc, T, ()>,
    mut f: impl FnMut(T),
) -> Result<usize, IpcError> {
    let mut n = 0;
    loop {
        match sub.receive() {
            Ok(Some(sample)) => {
                let v = *sample.payload();
                drop(sample);
                f(v);
                n += 1;
            }
            Ok(None) => return Ok(n),
            Err(e) => return Err(IpcError::Receive(receive_err(e))),
        }
    }
}
