//! The frames of flexloop's serial link: what a host bridge and a
//! controller on a drive's processor (an emulated Cortex-M board, or a real
//! one on a tty) send each other, and how they are put on the wire and
//! taken off it. `no_std`, no allocation: the firmware and the host build
//! the same code.
//!
//! On the wire a frame is its [`postcard`] bytes, then their CRC-32C
//! (Castagnoli), COBS-encoded (no 0 byte inside), then a 0 byte that ends
//! it. A receiver that starts mid-frame, or meets a damaged one, finds the
//! next frame at the next 0. Each end numbers its frames ([`Frame::seq`]);
//! the [`Decoder`] counts what the line lost or damaged ([`Counts`]) and
//! hands on only whole frames that pass the CRC: a bad frame never reaches
//! the law.
//!
//! ```
//! use flexloop_link::{Decoder, Frame, Payload, Torque, encode, MAX_WIRE};
//! let torque = Torque {
//!     k: 41, torque: [1.0, -2.0, 0.5], stage: 1, flags: 0,
//!     law_ticks: 900, arrived_ticks: 1_000_000, receive_ticks: 9_000, reply_ticks: 1_200,
//! };
//! let frame = Frame { seq: 7, payload: Payload::Torque(torque) };
//! let mut wire = [0u8; MAX_WIRE];
//! let n = encode(&frame, &mut wire)?;
//! let mut rx = Decoder::new();
//! let got: Vec<Frame> = wire[..n].iter().filter_map(|&b| rx.push(b)).collect();
//! assert_eq!(got, [frame]);
//! assert_eq!(rx.counts().frames, 1);
//! # Ok::<(), flexloop_link::LinkError>(())
//! ```

#![no_std]
#![deny(missing_docs)]

#[cfg(feature = "std")]
extern crate std;

mod clock;
#[cfg(feature = "std")]
pub mod host;

pub use clock::{BoardClock, Hops};
use crc::{CRC_32_ISCSI, Crc};
use flexloop_control::ControllerConfig;
use heapless::Vec;
use serde::{Deserialize, Serialize};

/// The most generalized coordinates a state carries: NE = 8 per link, the
/// finest mesh the model has (3 + 8 · 8).
pub const MAX_COORDS: usize = 67;

/// The longest frame on the wire, bytes, its closing 0 included: the
/// largest state (two full vectors of [`MAX_COORDS`]) with postcard's
/// lengths, the CRC and COBS's overhead, with room to spare. A longer run
/// of bytes without a 0 is not a frame ([`Counts::overlong`]).
pub const MAX_WIRE: usize = 1280;

/// The CRC of every frame: CRC-32C (Castagnoli; iSCSI's), which detects
/// every burst error up to 32 bits.
pub static CRC: Crc<u32> = Crc::<u32>::new(&CRC_32_ISCSI);

/// Which arithmetic the board's law runs in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Precision {
    /// `Controller<_, _, _, f64>`: the host's law, bit for bit where the
    /// math libraries agree (a double-precision FPU: Cortex-M7).
    F64,
    /// `Controller<_, _, _, f32>`, cast from the f64 one (a
    /// single-precision FPU: Cortex-M4F).
    F32,
}

/// The bridge's first frame: the run's controller configuration, which
/// the board validates as `Controller::new` does before it takes a state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Start {
    /// The law's configuration.
    pub config: ControllerConfig,
    /// Elements per flexible link of the law's model (the state's mesh).
    pub elements: u8,
    /// The law's arithmetic.
    pub precision: Precision,
    /// The board holds the arm when no state has come for this long, µs
    /// of its own clock.
    pub watchdog_us: u32,
}

/// One period's measurement, on the law's mesh.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// The period.
    pub k: u64,
    /// The plant's time of the period, s.
    pub t: f64,
    /// Generalized coordinates: the joints, then the flexible ones.
    pub q: Vec<f64, MAX_COORDS>,
    /// Their rates.
    pub qd: Vec<f64, MAX_COORDS>,
    /// End point, m.
    pub tip: [f64; 3],
    /// End-point velocity, m/s.
    pub tip_vel: [f64; 3],
    /// After the plant's safe-mode stop: the joint angles to hold the arm
    /// at, rad, instead of following the path (the law's `hold`).
    pub hold: Option<[f64; 3]>,
}

/// The law's answer to one state, with the board's times of it: in
/// ticks of the board's clock ([`Status::Ready`] says how many a µs),
/// from which the host puts the link's hops on its own clock
/// ([`BoardClock`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Torque {
    /// The period of the state it answers.
    pub k: u64,
    /// Joint torques, N m.
    pub torque: [f64; 3],
    /// The law's stage (1: I, 2: II).
    pub stage: u8,
    /// The law's step flags.
    pub flags: u32,
    /// The law's step on the board, ticks.
    pub law_ticks: u32,
    /// The board's clock when the state's first byte came in, ticks.
    pub arrived_ticks: u64,
    /// From then to the state's closing 0 (the state's transfer), ticks.
    pub receive_ticks: u32,
    /// From the closing 0 to this torque's sending (decoding, the law),
    /// ticks.
    pub reply_ticks: u32,
}

/// The longest reason a [`Status::Refused`] carries, bytes.
pub const REASON_LEN: usize = 120;

