//! The recorder process's body, shared by `flexloop-recorder` and by
//! `flexloop recorder`, which `flexloop run` starts.

use anyhow::{Result, bail};
use clap::Args;
use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;

/// What the recorder takes.
#[derive(Debug, Clone, Args)]
pub struct RecorderArgs {
    /// iceoryx2 instance of the run to record.
    #[arg(long, default_value = "default")]
    pub instance: String,
    /// The MCAP file to write.
    #[arg(long, default_value = "results/run.mcap")]
    pub out: PathBuf,
    /// Sleep between polls when nothing arrived, ms (the subscriber
    /// buffers hold 4 s at 1 kHz).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u64).range(1..=1000))]
    pub poll_ms: u64,
    /// Let the file grow to at most this many bytes: writes beyond fail as
    /// on a full disk (to try that failure).
    #[arg(long, hide = true)]
    pub max_bytes: Option<u64>,
    /// The 3D scene.
    #[command(flatten)]
    pub scene: SceneArgs,
    /// The live view.
    #[command(flatten)]
    pub live: LiveArgs,
    /// Splitting and retention.
    #[command(flatten)]
    pub split: SplitArgs,
}

/// A recording in pieces, and which to keep (`flexloop run` and the
/// recorder take the same flags). Split, the recording is the directory
/// `run.mcap.d` of pieces `run-000000.mcap`, ..., each a whole MCAP file.
#[derive(Debug, Clone, Default, Args)]
pub struct SplitArgs {
    /// Start a new piece once one holds this many bytes (at least 16384).
    #[arg(long, value_name = "BYTES", value_parser = clap::value_parser!(u64).range(16384..))]
    pub split_bytes: Option<u64>,
    /// Start a new piece every this many seconds of log time.
    #[arg(long, value_name = "S", value_parser = positive_s)]
    pub split_seconds: Option<f64>,
    /// Keep the newest N pieces (the one being written counted); older
    /// ones are deleted as new ones close.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub keep_pieces: Option<u64>,
    /// Keep the newest closed pieces that total at most this many bytes
    /// (the one being written comes on top).
    #[arg(long, value_name = "BYTES", value_parser = clap::value_parser!(u64).range(1..))]
    pub keep_bytes: Option<u64>,
}

impl SplitArgs {
    /// The recorder's options; retention without splitting is bad input.
    ///
    /// # Errors
    /// `--keep-*` without `--split-*`.
    pub fn options(&self) -> Result<(flexloop_recorder::Split, flexloop_recorder::Keep)> {
        let split = flexloop_recorder::Split {
            bytes: self.split_bytes,
            seconds: self.split_seconds,
        };
        let keep = flexloop_recorder::Keep {
            pieces: self.keep_pieces,
            bytes: self.keep_bytes,
        };
        if keep != flexloop_recorder::Keep::default() && !split.is_split() {
            return Err(crate::BadInput::wrap(anyhow::anyhow!(
                "--keep-pieces and --keep-bytes need --split-bytes or --split-seconds"
            )));
        }
        Ok((split, keep))
    }

    /// The flags that give `split` and `keep` (for a child's command line).
    pub fn flags(split: &flexloop_recorder::Split, keep: &flexloop_recorder::Keep) -> Vec<String> {
        let mut a = Vec::new();
        if let Some(n) = split.bytes {
            a.push(format!("--split-bytes={n}"));
        }
        if let Some(s) = split.seconds {
            a.push(format!("--split-seconds={s}"));
        }
        if let Some(n) = keep.pieces {
            a.push(format!("--keep-pieces={n}"));
        }
        if let Some(n) = keep.bytes {
            a.push(format!("--keep-bytes={n}"));
        }
        a
    }
}

fn positive_s(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("`{s}` is not a positive time in s")),
    }
}

