//! The recorder process's loop: poll the instance's services, hand each
//! sample to the [`Recorder`], close a chunk every
//! [`FLUSH_EVERY_MS`](crate::FLUSH_EVERY_MS) ms, stop on SIGINT or SIGTERM.

use crate::pieces::{Keep, Pieces, Split};
use crate::recorder::{Counts, Recorder};
use crate::scene::GeometryFactory;
use crate::sink::Sink;
use anyhow::Result;
use flexloop_ipc::{IpcError, Recorded, RecorderPorts};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// What to record, where.
#[derive(Debug, Clone)]
pub struct Options {
    /// The iceoryx2 instance of the run.
    pub instance: String,
    /// The MCAP file to write.
    pub path: PathBuf,
    /// Sleep between polls when nothing arrived, ms.
    pub poll_ms: u64,
    /// Let the file grow to at most this many bytes; writes beyond fail as
    /// on a full disk (for trying that failure).
    pub max_bytes: Option<u64>,
    /// Most arm frames of the 3D scene per second of log time (with a
    /// geometry given to [`record`]).
    pub scene_rate_hz: f64,
    /// When to start a new piece (default: never, one file).
    pub split: Split,
    /// Which pieces to keep (default: all).
    pub keep: Keep,
    /// How the per-period channels are written (default: protobuf).
    pub encoding: crate::channels::Encoding,
}

/// What a recording came to.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The counts.
    pub counts: Counts,
    /// The first write error, if writing failed (the counts say what it
    /// cost).
    pub write_error: Option<String>,
    /// Why it stopped before a stop request, if receiving failed (the
    /// file was closed all the same).
    pub receive_error: Option<String>,
}

/// Records the instance to `opts.path` (or its pieces) until SIGINT or SIGTERM; calls
/// `ready` once subscribed and the file is open (the launcher starts the
/// loops only then). `extra` sinks (a live view) get every message too.
/// With `geometry`, the arm is drawn on the 3D scene's channels too.
pub fn record(
    opts: &Options,
    ready: impl FnOnce(),
    extra: Option<Box<dyn Sink>>,
    geometry: Option<Arc<GeometryFactory>>,
) -> Result<Outcome> {
    flexloop_ipc::quiet_iceoryx2_logs();
    let ports = RecorderPorts::create(&opts.instance)?;
    if ports.joined_running_loops() {
        eprintln!(
            "flexloop-recorder: warning: the loops of instance `{}` were running before the recorder: if their loop had begun, connecting to it allocates inside it (start the recorder first)",
            opts.instance
        );
    }
    // After the ports: iceoryx2 installs signal handlers of its own.
    flexloop_rt::install_stop_handler();
    let meta = BTreeMap::from([
        ("instance".to_owned(), opts.instance.clone()),
        ("recorder".to_owned(), env!("CARGO_PKG_VERSION").to_owned()),
    ]);
    let file = Pieces::create_in(
        &opts.path,
        &meta,
        opts.split,
        opts.keep,
        opts.max_bytes,
        opts.encoding,
    )?;
    let sink: Box<dyn Sink> = match extra {
        Some(live) => Box::new(crate::sink::Tee(file, live)),
        None => Box::new(file),
    };
    let mut rec = Recorder::new(sink).with_encoding(opts.encoding)?;
    if let Some(g) = geometry {
        rec = rec.with_scene(g, opts.scene_rate_hz)?;
    }
    ready();
    Ok(record_from(&ports, rec, opts.poll_ms))
}

/// Where the recorder's samples come from: the instance's ports, or, in
/// the tests, a source that fails on cue.
pub(crate) trait Source {
    /// Hands every sample waiting to `f`; how many.
    fn drain(&self, f: &mut dyn FnMut(Recorded)) -> Result<usize, IpcError>;
}

impl Source for RecorderPorts {
    fn drain(&self, f: &mut dyn FnMut(Recorded)) -> Result<usize, IpcError> {
        RecorderPorts::drain(self, f)
    }
}

