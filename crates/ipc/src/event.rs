//! [`EventPublisher`]: a loop's numbered, time-stamped [`RunEvent`]s.

use core::cell::Cell;
use core::fmt::Debug;

use flexloop_msgs::RunEvent;
use iceoryx2::port::publisher::Publisher;

use crate::error::IpcError;
use crate::io::send;
use crate::pooled::Svc;
use crate::sys;

/// A loop's publisher of [`RunEvent`]s (`flexloop/<instance>/plant-events`
/// or `controller-events`), read by the recorder. It numbers the events
/// and stamps their time; no wake-up, no allocation after the first
/// publish, never blocks.
pub struct EventPublisher {
    // Read by the ports' `connect_peers`.
    pub(crate) publisher: Publisher<Svc, RunEvent, ()>,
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

    pub(crate) fn new(publisher: Publisher<Svc, RunEvent, ()>) -> Self {
        Self {
            publisher,
            next: Cell::new(0),
        }
    }
}
