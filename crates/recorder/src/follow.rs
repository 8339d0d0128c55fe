//! Following a recording while it is written (`flexloop top`): the
//! messages of an MCAP file that is still growing, as its chunks land,
//! through the `mcap` crate's sans-io reader (which asks for bytes; a
//! read that finds none yet is simply tried again later).

use crate::channels::Channel;
use anyhow::{Context, Result, bail};
use mcap::sans_io::{LinearReaderOptions, MessageReadEvent, MessageReader};
use std::fs::File;
use std::io::{Read as _, Seek as _};
use std::path::{Path, PathBuf};

/// One message of a data channel, as written.
#[derive(Debug, Clone)]
pub struct Raw {
    /// Its channel.
    pub channel: Channel,
    /// Log time, ns since 1970.
    pub log_time: u64,
    /// The JSON bytes.
    pub data: Vec<u8>,
}

/// A recording being followed.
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
    path: PathBuf,
    file: File,
    reader: MessageReader,
    ended: bool,
}

impl std::fmt::Debug for Follow {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Follow")
            .field("path", &self.path)
            .field("ended", &self.ended)
            .finish_non_exhaustive()
    }
}

impl Follow {
    /// Opens `path` (it must exist and start as an MCAP file does).
    ///
    /// # Errors
    /// It cannot be read, or it is not MCAP.
    pub fn open(path: &Path) -> Result<Self> {
        let mut file =
            File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
        let mut magic = [0u8; 8];
        let n = file
            .read(&mut magic)
            .with_context(|| format!("cannot read {}", path.display()))?;
        if n > 0 && !mcap::MAGIC.starts_with(&magic[..n.min(mcap::MAGIC.len())]) {
            bail!("{} is not an MCAP file", path.display());
        }
        file.rewind()
            .with_context(|| format!("cannot read {}", path.display()))?;
        Ok(Self {
            path: path.to_owned(),
            file,
            // Done at the end magic: a closed file has nothing after it,
            // and waiting for the end of a file that may grow never ends.
            reader: MessageReader::new_with_options(
                LinearReaderOptions::default().with_check_finishes_after_end_magic(false),
            ),
            ended: false,
        })
    }

    /// Whether the end of the file (its footer) was read: the recorder
    /// closed it and nothing more will come.
    pub fn ended(&self) -> bool {
        self.ended
    }

    /// Hands every message of a data channel written since the last call
    /// to `f` (the 3D scene's are skipped) and returns how many. Never
    /// waits: what is not in the file yet comes at a later call.
    ///
    /// # Errors
    /// The file cannot be read, or what it holds is not valid MCAP.
    pub fn poll(&mut self, mut f: impl FnMut(Raw)) -> Result<usize> {
        let mut n = 0;
        while !self.ended {
            match self.reader.next_event() {
                None => self.ended = true,
                Some(Err(e)) => bail!("{}: {e}", self.path.display()),
                Some(Ok(MessageReadEvent::ReadRequest(want))) => {
                    let buf = self.reader.insert(want);
                    let got = self
                        .file
                        .read(buf)
                        .with_context(|| format!("cannot read {}", self.path.display()))?;
                    if got == 0 {
                        // Not written yet. (Zero would tell the reader
                        // "end of file", so it is not passed on.)
                        return Ok(n);
                    }
                    self.reader.notify_read(got);
                }
                Some(Ok(MessageReadEvent::Message(m))) => {
                    if let Some(channel) =
                        Channel::of_topic(&m.channel.topic).filter(|c| c.is_json())
                    {
                        n += 1;
                        f(Raw {
                            channel,
                            log_time: m.log_time,
                            data: m.data.into_owned(),
                        });
                    }
                }
            }
        }
        Ok(n)
    }
}