/// The live view: the recording's channels served over the Foxglove
/// WebSocket protocol while the run goes (`flexloop run --live` and the
/// recorder take the same flags).
#[derive(Debug, Clone, Args)]
pub struct LiveArgs {
    /// Serve the run live at ADDR (default 127.0.0.1:8765) for Foxglove:
    /// Open connection, Foxglove WebSocket, ws://ADDR.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
    pub live: Option<SocketAddr>,
    /// The live view's rate for the per-period channels (state, torque,
    /// latency), Hz; events pass whole.
    #[arg(long, default_value_t = 50.0, value_parser = positive_hz, requires = "live")]
    pub live_rate_hz: f64,
    /// Let --live serve an address that is not loopback (0.0.0.0, a
    /// network interface): the run's telemetry to every host that can
    /// reach this one, with no authentication (docs/recording.md).
    #[arg(long, requires = "live")]
    pub live_allow_remote: bool,
}

/// The 3D scene for Foxglove's 3D panel, and how the per-period channels
/// are written (`flexloop run` and the recorder take the same flags).
#[derive(Debug, Clone, Args)]
pub struct SceneArgs {
    /// Most arm frames per second of the 3D scene (/flexloop/scene/*), in
    /// the file and the live view alike.
    #[arg(long, default_value_t = 50.0, value_parser = positive_hz)]
    pub scene_rate_hz: f64,
    /// Leave the 3D scene out of the recording and the live view.
    #[arg(long)]
    pub no_scene: bool,
    /// The per-period channels (state, torque, latency) in `protobuf`
    /// (the schemas in the file; about half the bytes) or `json` (as
    /// recordings were before). Both are read by `flexloop report`, `top`
    /// and Foxglove.
    #[arg(long, default_value = "protobuf", value_name = "ENCODING")]
    pub encoding: flexloop_recorder::Encoding,
}

fn positive_hz(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("`{s}` is not a positive rate in Hz")),
    }
}

/// Records until SIGINT or SIGTERM; prints `ready` on stdout once
/// subscribed (the launcher starts the loops then).
pub fn recorder(a: &RecorderArgs) -> Result<()> {
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        crate::results::ensure_writable_dir(dir).map_err(crate::BadInput::wrap)?;
    }
    let (split, keep) = a.split.options()?;
    let opts = flexloop_recorder::Options {
        instance: a.instance.clone(),
        path: a.out.clone(),
        poll_ms: a.poll_ms,
        max_bytes: a.max_bytes,
        scene_rate_hz: a.scene.scene_rate_hz,
        split,
        keep,
        encoding: a.scene.encoding,
    };
    let ready = || {
        let mut out = std::io::stdout();
        let _ = writeln!(out, "ready");
        let _ = out.flush();
    };
    let live = match a.live.live {
        Some(addr) => {
            let options = flexloop_recorder::LiveOptions {
                max_rate_hz: a.live.live_rate_hz,
                allow_remote: a.live.live_allow_remote,
                ..flexloop_recorder::LiveOptions::default()
            };
            let sink = flexloop_recorder::LiveSink::start(addr, options, a.scene.encoding)
                .map_err(crate::BadInput::wrap)?;
            if !addr.ip().is_loopback() {
                eprintln!(
                    "flexloop-recorder: warning: the live view on {addr} serves the run's telemetry, unauthenticated, to every host that can reach this one"
                );
            }
            eprintln!(
                "flexloop-recorder: live view on ws://{} (Foxglove: Open connection, Foxglove WebSocket)",
                sink.local_addr()
            );
            Some(Box::new(sink) as Box<dyn flexloop_recorder::Sink>)
        }
        None => None,
    };
    let geometry: Option<std::sync::Arc<flexloop_recorder::GeometryFactory>> =
        (!a.scene.no_scene).then(|| std::sync::Arc::new(crate::scene::geometry) as _);
    let o = flexloop_recorder::record(&opts, ready, live, geometry)?;
    let c = &o.counts;
    eprintln!(
        "flexloop-recorder: {} records ({} lost), {} torques ({} lost), {} events ({} lost), {} messages not written, {:.2} s CPU; {}",
        c.records,
        c.records_lost,
        c.torques,
        c.torques_lost,
        c.events,
        c.events_lost,
        c.messages_not_written,
        flexloop_rt::cpu_time().total_s(),
        split.recording_path(&a.out).display()
    );
    if let Some(e) = o.receive_error {
        bail!("stopped recording: {e}; the file is closed with what it had");
    }
    if let Some(e) = o.write_error {
        bail!("the recording is incomplete: {e}");
    }
    Ok(())
}
