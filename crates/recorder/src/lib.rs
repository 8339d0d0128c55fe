//! The flexloop recorder: a third process that reads what the plant and
//! controller publish (the plant's record of each period, the torques,
//! both loops' events) from iceoryx2 shared memory with deep subscriber
//! buffers, never slowing the loops, and writes it to an MCAP file as the
//! run goes; and the reader that gets a recording back, finished or not.
//!
//! Every message passes through one [`Sink`]: the MCAP file
//! ([`McapFile`]), and any other sink given to [`record`] (a live view).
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
//! };
//! // Runs until SIGINT or SIGTERM.
//! let outcome = flexloop_recorder::record(&opts, || println!("ready"), None, None)?;
//! println!("{} records, {} lost", outcome.counts.records, outcome.counts.records_lost);
//! let rec = flexloop_recorder::read(&opts.path)?;
//! assert!(rec.finished);
//! # Ok::<(), anyhow::Error>(())
//! ```

#![deny(missing_docs)]

pub mod channels;
mod follow;
mod live;
mod mcap_file;
mod read;
mod recorder;
mod run;
pub mod scene;
mod sink;

pub use channels::Channel;
pub use follow::{Follow, Raw};
pub use live::LiveSink;
pub use mcap_file::McapFile;
pub use read::{Read, Recording, read};
pub use recorder::{Counts, Recorder};
pub use run::{Options, Outcome, record};
pub use scene::{ArmGeometry, ArmShape, GeometryFactory};
pub use sink::{OutMessage, Sink, Tee};

/// The longest time between two closed chunks, ms: a recorder killed with
/// SIGKILL loses at most what arrived in this time (plus what was still
/// in its subscriber buffers).
pub const FLUSH_EVERY_MS: u64 = 100;