/// Records from `source` until a stop request or a receive error, then
/// closes the file: on every way out of the loop.
pub(crate) fn record_from(
    source: &impl Source,
    mut rec: Recorder<Box<dyn Sink>>,
    poll_ms: u64,
) -> Outcome {
    let mut scene_said = false;
    let mut last_tick = Instant::now();
    let mut last_status = Instant::now();
    let mut warned = false;
    let warn = |rec: &Recorder<Box<dyn Sink>>, warned: &mut bool| {
        if !*warned {
            *warned = true;
            eprintln!(
                "flexloop-recorder: error: {}; the loops go on, what is not written is counted",
                rec.first_error().unwrap_or("a write failed")
            );
        }
    };
    let mut receive_error = None;
    loop {
        let stopping = flexloop_rt::stop_requested();
        // A receive error ends the recording, closed as at a stop: the
        // file keeps its summary and counts (a panic's unwinding still
        // finishes it, by the MCAP writer's drop).
        let n = match source.drain(&mut |r| {
            rec.handle(r);
        }) {
            Ok(n) => n,
            Err(e) => {
                receive_error = Some(e.to_string());
                break;
            }
        };
        if rec.first_error().is_some() {
            warn(&rec, &mut warned);
        }
        if let Some(e) = rec.scene_error()
            && !scene_said
        {
            scene_said = true;
            eprintln!("flexloop-recorder: warning: no 3D scene: {e}; everything else is recorded");
        }
        if last_status.elapsed() >= Duration::from_secs(1) {
            last_status = Instant::now();
            rec.status();
        }
        if last_tick.elapsed() >= Duration::from_millis(crate::FLUSH_EVERY_MS) {
            last_tick = Instant::now();
            if rec.tick().is_err() {
                warn(&rec, &mut warned);
            }
        }
        if stopping && n == 0 {
            break;
        }
        if n == 0 {
            std::thread::sleep(Duration::from_millis(poll_ms));
        }
    }
    let first = rec.first_error().map(str::to_owned);
    let (counts, closed) = rec.close();
    let write_error = first.or_else(|| closed.err().map(|e| format!("{e:#}")));
    Outcome {
        counts,
        write_error,
        receive_error,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::channels::{Channel, Encoding};
    use flexloop_msgs::{RunEvent, SOURCE_PLANT, event_kind};
    use std::cell::Cell;

    /// Two events, then a receive error.
    struct Failing {
        drains: Cell<u32>,
    }

    impl Source for Failing {
        fn drain(&self, f: &mut dyn FnMut(Recorded)) -> Result<usize, IpcError> {
            let k = self.drains.get();
            self.drains.set(k + 1);
            if k == 2 {
                return Err(IpcError::Receive("a connection failed"));
            }
            let e = RunEvent::new(SOURCE_PLANT, event_kind::SAFE_MODE, u64::from(k), 0.0, 0.0);
            f(Recorded::Event(RunEvent {
                seq: u64::from(k),
                ..e
            }));
            Ok(1)
        }
    }

    #[test]
    fn a_receive_error_ends_the_recording_with_its_file_closed_whole() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("run.mcap");
        let meta = BTreeMap::from([("instance".to_owned(), "test".to_owned())]);
        let file = Pieces::create_in(
            &out,
            &meta,
            Split::default(),
            Keep::default(),
            None,
            Encoding::default(),
        )
        .unwrap();
        let sink: Box<dyn Sink> = Box::new(file);
        let rec = Recorder::new(sink)
            .with_encoding(Encoding::default())
            .unwrap();
        let outcome = record_from(
            &Failing {
                drains: Cell::new(0),
            },
            rec,
            1,
        );
        let why = outcome.receive_error.expect("stopped by the error");
        assert!(why.contains("a connection failed"), "{why}");
        assert_eq!(outcome.write_error, None);
        // Closed: renamed from .partial, its summary and counts written.
        assert!(!flexloop_files::partial_path(&out).exists());
        let mut reader = crate::Reader::open(&out).unwrap();
        let events = reader
            .by_ref()
            .filter(|m| m.as_ref().unwrap().channel == Channel::Events)
            .count();
        assert_eq!(events, 2);
        assert!(reader.info().finished, "{:?}", reader.info());
        assert!(reader.info().recorder.is_some(), "the final counts");
    }
}
