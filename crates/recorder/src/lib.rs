//! The flexloop recorder: a third process that reads what the plant and
//! controller publish (the plant's record of each period, the torques,
//! both loops' events) from iceoryx2 shared memory with deep subscriber
//! buffers, never slowing the loops, and writes it to an MCAP file as the
//! run goes, in one file or in pieces ([`Split`], [`Keep`]); and the
//! readers that get a recording back in one pass, finished or not
//! ([`Reader`]), or follow it as it grows ([`Follow`]).
//!
//! Every message passes through one [`Sink`]: the recording
//! ([`Pieces`], each file an [`McapFile`]), and any other sink given to
//! [`record`] (a live view).
//! The channels and their JSON Schemas are in [`channels`]; what is lost
//! in which failure is in docs/recording.md.
//!
//! ```no_run
//! let opts = flexloop_recorder::Options {
//!     instance: "lab1".into(),
//!     path: "results/lab1/run.mcap".into(),
//!     poll_ms: 2,
//!     max_bytes: None,
//!     scene_rate_hz: 50.0,
//!     split: flexloop_recorder::Split::default(),
//!     keep: flexloop_recorder::Keep::default(),
//!     encoding: flexloop_recorder::Encoding::default(),
//! };
//! // Runs until SIGINT or SIGTERM.
//! let outcome = flexloop_recorder::record(&opts, || println!("ready"), None, None)?;
//! println!("{} records, {} lost", outcome.counts.records, outcome.counts.records_lost);
//! let mut reader = flexloop_recorder::Reader::open(&opts.path)?;
//! let messages = reader.by_ref().count();
//! assert!(reader.info().finished);
//! # Ok::<(), anyhow::Error>(())
//! ```

#![deny(missing_docs)]

pub mod channels;
mod damage;
mod fields;
mod follow;
pub mod layout;
mod live;
mod mcap_file;
mod pieces;
pub mod proto;
mod read;
mod recorder;
mod run;
pub mod scene;
mod sink;
mod stream;
pub mod windows;

pub use channels::{Channel, Encoding};
pub use damage::{Damage, printable};
pub use flexloop_live::LiveOptions;
pub use follow::{Follow, Raw};
pub use live::LiveSink;
pub use mcap_file::McapFile;
pub use pieces::{Keep, Pieces, Split};
pub use read::{Info, Reader};
pub use recorder::{Counts, Recorder};
pub use run::{Options, Outcome, record};
pub use scene::{ArmGeometry, ArmShape, GeometryFactory};
pub use sink::{OutMessage, Sink, Tee};
pub use stream::{RECORD_FLOOR, RECORD_LIMIT, record_limit};

/// The longest time between two closed chunks, ms: a recorder killed with
/// SIGKILL loses at most what arrived in this time (plus what was still
/// in its subscriber buffers). Each chunk costs the writer a chunk-index
/// entry (about 300 B) until its piece closes: 500 ms keeps a 10-minute
/// piece's index near 400 kB, where 100 ms made it grow by 2 MB
/// (docs/performance.md, "Memory over a long run").
pub const FLUSH_EVERY_MS: u64 = 500;
