//! One MCAP file read front to back as its bytes come, through the `mcap`
//! crate's sans-io `LinearReader`: the records it holds, turned into
//! [`Event`]s, in memory bounded by the file (a record longer than
//! [`record_limit`] of the file's size, or than what is left of the file,
//! is damage, never an allocation of its length). Every chunk is checked
//! against its CRC before any of its records is handed on, so a damaged
//! file is read up to its last good chunk. The one reader under
//! [`crate::Reader`] (a finished recording) and [`crate::Follow`] (one
//! being written).

use crate::channels::Channel;
use crate::proto::Protobuf;
use anyhow::{Result, anyhow};
use mcap::McapError;
use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use prost_reflect::MessageDescriptor;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read as _};
use std::path::{Path, PathBuf};

/// The longest record (or chunk, decompressed) read from any file: the
/// recorder's own are at most a chunk (1 MiB) and one message, far
/// below; a longer one is a damaged or hostile file.
pub const RECORD_LIMIT: usize = 64 << 20;

/// The longest record (or chunk, decompressed) read from a file smaller
/// than this: a chunk decompresses to more than its compressed bytes, so
/// a small file's own size is no bound; four of the recorder's chunks.
pub const RECORD_FLOOR: usize = 4 << 20;

/// The longest record (or chunk, decompressed) a file of `file_len`
/// bytes is read with: its size, at least [`RECORD_FLOOR`], at most
/// [`RECORD_LIMIT`]. What a damaged length makes the reader allocate is
/// bounded by it.
///
/// ```
/// use flexloop_recorder::{RECORD_FLOOR, RECORD_LIMIT, record_limit};
/// assert_eq!(record_limit(1_000), RECORD_FLOOR);
/// assert_eq!(record_limit(10 << 20), 10 << 20);
/// assert_eq!(record_limit(u64::MAX), RECORD_LIMIT);
/// ```
pub fn record_limit(file_len: u64) -> usize {
    usize::try_from(file_len)
        .unwrap_or(usize::MAX)
        .clamp(RECORD_FLOOR, RECORD_LIMIT)
}

/// Bytes read from the file at once, at most.
const READ_SIZE: usize = 256 << 10;

/// One message as written: its channel (`None` for a topic this version
/// does not know), its sequence number on that channel, log time and data.
#[derive(Debug)]
pub(crate) struct Written {
    pub channel: Option<Channel>,
    pub sequence: u32,
    pub log_time: u64,
    pub data: Vec<u8>,
}

/// What reading on found.
#[derive(Debug)]
pub(crate) enum Event {
    /// A message of the data section.
    Message(Written),
    /// A metadata record of the data section (name, map).
    Metadata(String, BTreeMap<String, String>),
    /// Nothing more in the file yet (only when following a growing file).
    Pending,
    /// The end: the footer and end magic were read.
    End,
}

/// Why reading stopped early.
#[derive(Debug)]
pub(crate) enum Stop {
    /// An unclosed file ends inside a record: it reads up to here (a
    /// writer killed, a disk that filled).
    Cut(String),
    /// What follows is not what a recorder writes (a bad CRC, a record
    /// longer than the file, a message that does not decode): it reads
    /// up to here.
    Damaged(crate::Damage),
    /// The file cannot be read (an I/O error).
    Fatal(anyhow::Error),
}

/// An MCAP file being read.
pub(crate) struct Stream {
    at: Position,
    file: BufReader<File>,
    reader: LinearReader,
    /// Channel ids to channels, as their records come, with the protobuf
    /// message type of a per-period channel written in protobuf (its
    /// messages are handed on in their JSON form).
    channels: BTreeMap<u16, (Option<Channel>, Option<MessageDescriptor>)>,
    /// Schema ids to protobuf schemas (name, descriptor set bytes).
    schemas: BTreeMap<u16, (String, Vec<u8>)>,
    past_data_end: bool,
    growing: bool,
    done: bool,
}

impl Stream {
    /// Opens `path`. `growing`: the file may still be written, so a read
    /// that finds nothing is [`Event::Pending`], not its end.
    pub fn open(path: &Path, growing: bool) -> Result<Self> {
        let cannot = |e: std::io::Error| anyhow!("cannot read {}: {e}", path.display());
        let mut file = File::open(path).map_err(cannot)?;
        let len = file.metadata().map_err(cannot)?.len();
        let closed = ends_with_magic(&mut file, len).map_err(cannot)?;
        // Not checked after the end magic: a growing file's end is never
        // known, and a finished one has nothing after it. Each chunk is
        // decompressed and checked whole before its records come out.
        let options = LinearReaderOptions::default()
            .with_check_finishes_after_end_magic(false)
            .with_validate_chunk_crcs(true)
            .with_prevalidate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_record_length_limit(record_limit(len));
        Ok(Self {
            at: Position {
                path: path.to_owned(),
                fed: 0,
                len,
                closed,
            },
            file: BufReader::with_capacity(READ_SIZE, file),
            reader: LinearReader::new_with_options(options),
            channels: BTreeMap::new(),
            schemas: BTreeMap::new(),
            past_data_end: false,
            growing,
            done: false,
        })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.at.path
    }

    /// The next event; after [`Event::End`] or a [`Stop`], `End` again.
    pub fn next(&mut self) -> Result<Event, Stop> {
        if self.done {
            return Ok(Event::End);
        }
        let r = self.next_inner();
        if !matches!(
            r,
            Ok(Event::Message(_) | Event::Metadata(..) | Event::Pending)
        ) {
            self.done = true;
        }
        r
    }

