#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

mod error;
mod gate;
mod thin;

use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use foxglove::{Context, PartialMetadata, RawChannel, Schema, WebSocketServerHandle};

pub use error::LiveError;
pub use thin::{Thinner, period_ns};

/// Where the live view listens unless told otherwise: localhost only, on
/// the port the Foxglove app suggests for a WebSocket connection.
pub const DEFAULT_ADDR: SocketAddr = SocketAddr::V4(SocketAddrV4::new(Ipv4Addr::LOCALHOST, 8765));

/// How long [`LiveView::stop`] waits for clients to be closed, and then for
/// the runtime's threads, before it leaves them behind.
const STOP_GRACE: Duration = Duration::from_secs(1);

/// Settings of a [`LiveView`].
#[derive(Debug, Clone, PartialEq)]
pub struct LiveOptions {
    /// Most messages per second shown on each thinned channel, counted in
    /// log time (see [`LiveView::log`]). Finite, positive, at most 1e9.
    pub max_rate_hz: f64,
    /// The server's name, shown by the Foxglove app.
    pub name: String,
    /// Most clients served at a time; one more is answered `503` and
    /// closed. At least 1.
    pub max_clients: usize,
    /// Serve on an address that is not loopback (the whole network, with
    /// no authentication): refused unless set.
    pub allow_remote: bool,
}

/// [`LiveOptions::max_clients`] unless told otherwise: a few viewers.
pub const MAX_CLIENTS: usize = 4;

impl Default for LiveOptions {
    /// 50 Hz (smooth in a plot, 1/20 of a 1 kHz loop), named "flexloop",
    /// [`MAX_CLIENTS`] clients, loopback only.
    fn default() -> Self {
        Self {
            max_rate_hz: 50.0,
            name: "flexloop".into(),
            max_clients: MAX_CLIENTS,
            allow_remote: false,
        }
    }
}

/// A Foxglove WebSocket server with JSON channels, thinned for display.
///
/// It owns a tokio runtime with one worker thread (named `flexloop-live`)
/// that accepts clients and writes to their sockets; [`LiveView::log`]
/// only queues. Start and stop it from a plain thread, not from inside an
/// async runtime. Dropping it stops it, as [`LiveView::stop`] does.
#[derive(Debug)]
pub struct LiveView {
    context: Arc<Context>,
    server: Option<WebSocketServerHandle>,
    runtime: Option<tokio::runtime::Runtime>,
    local_addr: SocketAddr,
    period_ns: u64,
    gate: Arc<gate::Counts>,
}

/// One topic of a [`LiveView`], made by [`LiveView::channel`] or
/// [`LiveView::channel_unthinned`]. Messages are JSON and described by a
/// JSON Schema, which Foxglove decodes without plugins.
#[derive(Debug)]
pub struct LiveChannel {
    raw: Arc<RawChannel>,
    /// `None` for a channel that shows every message.
    thinner: Option<Thinner>,
}

impl LiveChannel {
    /// The channel's topic.
    pub fn topic(&self) -> &str {
        self.raw.topic()
    }

    /// Whether any client is subscribed to this channel now.
    pub fn has_subscribers(&self) -> bool {
        self.raw.has_sinks()
    }
}

