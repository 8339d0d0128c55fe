//! A rosbag2 directory: one MCAP file in the `ros2` profile (`ros2msg`
//! schemas, CDR messages, each channel's QoS in its metadata), written by
//! the `mcap` crate, and the bag's `metadata.yaml`, by `serde_norway`
//! (the maintained serde_yaml), written last: a directory without it is
//! not a bag, so an export that failed is never taken for one.

use super::msgs::Type;
use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// The rosbag2 metadata version written (ROS 2 Humble's, which every
/// later rosbag2 reads, as do the `rosbags` library and Foxglove).
pub const METADATA_VERSION: u32 = 5;

/// How a topic's messages were offered: what `ros2 bag play` offers
/// again.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Qos {
    /// Reliable, volatile, the last 10 kept (a sensor or state stream).
    Stream,
    /// Reliable, transient local, the last one kept: a subscriber that
    /// joins late still gets it (`/robot_description`, `/tf_static`).
    Latched,
}

impl Qos {
    /// The profile as rosbag2 writes it into `offered_qos_profiles`: a
    /// YAML list of one profile, with rmw's enum values (history 1: keep
    /// last; reliability 1: reliable; durability 1: transient local, 2:
    /// volatile; liveliness 1: automatic) and the infinite durations.
    pub fn profiles(self) -> String {
        let (depth, durability) = match self {
            Qos::Stream => (10, 2),
            Qos::Latched => (1, 1),
        };
        let infinite = Duration {
            sec: 9_223_372_036,
            nsec: 854_775_807,
        };
        let p = Profile {
            history: 1,
            depth,
            reliability: 1,
            durability,
            deadline: infinite,
            lifespan: infinite,
            liveliness: 1,
            liveliness_lease_duration: infinite,
            avoid_ros_namespace_conventions: false,
        };
        serde_norway::to_string(&[p]).unwrap_or_default()
    }
}

#[derive(Serialize, Clone, Copy)]
struct Duration {
    sec: u64,
    nsec: u64,
}

#[derive(Serialize)]
struct Profile {
    history: u32,
    depth: u32,
    reliability: u32,
    durability: u32,
    deadline: Duration,
    lifespan: Duration,
    liveliness: u32,
    liveliness_lease_duration: Duration,
    avoid_ros_namespace_conventions: bool,
}

struct Topic {
    name: String,
    kind: Type,
    qos: Qos,
    channel: u16,
    count: u64,
}

/// A rosbag2 directory being written.
pub struct Bag {
    dir: PathBuf,
    file_name: String,
    writer: mcap::Writer<BufWriter<flexloop_files::Partial>>,
    schemas: BTreeMap<Type, u16>,
    topics: Vec<Topic>,
    first_ns: Option<u64>,
    last_ns: u64,
}

/// A topic of a [`Bag`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicId(usize);

