//! What the loops announce on their event services as it happens, for the
//! recorder: best effort (a failed publish never ends a loop) and
//! allocation-free (fixed-size [`RunEvent`]s).

use flexloop_ipc::EventPublisher;
use flexloop_msgs::{RunEvent, event_kind};

/// Publishes one event without text; a failure is ignored (the recorder
/// sees the missing event number).
pub(crate) fn event(
    events: &EventPublisher,
    source: u32,
    kind: u32,
    cycle: u64,
    t: f64,
    value: f64,
) {
    let _ = events.publish(&RunEvent::new(source, kind, cycle, t, value));
}

/// Publishes `text` (the run's configuration, JSON) as consecutive
/// [`event_kind::CONFIG`] events; nothing if it is empty. Before the
/// handshake.
pub(crate) fn config(events: &EventPublisher, source: u32, text: &str) {
    let mut rest = text;
    while !rest.is_empty() {
        let mut e = RunEvent::new(source, event_kind::CONFIG, 0, 0.0, 0.0);
        let n = e.set_text(rest);
        if n == 0 {
            break;
        }
        let _ = events.publish(&e);
        rest = &rest[n..];
    }
}
