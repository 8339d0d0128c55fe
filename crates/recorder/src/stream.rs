//! One MCAP file read front to back as its bytes come, through the `mcap`
//! crate's sans-io `LinearReader`: the records it holds, turned into
//! [`Event`]s, in bounded memory (a record longer than
//! [`RECORD_LIMIT`] is an error, never an allocation of its length).
//! The one reader under [`crate::Reader`] (a finished recording) and
//! [`crate::Follow`] (one being written).

use crate::channels::Channel;
use crate::proto::Protobuf;
use anyhow::{Result, anyhow};
use mcap::McapError;
use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use prost_reflect::MessageDescriptor;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::Read as _;
use std::path::{Path, PathBuf};

/// The longest record (or chunk header, or compressed input buffered
/// for a chunk) read: the recorder's own are at most a chunk's worth of
/// one message, far below; a longer one is a damaged or hostile file.
pub const RECORD_LIMIT: usize = 64 << 20;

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
    /// The file ends inside a record, or what follows is not valid MCAP:
    /// it reads up to here (a writer killed, a disk that filled).
    Cut(String),
    /// It cannot be read at all, or holds a record too long to read.
    Fatal(anyhow::Error),
}

/// An MCAP file being read.
pub(crate) struct Stream {
    path: PathBuf,
    file: File,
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
        let file = File::open(path).map_err(|e| anyhow!("cannot read {}: {e}", path.display()))?;
        // Not checked after the end magic: a growing file's end is never
        // known, and a finished one has nothing after it.
        let options = LinearReaderOptions::default()
            .with_check_finishes_after_end_magic(false)
            .with_record_length_limit(RECORD_LIMIT);
        Ok(Self {
            path: path.to_owned(),
            file,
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
        &self.path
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
        let name = self.path.display().to_string();
        loop {
            let event = match self.reader.next_event() {
                None => return Ok(Event::End),
                Some(Ok(e)) => e,
                Some(Err(e)) => return Err(stop(&name, e)),
            };
            match event {
                LinearReadEvent::ReadRequest(want) => {
                    let buf = self.reader.insert(want.clamp(1, READ_SIZE));
                    let got = self
                        .file
                        .read(buf)
                        .map_err(|e| Stop::Fatal(anyhow!("cannot read {name}: {e}")))?;
                    if got == 0 && self.growing {
                        // Not written yet. (Zero would tell the reader
                        // "end of file", so it is not passed on.)
                        return Ok(Event::Pending);
                    }
                    self.reader.notify_read(got);
                }
                LinearReadEvent::Record { opcode, data } => {
                    if opcode == mcap::records::op::DATA_END {
                        // The summary repeats schemas and channels; only
                        // the footer matters from here.
                        self.past_data_end = true;
                        continue;
                    }
                    if self.past_data_end {
                        continue;
                    }
                    let record = mcap::parse_record(opcode, data).map_err(|e| stop(&name, e))?;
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
                                    let (schema, bytes) = self.schemas.get(&c.schema_id).ok_or_else(|| {
                                        Stop::Fatal(anyhow!(
                                            "{name}: channel {} is protobuf with no protobuf schema",
                                            c.topic
                                        ))
                                    })?;
                                    let desc = crate::proto::descriptor_of(bytes, schema)
                                        .map_err(|e| Stop::Fatal(anyhow!("{name}: {e:#}")))?;
                                    Some(desc)
                                }
                                _ => None,
                            };
                            self.channels.insert(c.id, (channel, proto));
                        }
                        Record::Message { header, data } => {
                            let Some((channel, proto)) = self.channels.get(&header.channel_id)
                            else {
                                return Err(Stop::Cut(format!(
                                    "a message on channel {} before its channel record",
                                    header.channel_id
                                )));
                            };
                            let data = match proto {
                                Some(desc) => crate::proto::json_of(desc, &data).map_err(|e| {
                                    Stop::Fatal(anyhow!(
                                        "{name}: message {} on channel {}: {e:#}",
                                        header.sequence,
                                        header.channel_id
                                    ))
                                })?,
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

/// A reader's error as a [`Stop`]: a record too long is fatal (the file
/// is damaged or hostile), anything else ends the file there.
fn stop(name: &str, e: McapError) -> Stop {
    match e {
        McapError::RecordTooLarge { .. } | McapError::ChunkTooLarge(_) => Stop::Fatal(anyhow!(
            "{name}: a record longer than {} MiB: not a recording this reader takes ({e})",
            RECORD_LIMIT >> 20
        )),
        e => Stop::Cut(e.to_string()),
    }
}
