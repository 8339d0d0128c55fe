//! [`Pieces`]: the recording as one MCAP file, or split into pieces by
//! size and by log time (as rosbag2's `--max-bag-size` and
//! `--max-bag-duration`), the oldest deleted past a retention limit.
//!
//! Each piece is a whole, indexed MCAP file: every schema and channel,
//! the `flexloop` metadata (with the piece's number), and first the
//! newest configuration message of each process, so that it reads (and
//! reports) alone. Sequence numbers are the recorder's, so they run on
//! from piece to piece; a piece's repeated configurations keep theirs,
//! which is how a reader of several pieces knows them as repeats.
//! Pieces are closed at a chunk boundary and never opened again.

use crate::channels::{Channel, Encoding};
use crate::layout;
use crate::mcap_file::McapFile;
use crate::sink::{OutMessage, Sink};
use anyhow::{Context, Result, anyhow};
use std::collections::{BTreeMap, VecDeque};
use std::path::{Path, PathBuf};

/// When a recording starts a new piece (both may be given: whichever
/// comes first). The default is one file.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Split {
    /// A piece is closed once it holds this many bytes (its open chunk
    /// is closed early to fit: it passes them by about one message and
    /// its summary).
    pub bytes: Option<u64>,
    /// A piece is closed at its first message this many seconds of log
    /// time after its first.
    pub seconds: Option<f64>,
}

impl Split {
    /// What a run with no end, or one longer than 10 minutes, should
    /// record with: a piece every 10 minutes (about 0.85 GB at 1 kHz at
    /// NE = 8), so that no file, and no writer's index, grows with the
    /// run.
    pub const UNBOUNDED_RUN: Split = Split {
        bytes: None,
        seconds: Some(600.0),
    };

    /// Whether the recording is split at all.
    pub fn is_split(&self) -> bool {
        self.bytes.is_some() || self.seconds.is_some()
    }

    /// The path to read the recording back from: `out` unsplit, else its
    /// directory of pieces ([`layout::pieces_dir`]).
    pub fn recording_path(&self, out: &Path) -> PathBuf {
        if self.is_split() {
            layout::pieces_dir(out)
        } else {
            out.to_owned()
        }
    }
}

/// How many closed pieces a split recording keeps: when a piece closes,
/// the oldest closed ones are deleted until both limits hold. The default
/// keeps all.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Keep {
    /// At most this many pieces, the open one counted.
    pub pieces: Option<u64>,
    /// The closed pieces kept total at most this many bytes (the open one
    /// comes on top: leave room for a piece).
    pub bytes: Option<u64>,
}

/// A configuration message, kept to open each new piece with.
#[derive(Debug)]
struct Carried {
    source: String,
    sequence: u32,
    log_time: u64,
    publish_time: u64,
    data: Vec<u8>,
}

/// The recording: one file, or pieces.
pub struct Pieces {
    out: PathBuf,
    split: Split,
    keep: Keep,
    meta: BTreeMap<String, String>,
    /// How the per-period channels are written.
    encoding: Encoding,
    /// A limit on the bytes of all pieces together, for trying a full disk.
    max_bytes: Option<u64>,
    /// Bytes of the pieces closed so far (deleted ones included).
    used: u64,
    number: u64,
    /// The open piece, `None` once a new one could not be made.
    file: Option<McapFile>,
    /// Why there is no open piece.
    error: Option<String>,
    first_log_time: Option<u64>,
    /// Message bytes (uncompressed) in the open chunk.
    pending: u64,
    carried: Vec<Carried>,
    closed: VecDeque<(PathBuf, u64)>,
    deleted: u64,
}

impl std::fmt::Debug for Pieces {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pieces")
            .field("out", &self.out)
            .field("number", &self.number)
            .finish_non_exhaustive()
    }
}

impl Pieces {
    /// Starts the recording told to write `out` (removing what an earlier
    /// one left there, in either layout) with `meta` as each file's
    /// `flexloop` metadata. With `max_bytes`, writes past that many bytes
    /// in all fail as on a full disk.
    ///
    /// # Errors
    /// The file or directory cannot be made.
    pub fn create(
        out: &Path,
        meta: &BTreeMap<String, String>,
        split: Split,
        keep: Keep,
        max_bytes: Option<u64>,
    ) -> Result<Self> {
        Self::create_in(out, meta, split, keep, max_bytes, Encoding::Json)
    }

