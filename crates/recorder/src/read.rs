//! Reading a recording back in one pass: [`Reader`], the messages of a
//! finished or unfinished MCAP file, or of a directory of pieces one
//! after the other, as an iterator, holding one record at a time.

use crate::channels::Channel;
use crate::follow::Raw;
use crate::layout::{self, Source};
use crate::stream::{Event, Stop, Stream};
use anyhow::{Result, anyhow, bail};
use serde_json::Value;
use std::collections::{BTreeMap, VecDeque};
use std::io::Read as _;
use std::path::{Path, PathBuf};

/// What a [`Reader`] found besides the messages (final once it has
/// returned `None`).
#[derive(Debug, Clone, Default)]
pub struct Info {
    /// Files read (1 for an unsplit recording).
    pub pieces: usize,
    /// The number of the first piece read (from its `flexloop` metadata),
    /// `None` for an unsplit recording. Above 0, the recording begins
    /// mid-run (older pieces deleted, or a piece read alone).
    pub first_piece: Option<u64>,
    /// The last file read has its summary and footer: the recorder
    /// closed it.
    pub finished: bool,
    /// Why reading a file stopped before its end (a chunk cut off by a
    /// kill, a disk that filled), the last such.
    pub cut_off: Option<String>,
    /// Where a damaged file stopped the reading (nothing after it was
    /// read, of that file or the pieces after it).
    pub damaged: Option<crate::Damage>,
    /// The recorder's final counts (`flexloop.recorder` metadata), if it
    /// closed the recording.
    pub recorder: Option<Value>,
    /// Messages missing from the channels' sequence numbers (which wrap
    /// at 2^32 without a gap): messages the recorder could not write, or
    /// pieces deleted between those read.
    pub sequence_gaps: u64,
}

/// The sequence numbers seen on each channel, to tell a gap, and a
/// piece's repeated configuration, from what comes next. Sequence numbers
/// are compared modulo 2^32, so a wrap (after 4,294,967,295) is neither.
#[derive(Debug, Default)]
pub(crate) struct Sequences {
    next: BTreeMap<Channel, u32>,
}

impl Sequences {
    /// Whether `sequence` on `channel` is new (not a repeat), counting
    /// the numbers skipped into `gaps`.
    pub fn take(&mut self, channel: Channel, sequence: u32, gaps: &mut u64) -> bool {
        let next = self.next.entry(channel).or_insert(sequence);
        let ahead = sequence.wrapping_sub(*next) as i32;
        if ahead < 0 {
            return false;
        }
        *gaps = gaps.saturating_add(ahead as u64);
        *next = sequence.wrapping_add(1);
        true
    }
}

/// A recording read front to back: the messages of its data channels
/// (the 3D scene's are skipped), piece after piece, each read once.
///
/// ```no_run
/// let mut reader = flexloop_recorder::Reader::open("results/run.mcap".as_ref())?;
/// let mut states = 0;
/// for m in &mut reader {
///     states += usize::from(m?.channel == flexloop_recorder::Channel::State);
/// }
/// println!("{states} states; closed: {}", reader.info().finished);
/// # Ok::<(), anyhow::Error>(())
/// ```
pub struct Reader {
    files: VecDeque<PathBuf>,
    stream: Option<Stream>,
    sequences: Sequences,
    info: Info,
    failed: bool,
}

impl std::fmt::Debug for Reader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Reader")
            .field("files", &self.files)
            .field("info", &self.info)
            .finish_non_exhaustive()
    }
}

