//! Reading a recording back: every message of a finished or unfinished
//! MCAP file, front to back.

use crate::channels::Channel;
use anyhow::{Context, Result, bail};
use serde_json::Value;
use std::path::Path;

/// One message of a recording.
#[derive(Debug, Clone)]
pub struct Read {
    /// Its channel.
    pub channel: Channel,
    /// Log time, ns since 1970.
    pub log_time: u64,
    /// The JSON message.
    pub value: Value,
}

/// A recording, read.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// Every message of a known data channel (not the 3D scene), in file
    /// order.
    pub messages: Vec<Read>,
    /// The file has its summary and footer: the recorder closed it.
    pub finished: bool,
    /// Why reading stopped before the end, for an unfinished file (a
    /// chunk cut off by a kill).
    pub cut_off: Option<String>,
    /// The recorder's final counts (`flexloop.recorder` metadata), if it
    /// closed the file.
    pub recorder: Option<Value>,
}

impl Recording {
    /// The messages of one channel.
    pub fn of(&self, c: Channel) -> impl Iterator<Item = &Value> {
        self.messages
            .iter()
            .filter(move |m| m.channel == c)
            .map(|m| &m.value)
    }
}

/// Reads `path`: all messages up to the end, or, for a file whose writer
/// was killed, up to the last complete chunk.
pub fn read(path: &Path) -> Result<Recording> {
    let buf = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    if !buf.starts_with(mcap::MAGIC) {
        bail!("{} is not an MCAP file", path.display());
    }
    let mut rec = Recording {
        finished: matches!(mcap::Summary::read(&buf), Ok(Some(_))),
        ..Recording::default()
    };
    let stream =
        mcap::MessageStream::new_with_options(&buf, mcap::read::Options::IgnoreEndMagic.into())
            .with_context(|| format!("cannot read {}", path.display()))?;
    for m in stream {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                rec.cut_off = Some(e.to_string());
                break;
            }
        };
        // The 3D scene is drawing, not data: protobuf, left to Foxglove.
        let Some(channel) = Channel::of_topic(&m.channel.topic).filter(|c| c.is_json()) else {
            continue;
        };
        let value = serde_json::from_slice(&m.data).with_context(|| {
            format!(
                "{}: a message on {} is not JSON",
                path.display(),
                m.channel.topic
            )
        })?;
        rec.messages.push(Read {
            channel,
            log_time: m.log_time,
            value,
        });
    }
    if rec.finished {
        rec.recorder = recorder_metadata(&buf);
    }
    Ok(rec)
}

/// The `flexloop.recorder` metadata record (the counts at close).
fn recorder_metadata(buf: &[u8]) -> Option<Value> {
    let reader = mcap::read::LinearReader::new(buf).ok()?;
    for r in reader.flatten() {
        if let mcap::records::Record::Metadata(m) = r
            && m.name == "flexloop.recorder"
        {
            let map = m
                .metadata
                .into_iter()
                .map(|(k, v)| {
                    let v = v.parse::<u64>().map_or(Value::String(v), Value::from);
                    (k, v)
                })
                .collect();
            return Some(Value::Object(map));
        }
    }
    None
}