    /// [`Self::create`] with the per-period channels in `encoding`
    /// ([`Self::create`]: JSON).
    ///
    /// # Errors
    /// As [`Self::create`].
    pub fn create_in(
        out: &Path,
        meta: &BTreeMap<String, String>,
        split: Split,
        keep: Keep,
        max_bytes: Option<u64>,
        encoding: Encoding,
    ) -> Result<Self> {
        layout::remove_earlier(out)?;
        let mut p = Self {
            out: out.to_owned(),
            split,
            keep,
            meta: meta.clone(),
            encoding,
            max_bytes,
            used: 0,
            number: 0,
            file: None,
            error: None,
            first_log_time: None,
            pending: 0,
            carried: Vec::new(),
            closed: VecDeque::new(),
            deleted: 0,
        };
        if split.is_split() {
            let dir = layout::pieces_dir(out);
            std::fs::create_dir_all(&dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
        p.file = Some(p.open()?);
        Ok(p)
    }

    /// Where piece `self.number` goes.
    fn path(&self) -> PathBuf {
        if self.split.is_split() {
            layout::piece_path(&self.out, self.number)
        } else {
            self.out.clone()
        }
    }

    fn open(&mut self) -> Result<McapFile> {
        let mut meta = self.meta.clone();
        if self.split.is_split() {
            meta.insert("piece".into(), self.number.to_string());
        }
        let left = self.max_bytes.map(|m| m.saturating_sub(self.used));
        let mut file = McapFile::create_in(&self.path(), &meta, left, self.encoding)?;
        for c in &self.carried {
            file.message(&OutMessage {
                channel: Channel::Config,
                sequence: c.sequence,
                log_time: c.log_time,
                publish_time: c.publish_time,
                data: &c.data,
            })?;
        }
        Ok(file)
    }

    /// Whether `m` (if any) is to go into a new piece.
    fn full(&self, file: &McapFile, m: Option<&OutMessage<'_>>) -> bool {
        if file.broken().is_some() {
            // Nothing more is written; a new piece would not help.
            return false;
        }
        let bytes = self.split.bytes.is_some_and(|b| file.written() >= b);
        let time = match (self.split.seconds, self.first_log_time, m) {
            (Some(s), Some(first), Some(m)) => m.log_time.saturating_sub(first) as f64 >= s * 1e9,
            _ => false,
        };
        bytes || time
    }

    /// Closes the open piece and opens the next.
    fn roll(&mut self) -> Result<()> {
        let Some(mut file) = self.file.take() else {
            return Err(anyhow!("{}", self.error.as_deref().unwrap_or("closed")));
        };
        let path = self.path();
        let next = layout::piece_path(&self.out, self.number + 1);
        let name = next.file_name().map(|n| n.to_string_lossy().into_owned());
        let notes = [
            ("piece", self.number.to_string()),
            ("next", name.unwrap_or_default()),
        ];
        let closed = file.close_as("flexloop.piece", &notes);
        let size = std::fs::metadata(&path).map_or(file.written(), |m| m.len());
        self.used += size;
        self.closed.push_back((path, size));
        closed?;
        // What the closed writer freed (its chunk indexes, about 300 bytes
        // a chunk, 6,000 chunks in 10 minutes) goes back to the system:
        // glibc would keep it, and the recorder's resident memory grew by
        // an index at each of the first pieces (16.0 MB at 1 minute, 23.6
        // MB from 21 minutes on, measured).
        drop(file);
        flexloop_rt::release_free_heap();
        self.number += 1;
        self.first_log_time = None;
        self.pending = 0;
        self.file = Some(self.open()?);
        self.retain()
    }

    /// Deletes the oldest closed pieces past the limits.
    fn retain(&mut self) -> Result<()> {
        loop {
            let bytes: u64 = self.closed.iter().map(|(_, b)| b).sum();
            let too_many = self
                .keep
                .pieces
                .is_some_and(|n| self.closed.len() as u64 + 1 > n);
            let too_big = self.keep.bytes.is_some_and(|n| bytes > n);
            if !(too_many || too_big) {
                return Ok(());
            }
            let Some((oldest, _)) = self.closed.pop_front() else {
                return Ok(());
            };
            std::fs::remove_file(&oldest)
                .with_context(|| format!("cannot delete {}", oldest.display()))?;
            self.deleted += 1;
        }
    }

    /// Keeps the newest configuration of each process for the next piece.
    fn remember(&mut self, m: &OutMessage<'_>) {
        let v: serde_json::Value = serde_json::from_slice(m.data).unwrap_or_default();
        let source = v["source"].as_str().unwrap_or("").to_owned();
        self.carried.retain(|c| c.source != source);
        self.carried.push(Carried {
            source,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
            data: m.data.to_vec(),
        });
    }

    fn failed<T>(&mut self, r: Result<T>) -> Result<T> {
        if let Err(e) = &r
            && self.file.is_none()
            && self.error.is_none()
        {
            self.error = Some(format!("{e:#}"));
        }
        r
    }
}

impl Sink for Pieces {
    fn message(&mut self, m: &OutMessage<'_>) -> Result<()> {
        if let Some(file) = &self.file
            && self.split.is_split()
            && self.full(file, Some(m))
        {
            let r = self.roll();
            self.failed(r)?;
        }
        let Some(file) = self.file.as_mut() else {
            return Err(anyhow!("{}", self.error.as_deref().unwrap_or("closed")));
        };
        self.first_log_time.get_or_insert(m.log_time);
        let mut r = file.message(m);
        if let Some(b) = self.split.bytes
            && r.is_ok()
        {
            // Close the chunk early once its messages, uncompressed, would
            // fill the piece: a piece then passes its size by about one
            // message and its summary, not by a whole chunk.
            self.pending += m.data.len() as u64;
            if file.written() + self.pending >= b {
                self.pending = 0;
                r = file.tick();
            }
        }
        // After it is written: a piece opened for it has it already.
        if m.channel == Channel::Config {
            self.remember(m);
        }
        r
    }

    fn tick(&mut self) -> Result<()> {
        let Some(file) = self.file.as_mut() else {
            return Err(anyhow!("{}", self.error.as_deref().unwrap_or("closed")));
        };
        self.pending = 0;
        file.tick()?;
        if self.split.is_split() && self.file.as_ref().is_some_and(|f| self.full(f, None)) {
            let r = self.roll();
            self.failed(r)?;
        }
        Ok(())
    }

    fn close(&mut self, notes: &[(&str, String)]) -> Result<()> {
        let Some(mut file) = self.file.take() else {
            return Err(anyhow!("{}", self.error.as_deref().unwrap_or("closed")));
        };
        let mut notes = notes.to_vec();
        if self.split.is_split() {
            notes.push(("piece", self.number.to_string()));
            notes.push(("pieces", (self.number + 1).to_string()));
            notes.push(("pieces_deleted", self.deleted.to_string()));
        }
        file.close(&notes)
    }
}