impl Bag {
    /// Creates the directory `dir` (which must not exist: an earlier bag
    /// is never overwritten) and its MCAP file, `<dir name>_0.mcap`.
    ///
    /// # Errors
    /// `dir` exists (anything there, a symlink too), or cannot be made.
    pub fn create(dir: &Path) -> Result<Self> {
        if std::fs::symlink_metadata(dir).is_ok() {
            bail!(
                "{} exists: a bag is not written over anything (remove it or give another --out)",
                dir.display()
            );
        }
        std::fs::create_dir(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let stem = dir
            .file_name()
            .map_or_else(|| "bag".into(), |n| n.to_string_lossy().into_owned());
        let file_name = format!("{stem}_0.mcap");
        let path = dir.join(&file_name);
        let file = flexloop_files::Partial::create(&path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("flexloop ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .create(BufWriter::new(file))
            .with_context(|| path.display().to_string())?;
        Ok(Self {
            dir: dir.to_owned(),
            file_name,
            writer,
            schemas: BTreeMap::new(),
            topics: Vec::new(),
            first_ns: None,
            last_ns: 0,
        })
    }

    /// Declares topic `name` of type `kind`, offered with `qos`.
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn topic(&mut self, name: &str, kind: Type, qos: Qos) -> Result<TopicId> {
        let schema = match self.schemas.get(&kind) {
            Some(&id) => id,
            None => {
                let id =
                    self.writer
                        .add_schema(kind.name(), "ros2msg", kind.schema().as_bytes())?;
                self.schemas.insert(kind, id);
                id
            }
        };
        let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), qos.profiles())]);
        let channel = self.writer.add_channel(schema, name, "cdr", &metadata)?;
        self.topics.push(Topic {
            name: name.into(),
            kind,
            qos,
            channel,
            count: 0,
        });
        Ok(TopicId(self.topics.len() - 1))
    }

    /// Writes one message's CDR bytes on `topic` at `log_ns` (ns since
    /// 1970: the bag's time, which `ros2 bag play --clock` publishes).
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn write(&mut self, topic: TopicId, log_ns: u64, cdr: &[u8]) -> Result<()> {
        let t = &mut self.topics[topic.0];
        let header = mcap::records::MessageHeader {
            channel_id: t.channel,
            sequence: t.count as u32,
            log_time: log_ns,
            publish_time: log_ns,
        };
        t.count += 1;
        self.first_ns = Some(self.first_ns.map_or(log_ns, |f| f.min(log_ns)));
        self.last_ns = self.last_ns.max(log_ns);
        self.writer
            .write_to_known_channel(&header, cdr)
            .with_context(|| format!("cannot write {}", self.dir.display()))
    }

    /// Gives the bag up: its unfinished file and the directory it made
    /// go (nothing else can be in a directory it made).
    pub fn abandon(self) {
        let partial = flexloop_files::partial_path(&self.dir.join(&self.file_name));
        let dir = self.dir.clone();
        drop(self);
        let _ = std::fs::remove_file(partial);
        let _ = std::fs::remove_dir(dir);
    }

    /// Messages written on `topic`.
    pub fn count(&self, topic: TopicId) -> u64 {
        self.topics[topic.0].count
    }

    /// Closes the MCAP file and writes `metadata.yaml`: the bag is whole.
    ///
    /// # Errors
    /// A file cannot be written.
    pub fn finish(mut self) -> Result<PathBuf> {
        let what = || format!("cannot write {}", self.dir.display());
        self.writer.finish().with_context(what)?;
        let file = self
            .writer
            .into_inner()
            .into_inner()
            .map_err(|e| anyhow::anyhow!("{}: {}", what(), e.error()))?;
        file.finish().with_context(what)?;
        let start = self.first_ns.unwrap_or(0);
        let duration = Nanoseconds {
            nanoseconds: self.last_ns.saturating_sub(start),
        };
        let starting_time = SinceEpoch {
            nanoseconds_since_epoch: start,
        };
        let message_count = self.topics.iter().map(|t| t.count).sum();
        let meta = Metadata {
            rosbag2_bagfile_information: Information {
                version: METADATA_VERSION,
                storage_identifier: "mcap",
                duration,
                starting_time,
                message_count,
                topics_with_message_count: self
                    .topics
                    .iter()
                    .map(|t| TopicCount {
                        topic_metadata: TopicMetadata {
                            name: t.name.clone(),
                            r#type: t.kind.name(),
                            serialization_format: "cdr",
                            offered_qos_profiles: t.qos.profiles(),
                        },
                        message_count: t.count,
                    })
                    .collect(),
                compression_format: "",
                compression_mode: "",
                relative_file_paths: vec![self.file_name.clone()],
                files: vec![FileInformation {
                    path: self.file_name.clone(),
                    starting_time,
                    duration,
                    message_count,
                }],
            },
        };
        let yaml = serde_norway::to_string(&meta).context("cannot write metadata.yaml")?;
        let path = self.dir.join("metadata.yaml");
        flexloop_files::write(&path, yaml.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(self.dir)
    }
}

#[derive(Serialize)]
struct Metadata {
    rosbag2_bagfile_information: Information,
}

#[derive(Serialize, Clone, Copy)]
struct Nanoseconds {
    nanoseconds: u64,
}

#[derive(Serialize, Clone, Copy)]
struct SinceEpoch {
    nanoseconds_since_epoch: u64,
}

#[derive(Serialize)]
struct Information {
    version: u32,
    storage_identifier: &'static str,
    duration: Nanoseconds,
    starting_time: SinceEpoch,
    message_count: u64,
    topics_with_message_count: Vec<TopicCount>,
    compression_format: &'static str,
    compression_mode: &'static str,
    relative_file_paths: Vec<String>,
    files: Vec<FileInformation>,
}

#[derive(Serialize)]
struct TopicCount {
    topic_metadata: TopicMetadata,
    message_count: u64,
}

#[derive(Serialize)]
struct TopicMetadata {
    name: String,
    r#type: &'static str,
    serialization_format: &'static str,
    offered_qos_profiles: String,
}

#[derive(Serialize)]
struct FileInformation {
    path: String,
    starting_time: SinceEpoch,
    duration: Nanoseconds,
    message_count: u64,
}
