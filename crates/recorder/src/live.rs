//! The live view as a recording sink: every message the recorder writes
//! to the file is also offered to [`flexloop_live::LiveView`], which serves
//! it over the Foxglove WebSocket protocol, thinned for display.

use std::collections::BTreeMap;
use std::net::SocketAddr;

use anyhow::Result;
use flexloop_live::{LiveChannel, LiveOptions, LiveView};

use crate::channels::{ALL, Channel, Encoding};
use crate::sink::{OutMessage, Sink};

/// Serves the recording's channels live. The per-period streams (state,
/// torque, latency) are thinned to `max_rate_hz` by log time; events,
/// configurations, the recorder's status and the 3D scene (which the
/// recorder makes at its own scene rate) pass whole.
///
/// ```no_run
/// let encoding = flexloop_recorder::Encoding::default();
/// let options = flexloop_recorder::LiveOptions::default(); // 50 Hz, loopback
/// let live = flexloop_recorder::LiveSink::start("127.0.0.1:8765".parse()?, options, encoding)?;
/// println!("Foxglove: ws://{}", live.local_addr());
/// let opts = flexloop_recorder::Options {
///     instance: "lab1".into(),
///     path: "results/lab1/run.mcap".into(),
///     poll_ms: 2,
///     max_bytes: None,
///     scene_rate_hz: 50.0,
///     split: flexloop_recorder::Split::default(),
///     keep: flexloop_recorder::Keep::default(),
///     encoding,
/// };
/// flexloop_recorder::record(&opts, || {}, Some(Box::new(live)), None)?;
/// # Ok::<(), anyhow::Error>(())
/// ```
pub struct LiveSink {
    view: LiveView,
    channels: BTreeMap<Channel, LiveChannel>,
}

impl std::fmt::Debug for LiveSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveSink")
            .field("addr", &self.view.local_addr())
            .finish_non_exhaustive()
    }
}

impl LiveSink {
    /// Starts the server on `addr` (port 0: any free port) and advertises
    /// every channel of the recording.
    ///
    /// `options`: the view's rate, clients and whether it may serve
    /// beyond loopback ([`LiveOptions`]).
    ///
    /// # Errors
    /// The address cannot be bound, is not loopback without
    /// `allow_remote`, or the rate is not positive.
    pub fn start(addr: SocketAddr, options: LiveOptions, encoding: Encoding) -> Result<Self> {
        let view = LiveView::start(addr, options)?;
        let mut channels = BTreeMap::new();
        for c in ALL {
            let live = match c {
                Channel::State | Channel::Torque | Channel::Latency
                    if c.is_protobuf_in(encoding) =>
                {
                    let (_, _, descriptor) = c.declaration(encoding)?;
                    view.channel_protobuf_thinned(c.topic(), c.schema_name(), &descriptor)?
                }
                Channel::State | Channel::Torque | Channel::Latency => {
                    view.channel(c.topic(), c.schema_name(), &c.json_schema())?
                }
                Channel::Events | Channel::Config | Channel::Recorder | Channel::Windows => {
                    view.channel_unthinned(c.topic(), c.schema_name(), &c.json_schema())?
                }
                // Thinned already, at the recorder's scene rate.
                Channel::SceneArm | Channel::SceneDesired | Channel::SceneTipPath => {
                    view.channel_protobuf(c.topic(), c.schema_name(), &c.schema_data())?
                }
            };
            channels.insert(c, live);
        }
        Ok(Self { view, channels })
    }

    /// The address it serves on (the real port when started on port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.view.local_addr()
    }
}

impl Sink for LiveSink {
    fn message(&mut self, m: &OutMessage<'_>) -> Result<()> {
        // Never waits on a client: a slow one loses its oldest frames.
        if let Some(channel) = self.channels.get(&m.channel) {
            self.view.log(channel, m.log_time, m.data);
        }
        Ok(())
    }
}