/// What the board says of itself.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Status {
    /// The configuration was taken: the law is built and waits for states.
    Ready {
        /// The rate of the board's clock, ticks a µs (its torques' times
        /// are in these ticks).
        ticks_per_us: u32,
    },
    /// The configuration was refused: why, in the law's own words (cut
    /// to [`REASON_LEN`] bytes).
    Refused {
        /// The reason.
        reason: heapless::String<REASON_LEN>,
    },
    /// No state for the watchdog's time: the board commands a hold.
    Hold {
        /// The last period it answered.
        last_k: u64,
    },
    /// States came again after a hold.
    Resumed {
        /// The first period answered again.
        k: u64,
    },
    /// The answer to a [`Payload::Query`]: what the board has used and
    /// done since its reset.
    Usage {
        /// The stack's high-water mark, bytes: the deepest the stack has
        /// been (the stack is painted at reset and the first word no
        /// longer paint is looked for).
        stack_bytes: u32,
        /// The stack's size, bytes (the RAM the image leaves it).
        stack_size: u32,
        /// States stepped.
        stepped: u64,
        /// States not stepped: before a Start, or of another mesh.
        refused: u64,
        /// Watchdog holds.
        holds: u64,
    },
}

/// What a frame carries.
// No heap to box the state in: a frame is built, sent or taken whole, one
// at a time, so its size is paid once.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Payload {
    /// Bridge to board: the configuration.
    Start(Start),
    /// Bridge to board: a state.
    State(State),
    /// Board to bridge: a torque.
    Torque(Torque),
    /// Board to bridge: the board's own news.
    Status(Status),
    /// Bridge to board: what have you used? Answered by
    /// [`Status::Usage`]; off the loop (the board scans its stack for it).
    Query,
}

/// One frame: its sender's sequence number and what it carries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// The sender's count of frames sent before this one (wraps at 2^32).
    pub seq: u32,
    /// The content.
    pub payload: Payload,
}

/// Why a frame could not be written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkError {
    /// The output buffer is shorter than the frame (give [`MAX_WIRE`]).
    BufferFull,
    /// The frame does not serialize (a state of more than
    /// [`MAX_COORDS`] coordinates cannot be built, so: never).
    Encoding,
}

impl core::fmt::Display for LinkError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            LinkError::BufferFull => write!(f, "the frame is longer than the buffer"),
            LinkError::Encoding => write!(f, "the frame does not serialize"),
        }
    }
}

/// Writes `frame` into `out` as it goes on the wire (COBS of postcard
/// bytes and CRC, then the closing 0); returns its length.
///
/// # Errors
/// `out` is too short ([`MAX_WIRE`] always suffices).
pub fn encode(frame: &Frame, out: &mut [u8]) -> Result<usize, LinkError> {
    use postcard::ser_flavors::{Cobs, Slice, crc::CrcModifier};
    let cobs = Cobs::try_new(Slice::new(out)).map_err(|_| LinkError::BufferFull)?;
    let flavor = CrcModifier::new(cobs, CRC.digest());
    match postcard::serialize_with_flavor(frame, flavor) {
        Ok(bytes) => Ok(bytes.len()),
        Err(postcard::Error::SerializeBufferFull) => Err(LinkError::BufferFull),
        Err(_) => Err(LinkError::Encoding),
    }
}

/// What a [`Decoder`] has seen.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    /// Whole frames handed on.
    pub frames: u64,
    /// Frames refused: bad COBS, a CRC that does not match, or bytes that
    /// are no frame of this version.
    pub bad: u64,
    /// Runs of more than [`MAX_WIRE`] bytes without a 0, dropped.
    pub overlong: u64,
    /// Frames missing between those handed on (their sequence numbers
    /// skipped): lost on the line, or refused above.
    pub lost: u64,
    /// Frames whose sequence number went back (a restarted sender, or a
    /// duplicate): handed on, and the count starts again from them.
    pub restarted: u64,
}

/// Takes a byte stream apart into frames: bytes in one at a time, whole
/// frames that pass the CRC out. Constant memory ([`MAX_WIRE`] bytes).
#[derive(Debug, Clone)]
pub struct Decoder {
    buf: [u8; MAX_WIRE],
    len: usize,
    /// The current run overflowed: dropped up to the next 0.
    overflowed: bool,
    next_seq: Option<u32>,
    counts: Counts,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Decoder {
    /// A decoder that has seen nothing.
    pub const fn new() -> Self {
        Self {
            buf: [0; MAX_WIRE],
            len: 0,
            overflowed: false,
            next_seq: None,
            counts: Counts {
                frames: 0,
                bad: 0,
                overlong: 0,
                lost: 0,
                restarted: 0,
            },
        }
    }

    /// What it has seen so far.
    pub fn counts(&self) -> Counts {
        self.counts
    }

    /// Takes one byte; a whole, checked frame when `byte` closes one.
    pub fn push(&mut self, byte: u8) -> Option<Frame> {
        if byte != 0 {
            if self.len == MAX_WIRE {
                if !self.overflowed {
                    self.overflowed = true;
                    self.counts.overlong += 1;
                }
                return None;
            }
            self.buf[self.len] = byte;
            self.len += 1;
            return None;
        }
        let (len, overflowed) = (self.len, self.overflowed);
        self.len = 0;
        self.overflowed = false;
        // An idle 0 (or the end of an overlong run) is no frame.
        if len == 0 || overflowed {
            return None;
        }
        let Some(frame) = self.decode(len) else {
            self.counts.bad += 1;
            return None;
        };
        if let Some(next) = self.next_seq {
            let ahead = frame.seq.wrapping_sub(next);
            if ahead < 1 << 31 {
                self.counts.lost += u64::from(ahead);
            } else {
                self.counts.restarted += 1;
            }
        }
        self.next_seq = Some(frame.seq.wrapping_add(1));
        self.counts.frames += 1;
        Some(frame)
    }

    fn decode(&mut self, len: usize) -> Option<Frame> {
        let n = cobs::decode_in_place(&mut self.buf[..len]).ok()?;
        postcard::from_bytes_crc32(&self.buf[..n], CRC.digest()).ok()
    }
}
