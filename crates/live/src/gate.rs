//! The live view's front door: it accepts clients on the address the user
//! asked for and passes at most [`LiveOptions::max_clients`] at a time
//! through to the Foxglove SDK's server, which listens on an ephemeral
//! loopback port of its own. The SDK has no limit of its own, and each
//! client costs a queue of up to 1,024 messages (the SDK's backlog) and a copy of every
//! message on the recorder's thread; one more is answered `503` and
//! closed. The bytes in between are copied as they are (display-rate
//! traffic: a copy is nothing beside the SDK's own).
//!
//! [`LiveOptions::max_clients`]: crate::LiveOptions::max_clients

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

use tokio::net::{TcpListener, TcpStream};

/// What the gate counts, shared with the [`crate::LiveView`].
#[derive(Debug, Default)]
pub(crate) struct Counts {
    /// Clients passed through now.
    pub active: AtomicUsize,
    /// Clients turned away so far.
    pub refused: AtomicU64,
}

/// Accepts on `listener` until the runtime stops, passing up to `max`
/// clients at a time to `server`.
pub(crate) async fn serve(
    listener: TcpListener,
    server: SocketAddr,
    max: usize,
    counts: Arc<Counts>,
) {
    while let Ok((client, _)) = listener.accept().await {
        if counts.active.load(Ordering::Relaxed) >= max {
            counts.refused.fetch_add(1, Ordering::Relaxed);
            // Best effort and never waiting: the client may not read.
            let _ = client.try_write(
                b"HTTP/1.1 503 Service Unavailable\r\nConnection: close\r\nContent-Length: 0\r\n\r\n",
            );
            continue;
        }
        counts.active.fetch_add(1, Ordering::Relaxed);
        let counts = Arc::clone(&counts);
        tokio::spawn(async move {
            pass(client, server).await;
            counts.active.fetch_sub(1, Ordering::Relaxed);
        });
    }
}

/// Copies both ways between `client` and a new connection to `server`
/// until either side closes.
async fn pass(mut client: TcpStream, server: SocketAddr) {
    let _ = client.set_nodelay(true);
    let Ok(mut inner) = TcpStream::connect(server).await else {
        return;
    };
    let _ = inner.set_nodelay(true);
    let _ = tokio::io::copy_bidirectional(&mut client, &mut inner).await;
}
