//! The live view through a real WebSocket client on loopback: the
//! protocol's handshake (serverInfo, advertise, subscribe), then binary
//! message-data frames carrying exactly what was logged, thinned by log
//! time.

use crate::client;

use client::{Client, end_channel, subscribed, wait_until};
use flexloop_live::{LiveChannel, LiveOptions, LiveView};

/// A run's start in Unix nanoseconds, on a 20 ms slot boundary, so that
/// the slots of a 50 Hz view begin at `T0 + k * 20 ms`.
const T0: u64 = 1_700_000_000_000_000_000;
const MS: u64 = 1_000_000;

const STATE_SCHEMA: &str = r#"{"type":"object","properties":{"i":{"type":"integer"},"q":{"type":"array","items":{"type":"number"}}}}"#;
const EVENT_SCHEMA: &str = r#"{"type":"object","properties":{"kind":{"type":"string"}}}"#;

/// A view on an ephemeral port (tests run in parallel).
fn start(max_rate_hz: f64) -> LiveView {
    let options = LiveOptions {
        max_rate_hz,
        name: "flexloop-test".into(),
        ..LiveOptions::default()
    };
    LiveView::start("127.0.0.1:0".parse().unwrap(), options).expect("start the live view")
}

/// The loop-rate stream: thinned.
fn state_channel(live: &LiveView) -> LiveChannel {
    live.channel("/state", "flexloop.State", STATE_SCHEMA)
        .unwrap()
}

/// The rare stream: every message shown.
fn events_channel(live: &LiveView) -> LiveChannel {
    live.channel_unthinned("/events", "flexloop.Event", EVENT_SCHEMA)
        .unwrap()
}

fn state_json(i: u64) -> Vec<u8> {
    format!(r#"{{"i":{i},"q":[{},{}]}}"#, i as f64 * 0.5, -(i as f64)).into_bytes()
}

#[test]
fn a_subscribed_client_receives_what_was_logged() {
    let live = start(50.0);
    let state = state_channel(&live);
    let events = events_channel(&live);
    assert_ne!(live.local_addr().port(), 0);

    let mut client = Client::connect(live.local_addr());
    let info = client.expect_op("serverInfo");
    assert_eq!(info["name"], "flexloop-test");
    let advertised = client.expect_advertised(&["/state", "/events"]);
    let channel = &advertised["/state"].json;
    assert_eq!(channel["encoding"], "json");
    assert_eq!(channel["schemaName"], "flexloop.State");
    assert_eq!(channel["schemaEncoding"], "jsonschema");
    assert_eq!(channel["schema"], STATE_SCHEMA);
    assert_eq!(advertised["/events"].json["schemaName"], "flexloop.Event");

    // Before anyone subscribes, nothing is sent (the next frame below is
    // the first logged after subscribing).
    assert!(live.log(&state, T0 - 100 * MS, &state_json(999)));

    client.subscribe(&[(7, advertised["/state"].id), (9, advertised["/events"].id)]);
    wait_until("subscribed", || {
        state.has_subscribers() && events.has_subscribers()
    });
    assert_eq!(live.client_count(), 1);

    let event = br#"{"kind":"safe mode"}"#;
    assert!(live.log(&state, T0, &state_json(0)));
    assert!(live.log(&events, T0 + 3, event));
    assert!(live.log(&state, T0 + 40 * MS, &state_json(40)));

    let first = client.next_data();
    assert_eq!(first.subscription, 7);
    assert_eq!(first.log_time_ns, T0);
    assert_eq!(first.payload, state_json(0));
    let second = client.next_data();
    assert_eq!(
        (second.subscription, second.log_time_ns, &second.payload[..]),
        (9, T0 + 3, &event[..])
    );
    let third = client.next_data();
    assert_eq!(third.subscription, 7);
    assert_eq!(third.log_time_ns, T0 + 40 * MS);
    assert_eq!(third.payload, state_json(40));

    // A channel made while a client is connected is advertised to it.
    let late = live
        .channel("/latency", "flexloop.Latency", r#"{"type":"object"}"#)
        .unwrap();
    let advertised_late = client.expect_advertised(&["/latency"]);
    assert_eq!(late.topic(), "/latency");
    assert_eq!(
        advertised_late["/latency"].json["schemaName"],
        "flexloop.Latency"
    );
    live.stop();
}

#[test]
fn a_1_khz_stream_shows_at_50_hz_by_log_time_and_events_are_not_thinned() {
    let live = start(50.0);
    let state = state_channel(&live);
    let events = events_channel(&live);
    let unwatched = live
        .channel_unthinned("/torque", "flexloop.Torque", r#"{"type":"object"}"#)
        .unwrap();
    let end = end_channel(&live);
    // Subscription ids 1, 2, 3; /torque is not subscribed to.
    let (mut client, _) = subscribed(&live, &[&state, &events, &end]);

    // 1,000 state messages 1 ms apart (one second of a 1 kHz loop), logged
    // as fast as the test can: the wall clock plays no part.
    let shown = (0..1000)
        .filter(|&i| live.log(&state, T0 + i * MS, &state_json(i)))
        .count();
    assert_eq!(shown, 50);
    // 500 events 1 ms apart all pass; with the 50 state messages and the
    // end mark they fit the SDK's per-client queue (1,024), so none can be
    // dropped for a slow reader either.
    for i in 0..500 {
        let json = format!(r#"{{"kind":"miss {i}"}}"#);
        assert!(live.log(&events, T0 + i * MS, json.as_bytes()));
        live.log(&unwatched, T0 + i * MS, b"{}");
    }
    live.log(&end, T0 + 2000 * MS, b"{}");

    let frames = client.data_until(3);
    let state_times: Vec<u64> = frames
        .iter()
        .filter(|f| f.subscription == 1)
        .map(|f| f.log_time_ns)
        .collect();
    let expected: Vec<u64> = (0..50).map(|k| T0 + k * 20 * MS).collect();
    assert_eq!(
        state_times, expected,
        "the first message of each 20 ms slot"
    );
    for frame in frames.iter().filter(|f| f.subscription == 1) {
        assert_eq!(frame.payload, state_json((frame.log_time_ns - T0) / MS));
    }
    let event_count = frames.iter().filter(|f| f.subscription == 2).count();
    assert_eq!(event_count, 500);
    assert_eq!(
        frames.len(),
        50 + 500 + 1,
        "nothing else, and nothing from the unsubscribed /torque"
    );
}

#[test]
fn the_rate_is_the_views_option() {
    let live = start(100.0);
    let state = state_channel(&live);
    let shown = (0..1000)
        .filter(|&i| live.log(&state, T0 + i * MS, &state_json(i)))
        .count();
    assert_eq!(shown, 100);
}
