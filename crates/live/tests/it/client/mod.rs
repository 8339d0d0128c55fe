//! A minimal Foxglove WebSocket client for the tests: blocking tungstenite
//! over loopback, every read bounded by a timeout so a test fails instead
//! of hanging.

#![allow(dead_code)] // Each test file uses a part.

use std::collections::HashMap;
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use flexloop_live::{LiveChannel, LiveView};
use serde_json::{Value, json};
use tungstenite::client::IntoClientRequest;
use tungstenite::http::HeaderValue;
use tungstenite::{Message, WebSocket};

/// The subprotocol the Foxglove SDK's server speaks (the Foxglove WebSocket
/// protocol, v1 framing with schemas inline in `advertise`).
pub const SUBPROTOCOL: &str = "foxglove.sdk.v1";

/// The longest any single read or the whole of a wait may take. Generous:
/// the machine is shared; the tests never measure time, they only refuse
/// to wait forever.
pub const TIMEOUT: Duration = Duration::from_secs(30);

/// Opcode of a server's binary message-data frame.
const MESSAGE_DATA: u8 = 0x01;

/// One binary message-data frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Data {
    pub subscription: u32,
    pub log_time_ns: u64,
    pub payload: Vec<u8>,
}

/// A channel as the server advertised it.
#[derive(Debug, Clone)]
pub struct Advertised {
    pub id: u64,
    pub json: Value,
}

pub struct Client {
    ws: WebSocket<TcpStream>,
}

/// A WebSocket handshake with `addr` offering the SDK's subprotocol;
/// `None` if the server turns it down.
fn handshake(
    addr: SocketAddr,
) -> Option<(
    WebSocket<TcpStream>,
    tungstenite::handshake::client::Response,
)> {
    let stream = TcpStream::connect_timeout(&addr, TIMEOUT).expect("connect");
    stream.set_read_timeout(Some(TIMEOUT)).unwrap();
    stream.set_write_timeout(Some(TIMEOUT)).unwrap();
    let mut request = format!("ws://{addr}/").into_client_request().unwrap();
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        HeaderValue::from_static(SUBPROTOCOL),
    );
    tungstenite::client(request, stream).ok()
}

impl Client {
    /// [`Client::connect`], or `None` if the server turns the handshake
    /// down.
    pub fn connect_or_none(addr: SocketAddr) -> Option<Self> {
        let (ws, response) = handshake(addr)?;
        assert_eq!(
            response.headers().get("Sec-WebSocket-Protocol").unwrap(),
            SUBPROTOCOL
        );
        Some(Self { ws })
    }

    /// Connects to `addr`, offering the SDK's subprotocol, and checks the
    /// server chose it.
    pub fn connect(addr: SocketAddr) -> Self {
        Self::connect_or_none(addr).expect("WebSocket handshake")
    }

    /// The next text or binary frame (pings are answered by tungstenite).
    fn next_frame(&mut self) -> Message {
        loop {
            match self.ws.read().expect("read a frame within the timeout") {
                m @ (Message::Text(_) | Message::Binary(_)) => return m,
                Message::Close(c) => panic!("server closed the connection: {c:?}"),
                _ => {}
            }
        }
    }

    /// Reads text frames until one with `"op": op`, skipping others (a
    /// status, say); panics on a binary frame or after [`TIMEOUT`].
    pub fn expect_op(&mut self, op: &str) -> Value {
        let deadline = Instant::now() + TIMEOUT;
        while Instant::now() < deadline {
            match self.next_frame() {
                Message::Text(text) => {
                    let value: Value = serde_json::from_str(&text).expect("JSON text frame");
                    if value["op"] == op {
                        return value;
                    }
                }
                other => panic!("expected {op}, got {other:?}"),
            }
        }
        panic!("no {op} within {TIMEOUT:?}");
    }

    /// Reads `advertise` messages until every topic in `topics` was
    /// advertised; returns them by topic.
    pub fn expect_advertised(&mut self, topics: &[&str]) -> HashMap<String, Advertised> {
        let mut seen = HashMap::new();
        while !topics.iter().all(|t| seen.contains_key(*t)) {
            let advertise = self.expect_op("advertise");
            for channel in advertise["channels"].as_array().expect("channels") {
                let topic = channel["topic"].as_str().expect("topic").to_string();
                let id = channel["id"].as_u64().expect("id");
                seen.insert(
                    topic,
                    Advertised {
                        id,
                        json: channel.clone(),
                    },
                );
            }
        }
        seen
    }

    /// The protocol's subscribe handshake: `(subscription id, channel id)`
    /// pairs.
    pub fn subscribe(&mut self, subscriptions: &[(u32, u64)]) {
        let list: Vec<Value> = subscriptions
            .iter()
            .map(|&(id, channel)| json!({ "id": id, "channelId": channel }))
            .collect();
        let message = json!({ "op": "subscribe", "subscriptions": list });
        self.ws
            .send(Message::Text(message.to_string().into()))
            .expect("send subscribe");
    }

    /// The next binary message-data frame, skipping text frames.
    pub fn next_data(&mut self) -> Data {
        loop {
            if let Message::Binary(bytes) = self.next_frame() {
                assert!(bytes.len() >= 13, "message data too short: {bytes:?}");
                assert_eq!(bytes[0], MESSAGE_DATA, "opcode");
                return Data {
                    subscription: u32::from_le_bytes(bytes[1..5].try_into().unwrap()),
                    log_time_ns: u64::from_le_bytes(bytes[5..13].try_into().unwrap()),
                    payload: bytes[13..].to_vec(),
                };
            }
        }
    }

    /// Message-data frames up to and including the first one on
    /// subscription `last`.
    pub fn data_until(&mut self, last: u32) -> Vec<Data> {
        let mut frames = Vec::new();
        loop {
            let frame = self.next_data();
            let done = frame.subscription == last;
            frames.push(frame);
            if done {
                return frames;
            }
        }
    }
}

/// An unthinned channel whose one message marks the end of what a test
/// logged: frames reach a client in the order logged, so everything before
/// it has arrived (or was dropped) when it arrives.
pub fn end_channel(live: &LiveView) -> LiveChannel {
    live.channel_unthinned("/end", "flexloop.End", r#"{"type":"object"}"#)
        .unwrap()
}

/// Connects to `live`, waits for `channels` to be advertised, subscribes to
/// them with subscription ids 1, 2, ... in the order given, and waits until
/// the view has the subscriptions. Returns the advertisements by topic.
pub fn subscribed(
    live: &LiveView,
    channels: &[&LiveChannel],
) -> (Client, HashMap<String, Advertised>) {
    let mut client = Client::connect(live.local_addr());
    let topics: Vec<&str> = channels.iter().map(|c| c.topic()).collect();
    let advertised = client.expect_advertised(&topics);
    let subscriptions: Vec<(u32, u64)> = (1..)
        .zip(&topics)
        .map(|(id, topic)| (id, advertised[*topic].id))
        .collect();
    client.subscribe(&subscriptions);
    wait_until("subscribed", || {
        channels.iter().all(|c| c.has_subscribers())
    });
    (client, advertised)
}

/// Waits until `ready()` holds, polling; panics after [`TIMEOUT`]. For the
/// server to have processed a subscribe, which it does asynchronously.
pub fn wait_until(what: &str, ready: impl Fn() -> bool) {
    let deadline = Instant::now() + TIMEOUT;
    while !ready() {
        assert!(Instant::now() < deadline, "not {what} within {TIMEOUT:?}");
        std::thread::sleep(Duration::from_millis(5));
    }
}
