//! [`McapFile`]: the recording as an MCAP file, written as the run goes.

use crate::channels::{ALL, Channel, Encoding};
use crate::sink::{OutMessage, Sink};
use anyhow::{Context, Result, anyhow};
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// A chunk is closed when it holds this many bytes, or at the next tick
/// (at most [`crate::FLUSH_EVERY_MS`] later), whichever comes first.
const CHUNK_BYTES: u64 = 1 << 20;

/// The file under the MCAP writer: refuses to grow past `limit` bytes
/// with the error a full disk gives (ENOSPC), so that a full disk can be
/// tried without one (`flexloop-recorder --max-bytes`).
struct Limited {
    /// `path.partial` until the file is closed whole.
    file: flexloop_files::Partial,
    /// Shared with the [`McapFile`], which splits by it.
    written: Arc<AtomicU64>,
    limit: Option<u64>,
}

impl std::io::Write for Limited {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let written = self.written.load(Ordering::Relaxed);
        if let Some(limit) = self.limit
            && written + buf.len() as u64 > limit
        {
            return Err(std::io::Error::from_raw_os_error(libc::ENOSPC));
        }
        let n = self.file.write(buf)?;
        self.written.store(written + n as u64, Ordering::Relaxed);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

impl std::io::Seek for Limited {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        self.file.seek(pos)
    }
}

/// An MCAP file being written: zstd-compressed chunks with message
/// indexes, one channel per [`Channel`] (JSON messages with a JSON Schema;
/// the 3D scene's in protobuf with its descriptor), the
/// summary (statistics, chunk and channel indexes) written at
/// [`Sink::close`]. Each [`Sink::tick`] closes the open chunk and flushes
/// it to the file, so a reader sees everything up to the last tick even
/// if the writer is killed.
pub struct McapFile {
    writer: Option<mcap::Writer<BufWriter<Limited>>>,
    ids: BTreeMap<Channel, u16>,
    path: PathBuf,
    written: Arc<AtomicU64>,
    dirty: bool,
    /// The first write error: from then on nothing more is written (the
    /// writer's state is unknown), every message is refused and counted.
    broken: Option<String>,
}