impl LiveView {
    /// Listens on `addr` (port 0: any free port, see
    /// [`LiveView::local_addr`]) and serves clients in the background.
    ///
    /// # Errors
    /// [`LiveError::BadRate`] for a `max_rate_hz` that is not finite and
    /// in (0, 1e9]; [`LiveError::NoClients`] for `max_clients` 0;
    /// [`LiveError::NotLoopback`] for an address that is not loopback
    /// without `allow_remote`; [`LiveError::Runtime`] if the runtime's
    /// thread cannot start; [`LiveError::Bind`] if `addr` cannot be
    /// listened on; [`LiveError::Server`] if the SDK's server cannot start.
    pub fn start(addr: SocketAddr, options: LiveOptions) -> Result<Self, LiveError> {
        let period_ns =
            thin::period_ns(options.max_rate_hz).ok_or(LiveError::BadRate(options.max_rate_hz))?;
        if options.max_clients == 0 {
            return Err(LiveError::NoClients);
        }
        if !addr.ip().is_loopback() && !options.allow_remote {
            return Err(LiveError::NotLoopback(addr));
        }
        // One worker: a few clients at display rates need no more, and the
        // loops' machine may have two cores.
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("flexloop-live")
            .enable_all()
            .build()
            .map_err(LiveError::Runtime)?;
        // A context of its own, so that two views in one process (tests run
        // in parallel) never see each other's channels.
        let context = Context::new();
        // The front door on the address asked for (gate.rs), first: an
        // address in use fails before anything else starts.
        let listener = runtime
            .block_on(tokio::net::TcpListener::bind(addr))
            .map_err(|source| LiveError::Bind { addr, source })?;
        let local_addr = listener
            .local_addr()
            .map_err(|source| LiveError::Bind { addr, source })?;
        // Started inside our runtime, the server spawns its tasks there
        // rather than on the SDK's own runtime (one thread per core). It
        // listens on loopback only, behind the gate; the address the
        // SDK is given joins host and port as text.
        let server = runtime
            .block_on(
                context
                    .websocket_server()
                    .name(options.name)
                    .bind(Ipv4Addr::LOCALHOST.to_string(), 0)
                    .start(),
            )
            .map_err(LiveError::Server)?;
        let inner = SocketAddr::from((Ipv4Addr::LOCALHOST, server.port()));
        let counts = Arc::new(gate::Counts::default());
        runtime.spawn(gate::serve(
            listener,
            inner,
            options.max_clients,
            Arc::clone(&counts),
        ));
        Ok(Self {
            context,
            server: Some(server),
            runtime: Some(runtime),
            local_addr,
            period_ns,
            gate: counts,
        })
    }

    /// The address the view listens on, with the port it was given when
    /// started on port 0. Foxglove connects to `ws://` and this address.
    pub fn local_addr(&self) -> SocketAddr {
        self.local_addr
    }

    /// How many clients are connected now.
    pub fn client_count(&self) -> usize {
        self.server.as_ref().map_or(0, |s| s.client_count())
    }

    /// How many clients were turned away, [`LiveOptions::max_clients`]
    /// being served.
    pub fn refused_clients(&self) -> u64 {
        self.gate.refused.load(Ordering::Relaxed)
    }

    /// A channel on `topic` whose messages are shown at most
    /// [`LiveOptions::max_rate_hz`] times per second of log time: for
    /// streams at the loop rate (state, torque, latency).
    ///
    /// `schema_name` names the message type in Foxglove (for example
    /// `flexloop.State`; a `foxglove.*` name of a well-known type lets
    /// the 3D panel draw it) and `json_schema` is its JSON Schema.
    /// Clients already connected are told of the channel at once.
    ///
    /// # Errors
    /// [`LiveError::DuplicateTopic`] if this view has `topic` already,
    /// [`LiveError::BadSchema`] if `json_schema` is not JSON.
    pub fn channel(
        &self,
        topic: &str,
        schema_name: &str,
        json_schema: &str,
    ) -> Result<LiveChannel, LiveError> {
        self.make_channel(topic, schema_name, json_schema, Some(self.period_ns))
    }

    /// A channel on `topic` that shows every message logged on it: for
    /// events (mode changes, misses, the configuration), which are rare and
    /// each matter. Arguments and errors as for [`LiveView::channel`].
    pub fn channel_unthinned(
        &self,
        topic: &str,
        schema_name: &str,
        json_schema: &str,
    ) -> Result<LiveChannel, LiveError> {
        self.make_channel(topic, schema_name, json_schema, None)
    }

    /// A channel on `topic` that shows every message logged on it, in
    /// protobuf: `schema_name` is the message type's full name (for
    /// example `foxglove.SceneUpdate`, which the 3D panel draws) and
    /// `descriptor` its serialized `FileDescriptorSet` (the Foxglove SDK's
    /// `Encode::get_schema` gives it for the well-known types). The caller
    /// thins it, if it needs thinning.
    ///
    /// # Errors
    /// [`LiveError::DuplicateTopic`] if this view has `topic` already.
    pub fn channel_protobuf(
        &self,
        topic: &str,
        schema_name: &str,
        descriptor: &[u8],
    ) -> Result<LiveChannel, LiveError> {
        self.protobuf(topic, schema_name, descriptor, None)
    }

