//! A client that stops reading never blocks `log`: the SDK drops that
//! client's oldest queued messages, keeps the newest, and keeps the order.

use crate::client;

use std::sync::mpsc;

use client::{TIMEOUT, end_channel, subscribed};
use flexloop_live::{LiveOptions, LiveView};

/// Far more than the loopback socket buffers hold (here at most 32 MiB to
/// receive and 4 MiB to send, `net.ipv4.tcp_rmem` / `tcp_wmem`) plus the
/// SDK's queue of 1,024 messages: so some messages must be dropped.
const MESSAGES: u64 = 20_000;
const PAYLOAD_BYTES: usize = 8 * 1024;

fn payload(i: u64) -> Vec<u8> {
    // Valid JSON of a fixed size: the index, then padding.
    let head = format!(r#"{{"i":{i},"pad":""#);
    let mut json = head.into_bytes();
    json.resize(PAYLOAD_BYTES - 2, b'x');
    json.extend_from_slice(br#""}"#);
    json
}

fn index_of(payload: &[u8]) -> u64 {
    let value: serde_json::Value = serde_json::from_slice(payload).unwrap();
    value["i"].as_u64().unwrap()
}

#[test]
fn a_client_that_does_not_read_costs_the_logger_nothing_but_its_own_messages() {
    let live = LiveView::start("127.0.0.1:0".parse().unwrap(), LiveOptions::default()).unwrap();
    let bulk = live
        .channel_unthinned("/bulk", "flexloop.Bulk", r#"{"type":"object"}"#)
        .unwrap();
    let end = end_channel(&live);
    let (mut client, _) = subscribed(&live, &[&bulk, &end]);

    // The client reads nothing while 160 MB are logged. Logging happens on
    // another thread so that, if `log` blocked, this test would fail after
    // the timeout instead of hanging.
    let (done_tx, done_rx) = mpsc::channel();
    let logger = std::thread::spawn(move || {
        for i in 0..MESSAGES {
            live.log(&bulk, i, &payload(i));
        }
        live.log(&end, MESSAGES, b"{}");
        done_tx.send(()).unwrap();
        live
    });
    done_rx
        .recv_timeout(TIMEOUT)
        .expect("log returned for every message while the client did not read");
    let live = logger.join().unwrap();

    // Now the client reads what reached it.
    let frames = client.data_until(2);
    let indices: Vec<u64> = frames
        .iter()
        .filter(|f| f.subscription == 1)
        .map(|f| {
            assert_eq!(f.payload.len(), PAYLOAD_BYTES);
            assert_eq!(f.log_time_ns, index_of(&f.payload));
            f.log_time_ns
        })
        .collect();
    assert!(
        (indices.len() as u64) < MESSAGES,
        "some messages were dropped ({} of {MESSAGES} arrived)",
        indices.len()
    );
    assert!(indices.windows(2).all(|w| w[0] < w[1]), "order is kept");
    assert_eq!(
        indices.last(),
        Some(&(MESSAGES - 1)),
        "the newest message is never the one dropped"
    );
    // The client stays connected: it was slow, not misbehaving.
    assert_eq!(live.client_count(), 1);
    live.stop();
}