    fn next_inner(&mut self) -> Result<Event, Stop> {
        loop {
            let event = match self.reader.next_event() {
                None => return Ok(Event::End),
                Some(Ok(e)) => e,
                Some(Err(e)) => return Err(self.at.stop(e)),
            };
            match event {
                LinearReadEvent::ReadRequest(want) => {
                    // A finished file holds no record longer than what is
                    // left of it: no need to read to its end to know.
                    let left = self.at.len.saturating_sub(self.at.fed);
                    if !self.growing && want as u64 > left {
                        let why = format!(
                            "a record runs {} bytes past the file's end",
                            want as u64 - left
                        );
                        return Err(match self.at.closed {
                            true => self.at.damaged(why),
                            false => Stop::Cut(why),
                        });
                    }
                    let buf = self.reader.insert(want.clamp(1, READ_SIZE));
                    let got = self.file.read(buf).map_err(|e| {
                        Stop::Fatal(anyhow!("cannot read {}: {e}", self.at.path.display()))
                    })?;
                    if got == 0 && self.growing {
                        // Not written yet. (Zero would tell the reader
                        // "end of file", so it is not passed on.)
                        return Ok(Event::Pending);
                    }
                    self.at.fed += got as u64;
                    self.reader.notify_read(got);
                }
                LinearReadEvent::Record { opcode, data } => {
                    if opcode == op::DATA_END {
                        // The summary repeats schemas and channels; only
                        // the footer matters from here.
                        self.past_data_end = true;
                        continue;
                    }
                    if self.past_data_end {
                        continue;
                    }
                    // Only what is used is parsed.
                    if ![op::SCHEMA, op::CHANNEL, op::MESSAGE, op::METADATA].contains(&opcode) {
                        continue;
                    }
                    if let Err(why) = crate::fields::lengths_fit(opcode, data) {
                        return Err(self.at.damaged(why));
                    }
                    let record = match mcap::parse_record(opcode, data) {
                        Ok(r) => r,
                        Err(e) => return Err(self.at.damaged(e)),
                    };
                    match record {
                        Record::Schema { header, data } if header.encoding == "protobuf" => {
                            self.schemas
                                .insert(header.id, (header.name, data.into_owned()));
                        }
                        Record::Channel(c) => {
                            let channel = Channel::of_topic(&c.topic);
                            let proto = match channel {
                                Some(ch)
                                    if Protobuf::carries(ch)
                                        && c.message_encoding == "protobuf" =>
                                {
                                    let Some((schema, bytes)) = self.schemas.get(&c.schema_id)
                                    else {
                                        return Err(self.at.damaged(format_args!(
                                            "channel {} is protobuf with no protobuf schema",
                                            c.topic
                                        )));
                                    };
                                    match crate::proto::descriptor_of(bytes, schema) {
                                        Ok(desc) => Some(desc),
                                        Err(e) => {
                                            return Err(self.at.damaged(format_args!("{e:#}")));
                                        }
                                    }
                                }
                                _ => None,
                            };
                            self.channels.insert(c.id, (channel, proto));
                        }
                        Record::Message { header, data } => {
                            let Some((channel, proto)) = self.channels.get(&header.channel_id)
                            else {
                                return Err(self.at.damaged(format_args!(
                                    "a message on channel {} before its channel record",
                                    header.channel_id
                                )));
                            };
                            let data = match proto {
                                Some(desc) => match crate::proto::json_of(desc, &data) {
                                    Ok(json) => json,
                                    Err(e) => {
                                        return Err(self.at.damaged(format_args!(
                                            "message {} on channel {}: {e:#}",
                                            header.sequence, header.channel_id
                                        )));
                                    }
                                },
                                None => data.into_owned(),
                            };
                            return Ok(Event::Message(Written {
                                channel: *channel,
                                sequence: header.sequence,
                                log_time: header.log_time,
                                data,
                            }));
                        }
                        Record::Metadata(m) => return Ok(Event::Metadata(m.name, m.metadata)),
                        _ => {}
                    }
                }
            }
        }
    }
}

/// Where in which file reading is.
struct Position {
    path: PathBuf,
    /// Bytes handed to the reader so far: damage found is in the record
    /// that ends here.
    fed: u64,
    /// The file's length when opened, and whether it then ended with the
    /// end magic (closed: a record that runs past its end is damage, not
    /// a cut).
    len: u64,
    closed: bool,
}

impl Position {
    /// Damage found at the bytes read so far.
    fn damaged(&self, why: impl std::fmt::Display) -> Stop {
        Stop::Damaged(crate::Damage {
            file: self.path.clone(),
            at_byte: self.fed,
            file_bytes: self.len,
            why: crate::printable(&why.to_string()),
        })
    }

    /// The reader's error as a [`Stop`]: the end of an unclosed file
    /// inside a record is a cut; anything else is damage.
    fn stop(&self, e: McapError) -> Stop {
        match e {
            McapError::UnexpectedEof if !self.closed => Stop::Cut(e.to_string()),
            McapError::RecordTooLarge { .. } | McapError::ChunkTooLarge(_) => {
                self.damaged(format_args!("{e}, more than a file of this size holds"))
            }
            e => self.damaged(e),
        }
    }
}

/// Whether the file's last bytes are the MCAP magic (a closed file's).
fn ends_with_magic(file: &mut File, len: u64) -> std::io::Result<bool> {
    use std::io::{Seek as _, SeekFrom};
    let magic_len = mcap::MAGIC.len() as u64;
    if len < 2 * magic_len {
        return Ok(false);
    }
    let mut tail = [0u8; 8];
    file.seek(SeekFrom::End(-(magic_len as i64)))?;
    file.read_exact(&mut tail)?;
    file.seek(SeekFrom::Start(0))?;
    Ok(tail[..] == mcap::MAGIC[..])
}