impl Reader {
    /// Opens `path`: an MCAP file, a directory of pieces, or a run's
    /// output directory (its `run.mcap.d`, else its `run.mcap`).
    ///
    /// # Errors
    /// It names no recording, or its first file is not MCAP.
    pub fn open(path: &Path) -> Result<Self> {
        let files: VecDeque<PathBuf> = match layout::locate(path) {
            Some(Source::File(f)) => [f].into(),
            Some(Source::Pieces(d)) => layout::pieces(&d)?.into_iter().map(|p| p.1).collect(),
            None if path.exists() => bail!(
                "{} holds no recording (no MCAP file, no pieces)",
                path.display()
            ),
            None => bail!("{} does not exist", path.display()),
        };
        let first = files.front().expect("a source has a file");
        let mut magic = [0u8; 8];
        let mut f = std::fs::File::open(first)
            .map_err(|e| anyhow!("cannot read {}: {e}", first.display()))?;
        let n = f
            .read(&mut magic)
            .map_err(|e| anyhow!("cannot read {}: {e}", first.display()))?;
        if magic[..n] != mcap::MAGIC[..] {
            bail!("{} is not an MCAP file", first.display());
        }
        Ok(Self {
            files,
            stream: None,
            sequences: Sequences::default(),
            info: Info::default(),
            failed: false,
        })
    }

    /// What was found so far besides the messages.
    pub fn info(&self) -> &Info {
        &self.info
    }

    fn next_message(&mut self) -> Result<Option<Raw>> {
        loop {
            let stream = match &mut self.stream {
                Some(s) => s,
                None => {
                    let Some(path) = self.files.pop_front() else {
                        return Ok(None);
                    };
                    self.info.pieces += 1;
                    self.info.finished = false;
                    self.stream.insert(Stream::open(&path, false)?)
                }
            };
            match stream.next() {
                Ok(Event::Message(m)) => {
                    let Some(channel) = m.channel else { continue };
                    let new =
                        self.sequences
                            .take(channel, m.sequence, &mut self.info.sequence_gaps);
                    // The 3D scene is drawing, not data: left to Foxglove.
                    if new && channel.is_json() {
                        return Ok(Some(Raw {
                            channel,
                            sequence: m.sequence,
                            log_time: m.log_time,
                            data: m.data,
                        }));
                    }
                }
                Ok(Event::Metadata(name, map)) => self.metadata(&name, map),
                Ok(Event::End) => {
                    self.info.finished = true;
                    self.stream = None;
                }
                Ok(Event::Pending) => unreachable!("a finished file is not followed"),
                Err(Stop::Cut(why)) => {
                    self.info.cut_off = Some(crate::printable(&why));
                    self.stream = None;
                }
                Err(Stop::Damaged(d)) => {
                    self.info.damaged = Some(d);
                    self.stream = None;
                    self.files.clear();
                }
                Err(Stop::Fatal(e)) => return Err(e),
            }
        }
    }

    fn metadata(&mut self, name: &str, map: BTreeMap<String, String>) {
        match name {
            "flexloop" if self.info.pieces == 1 => {
                self.info.first_piece = map.get("piece").and_then(|p| p.parse().ok());
            }
            "flexloop.recorder" => self.info.recorder = Some(counts(map)),
            _ => {}
        }
    }
}

impl Iterator for Reader {
    type Item = Result<Raw>;

    fn next(&mut self) -> Option<Result<Raw>> {
        if self.failed {
            return None;
        }
        let r = self.next_message().transpose();
        self.failed = matches!(r, Some(Err(_)));
        r
    }
}

/// The recorder's metadata as JSON: numbers as numbers.
pub(crate) fn counts(map: BTreeMap<String, String>) -> Value {
    let map = map
        .into_iter()
        .map(|(k, v)| {
            let v = v.parse::<u64>().map_or(Value::String(v), Value::from);
            (k, v)
        })
        .collect();
    Value::Object(map)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wrap_is_no_gap_and_a_repeat_is_no_message() {
        let mut s = Sequences::default();
        let mut gaps = 0;
        let c = Channel::State;
        for seq in [u32::MAX - 1, u32::MAX, 0, 1] {
            assert!(s.take(c, seq, &mut gaps), "{seq}");
        }
        assert_eq!(gaps, 0);
        // 1 again (a piece's repeated configuration), and an older one.
        assert!(!s.take(c, 1, &mut gaps) && !s.take(c, u32::MAX, &mut gaps));
        assert!(s.take(c, 5, &mut gaps));
        assert_eq!(gaps, 3, "2, 3 and 4 are missing");
        // Each channel has its own numbers.
        assert!(s.take(Channel::Torque, 7, &mut gaps));
        assert_eq!(gaps, 3);
    }
}