    /// A protobuf channel as [`LiveView::channel_protobuf`], thinned as
    /// [`LiveView::channel`] is: for per-period streams in protobuf.
    ///
    /// # Errors
    /// [`LiveError::DuplicateTopic`] if this view has `topic` already.
    pub fn channel_protobuf_thinned(
        &self,
        topic: &str,
        schema_name: &str,
        descriptor: &[u8],
    ) -> Result<LiveChannel, LiveError> {
        self.protobuf(topic, schema_name, descriptor, Some(self.period_ns))
    }

    fn protobuf(
        &self,
        topic: &str,
        schema_name: &str,
        descriptor: &[u8],
        period_ns: Option<u64>,
    ) -> Result<LiveChannel, LiveError> {
        let schema = Schema::new(schema_name, "protobuf", descriptor.to_vec());
        self.build(topic, "protobuf", schema, period_ns)
    }

    fn make_channel(
        &self,
        topic: &str,
        schema_name: &str,
        json_schema: &str,
        period_ns: Option<u64>,
    ) -> Result<LiveChannel, LiveError> {
        serde_json::from_str::<serde_json::Value>(json_schema).map_err(|source| {
            LiveError::BadSchema {
                topic: topic.into(),
                source,
            }
        })?;
        let schema = Schema::new(schema_name, "jsonschema", json_schema.as_bytes().to_vec());
        self.build(topic, "json", schema, period_ns)
    }

    fn build(
        &self,
        topic: &str,
        message_encoding: &str,
        schema: Schema,
        period_ns: Option<u64>,
    ) -> Result<LiveChannel, LiveError> {
        if self.context.get_channel_by_topic(topic).is_some() {
            return Err(LiveError::DuplicateTopic(topic.into()));
        }
        let raw = self
            .context
            .channel_builder(topic)
            .message_encoding(message_encoding)
            .schema(schema)
            .build_raw()
            .expect("the message encoding is set");
        Ok(LiveChannel {
            raw,
            thinner: period_ns.map(Thinner::new),
        })
    }

    /// Shows `json` (one message of the channel's schema: JSON, or
    /// protobuf bytes on a [`LiveView::channel_protobuf`]) to every client
    /// subscribed to `channel`, stamped with `log_time_ns` (nanoseconds;
    /// Foxglove reads them as since the Unix epoch, so use one time base
    /// for all channels). Returns whether the message passed thinning.
    ///
    /// On a thinned channel, log time is cut into slots of `1 /
    /// max_rate_hz` from time zero and the first message of each slot is
    /// shown, the rest of the slot dropped: 1,000 messages 1 ms apart show
    /// as 50 at 50 Hz, whatever the wall clock did. The decision depends on
    /// log times only. A log time that goes backwards starts thinning anew.
    ///
    /// Never waits for a client: each client has a queue of 1,024 messages
    /// in the SDK, and when a client reads too slowly its oldest queued
    /// messages are dropped to make room. With no subscriber the message is
    /// dropped at once. The cost per shown message and client is one copy of
    /// `json` into a frame.
    pub fn log(&self, channel: &LiveChannel, log_time_ns: u64, json: &[u8]) -> bool {
        if let Some(thinner) = &channel.thinner
            && !thinner.admit(log_time_ns)
        {
            return false;
        }
        channel
            .raw
            .log_with_meta(json, PartialMetadata::with_log_time(log_time_ns));
        true
    }

    /// Closes every client's connection and stops the server's thread,
    /// waiting at most about two seconds for them.
    pub fn stop(mut self) {
        self.shut_down();
    }

    fn shut_down(&mut self) {
        let Some(runtime) = self.runtime.take() else {
            return;
        };
        if let Some(server) = self.server.take() {
            let closing = server.stop();
            // A bounded wait: a client stuck in a full socket must not hold
            // up the recorder's exit.
            runtime.block_on(async {
                let _ = tokio::time::timeout(STOP_GRACE, closing.wait()).await;
            });
        }
        runtime.shutdown_timeout(STOP_GRACE);
    }
}

impl Drop for LiveView {
    fn drop(&mut self) {
        self.shut_down();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The recorder may log from several threads and hand the view between
    /// them.
    #[test]
    fn the_view_and_its_channels_are_send_and_sync() {
        fn send_sync<T: Send + Sync>() {}
        send_sync::<LiveView>();
        send_sync::<LiveChannel>();
    }

    #[test]
    fn the_default_address_is_localhost_8765() {
        assert_eq!(DEFAULT_ADDR, "127.0.0.1:8765".parse().unwrap());
    }
}
