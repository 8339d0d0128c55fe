//! Following a recording while it is written (`flexloop top`): the
//! messages of an MCAP file that is still growing, as its chunks land,
//! through the `mcap` crate's sans-io reader (which asks for bytes; a
//! read that finds none yet is simply tried again later).

use crate::channels::Channel;
use crate::layout::{self, Source};
use crate::read::Sequences;
use crate::stream::{Event, Stop, Stream};
use anyhow::{Result, anyhow, bail};
use std::path::{Path, PathBuf};

/// One message of a data channel, as written.
#[derive(Debug, Clone)]
pub struct Raw {
    /// Its channel.
    pub channel: Channel,
    /// Its sequence number on the channel (modulo 2^32: it wraps).
    pub sequence: u32,
    /// Log time, ns since 1970.
    pub log_time: u64,
    /// The JSON bytes.
    pub data: Vec<u8>,
}

/// A recording being followed: one file, or a directory of pieces, piece
/// after piece as the recorder makes them.
///
/// ```no_run
/// let mut f = flexloop_recorder::Follow::open("results/run.mcap".as_ref())?;
/// while !f.ended() {
///     f.poll(|m| println!("{:?} at {}", m.channel, m.log_time))?;
///     std::thread::sleep(std::time::Duration::from_millis(100));
/// }
/// # Ok::<(), anyhow::Error>(())
/// ```
pub struct Follow {
    /// The directory of pieces, if split.
    dir: Option<PathBuf>,
    stream: Stream,
    /// The open piece's number.
    piece: u64,
    /// The recorder's closing metadata was read: nothing comes after.
    closed: bool,
    sequences: Sequences,
    gaps: u64,
    ended: bool,
}

impl std::fmt::Debug for Follow {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Follow")
            .field("path", &self.stream.path())
            .field("ended", &self.ended)
            .finish_non_exhaustive()
    }
}

impl Follow {
    /// Opens `path`: an MCAP file (it must start as one does), a
    /// directory of pieces (from its oldest), or a run's output directory.
    ///
    /// # Errors
    /// It names no recording, cannot be read, or is not MCAP.
    pub fn open(path: &Path) -> Result<Self> {
        let (dir, piece, file) = match layout::locate(path) {
            Some(Source::File(f)) => (None, 0, f),
            Some(Source::Pieces(d)) => {
                let (k, f) = layout::pieces(&d)?
                    .into_iter()
                    .next()
                    .ok_or_else(|| anyhow!("{} holds no pieces", d.display()))?;
                (Some(d), k, f)
            }
            None => bail!("no recording at {}", path.display()),
        };
        check_magic(&file)?;
        Ok(Self {
            dir,
            stream: Stream::open(&file, true)?,
            piece,
            closed: false,
            sequences: Sequences::default(),
            gaps: 0,
            ended: false,
        })
    }

    /// Whether the end of the recording was read (the footer of its file,
    /// or of the piece the recorder closed it with): nothing more will
    /// come.
    pub fn ended(&self) -> bool {
        self.ended
    }

    /// Hands every message of a data channel written since the last call
    /// to `f` (the 3D scene's, and a piece's repeated configuration, are
    /// skipped) and returns how many. Never waits: what is not in the
    /// file yet comes at a later call.
    ///
    /// # Errors
    /// A file cannot be read, or what it holds is not valid MCAP.
    pub fn poll(&mut self, mut f: impl FnMut(Raw)) -> Result<usize> {
        let mut n = 0;
        while !self.ended {
            match self.stream.next() {
                Ok(Event::Pending) => return Ok(n),
                Ok(Event::Message(m)) => {
                    let Some(channel) = m.channel else { continue };
                    if self.sequences.take(channel, m.sequence, &mut self.gaps) && channel.is_json()
                    {
                        n += 1;
                        f(Raw {
                            channel,
                            sequence: m.sequence,
                            log_time: m.log_time,
                            data: m.data,
                        });
                    }
                }
                Ok(Event::Metadata(name, _)) => self.closed |= name == "flexloop.recorder",
                Ok(Event::End) => match &self.dir {
                    Some(dir) if !self.closed => {
                        // The next piece, once the recorder has made it
                        // (or the oldest kept, if it deleted some since).
                        let next = layout::pieces(dir)?.into_iter().find(|p| p.0 > self.piece);
                        let Some((k, file)) = next else {
                            return Ok(n);
                        };
                        self.stream = Stream::open(&file, true)?;
                        self.piece = k;
                    }
                    _ => self.ended = true,
                },
                Err(Stop::Cut(e)) => bail!("{}: {e}", self.stream.path().display()),
                Err(Stop::Damaged(d)) => bail!("{d}"),
                Err(Stop::Fatal(e)) => return Err(e),
            }
        }
        Ok(n)
    }
}

/// Fails unless `path` starts as an MCAP file does (or is still empty).
fn check_magic(path: &Path) -> Result<()> {
    use std::io::Read as _;
    let mut file =
        std::fs::File::open(path).map_err(|e| anyhow!("cannot read {}: {e}", path.display()))?;
    let mut magic = [0u8; 8];
    let n = file
        .read(&mut magic)
        .map_err(|e| anyhow!("cannot read {}: {e}", path.display()))?;
    if n > 0 && !mcap::MAGIC.starts_with(&magic[..n.min(mcap::MAGIC.len())]) {
        bail!("{} is not an MCAP file", path.display());
    }
    Ok(())
}