impl std::fmt::Debug for McapFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapFile")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl McapFile {
    /// Creates `path` as `path.partial` (exclusively, never through a
    /// symlink: [`flexloop_files::Partial`]; renamed to `path` when it is
    /// closed whole), declares every channel and writes `metadata` as the
    /// file's `flexloop` metadata record. With `max_bytes`, writes that
    /// would make the file larger fail as on a full disk.
    pub fn create(
        path: &Path,
        metadata: &BTreeMap<String, String>,
        max_bytes: Option<u64>,
    ) -> Result<Self> {
        Self::create_in(path, metadata, max_bytes, Encoding::Json)
    }

    /// [`Self::create`] with the per-period channels in `encoding`
    /// ([`Self::create`]: JSON).
    pub fn create_in(
        path: &Path,
        metadata: &BTreeMap<String, String>,
        max_bytes: Option<u64>,
        encoding: Encoding,
    ) -> Result<Self> {
        let file = flexloop_files::Partial::create(path).with_context(|| {
            format!(
                "cannot create {}",
                flexloop_files::partial_path(path).display()
            )
        })?;
        let written = Arc::new(AtomicU64::new(0));
        let file = Limited {
            file,
            written: Arc::clone(&written),
            limit: max_bytes,
        };
        let mut w = mcap::WriteOptions::new()
            .profile("")
            .library(concat!("flexloop-recorder ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_BYTES))
            // Each chunk is built in memory and written whole when it
            // closes, instead of streamed with its header patched after:
            // the file is then always whole records (a reader following
            // it, `flexloop top`, never meets a half-written chunk), and
            // a kill leaves at most a cut-off last record.
            .disable_seeking(true)
            .create(BufWriter::new(file))
            .with_context(|| path.display().to_string())?;
        let mut ids = BTreeMap::new();
        for c in ALL {
            let (message_encoding, schema_encoding, schema_data) = c.declaration(encoding)?;
            let schema = w.add_schema(c.schema_name(), schema_encoding, &schema_data)?;
            let id = w.add_channel(schema, c.topic(), message_encoding, &BTreeMap::new())?;
            ids.insert(c, id);
        }
        w.write_metadata(&mcap::records::Metadata {
            name: "flexloop".into(),
            metadata: metadata.clone(),
        })?;
        w.flush()?;
        Ok(Self {
            writer: Some(w),
            ids,
            path: path.to_owned(),
            written,
            dirty: false,
            broken: None,
        })
    }

    /// Bytes in the file so far (closed chunks; the open one is in memory).
    pub fn written(&self) -> u64 {
        self.written.load(Ordering::Relaxed)
    }

    /// The first write error, if writing failed.
    pub fn broken(&self) -> Option<&str> {
        self.broken.as_deref()
    }

    /// Closes the file with `notes` as its metadata record `name` (the
    /// summary and footer after it); [`Sink::close`] is this with
    /// `flexloop.recorder`, the end of a recording.
    ///
    /// # Errors
    /// An earlier write failed (then nothing more is written: the file
    /// reads front to back up to its last whole chunk), or this one did.
    pub fn close_as(&mut self, name: &str, notes: &[(&str, String)]) -> Result<()> {
        let path = self.path.display().to_string();
        let mut w = self
            .writer
            .take()
            .ok_or_else(|| anyhow!("{path} is closed"))?;
        if let Some(e) = self.broken.take() {
            // Its state is unknown after a failed write: no summary.
            std::mem::forget(w);
            return Err(anyhow!("{e}"));
        }
        let metadata = notes
            .iter()
            .map(|(k, v)| ((*k).to_owned(), v.clone()))
            .collect();
        let r = w
            .write_metadata(&mcap::records::Metadata {
                name: name.into(),
                metadata,
            })
            .and_then(|()| w.finish())
            .with_context(|| format!("cannot finish {path}"));
        if let Err(e) = r {
            std::mem::forget(w);
            return Err(e);
        }
        let inner = w.into_inner();
        let limited = inner
            .into_inner()
            .map_err(|e| anyhow!("cannot write {path}: {}", e.error()))?;
        // Whole: it gets its name.
        limited
            .file
            .finish()
            .with_context(|| format!("cannot rename {path}.partial to {path}"))?;
        Ok(())
    }

    fn writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<Limited>>> {
        if let Some(e) = &self.broken {
            return Err(anyhow!("{e}"));
        }
        self.writer
            .as_mut()
            .ok_or_else(|| anyhow!("{} is closed", self.path.display()))
    }

    /// Notes the first failure and passes it on.
    fn fail<T>(&mut self, r: Result<T>) -> Result<T> {
        if let Err(e) = &r
            && self.broken.is_none()
        {
            self.broken = Some(format!("{e:#}"));
        }
        r
    }
}

impl Sink for McapFile {
    fn message(&mut self, m: &OutMessage<'_>) -> Result<()> {
        let channel_id = self.ids[&m.channel];
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        let path = self.path.display().to_string();
        let r = self.writer().and_then(|w| {
            w.write_to_known_channel(&header, m.data)
                .with_context(|| format!("cannot write {path}"))
        });
        self.fail(r)?;
        self.dirty = true;
        Ok(())
    }

    fn tick(&mut self) -> Result<()> {
        if self.dirty {
            self.dirty = false;
            let path = self.path.display().to_string();
            let r = self
                .writer()
                .and_then(|w| w.flush().with_context(|| format!("cannot write {path}")));
            self.fail(r)?;
        }
        Ok(())
    }

    fn close(&mut self, notes: &[(&str, String)]) -> Result<()> {
        self.close_as("flexloop.recorder", notes)
    }
}
