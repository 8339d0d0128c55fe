//! Why a live view or one of its channels could not be made.

use std::fmt;
use std::net::SocketAddr;

/// An error from [`LiveView::start`](crate::LiveView::start) or
/// [`LiveView::channel`](crate::LiveView::channel). Each prints as one line
/// fit for stderr.
#[derive(Debug)]
pub enum LiveError {
    /// `max_rate_hz` was not a finite, positive rate of at most 1 GHz.
    BadRate(f64),
    /// The live view's tokio runtime could not be made (threads, epoll).
    Runtime(std::io::Error),
    /// The view could not listen on the address (in use, not ours, no
    /// permission).
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// What the system reported.
        source: std::io::Error,
    },
    /// The SDK's WebSocket server (behind the view's own listener, on
    /// loopback) could not start.
    Server(foxglove::FoxgloveError),
    /// An address that is not loopback, without
    /// [`LiveOptions::allow_remote`](crate::LiveOptions::allow_remote).
    NotLoopback(SocketAddr),
    /// `max_clients` was 0.
    NoClients,
    /// A channel with this topic already exists on this view.
    DuplicateTopic(String),
    /// The channel's JSON Schema is not JSON.
    BadSchema {
        /// The channel's topic.
        topic: String,
        /// Where the schema text fails to parse.
        source: serde_json::Error,
    },
}

impl fmt::Display for LiveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadRate(rate) => write!(
                f,
                "live view: max rate {rate} Hz is not a finite rate in (0, 1e9] Hz"
            ),
            Self::Runtime(e) => write!(f, "live view: cannot start its runtime: {e}"),
            Self::Bind { addr, source } => {
                write!(f, "live view: cannot serve on {addr}: {source}")
            }
            Self::Server(e) => write!(f, "live view: cannot start the server: {e}"),
            Self::NotLoopback(addr) => write!(
                f,
                "live view: {addr} is not a loopback address: it would serve the run to the network, unauthenticated; allow it explicitly (--live-allow-remote) or use 127.0.0.1"
            ),
            Self::NoClients => write!(f, "live view: it must serve at least 1 client"),
            Self::DuplicateTopic(topic) => {
                write!(f, "live view: a channel {topic} already exists")
            }
            Self::BadSchema { topic, source } => {
                write!(
                    f,
                    "live view: the JSON Schema of {topic} is not JSON: {source}"
                )
            }
        }
    }
}

// The cause is part of the one-line message, so `source` stays `None`:
// printing the chain (`{e:#}` through anyhow) would repeat it.
impl std::error::Error for LiveError {}
