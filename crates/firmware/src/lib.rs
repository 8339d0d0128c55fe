//! The controller as firmware: what the board does with each frame the
//! bridge sends it ([`Board`]), with no hardware in it, so that the host
//! tests the very loop the board runs. The board's own glue (its UART, its
//! clock) is in `main.rs`.
//!
//! - A [`Payload::Start`] builds the law from the run's configuration,
//!   validated as `Controller::new` does: [`Status::Ready`], or
//!   [`Status::Refused`] with the law's own reason. The image holds the
//!   NE = 2 law (the paper's computed model) in f64 and in f32
//!   ([`Precision`]); another mesh is refused.
//! - Each [`Payload::State`] on the law's mesh is stepped (or, after the
//!   plant's safe-mode stop, held at its hold point) and answered by a
//!   [`Payload::Torque`] for the same period, with the board's times of
//!   it in its clock's ticks: when the state's first byte came
//!   ([`Board::began`]), how long the rest took, the answer, the law
//!   within it. A state of another size is counted and not stepped. A
//!   state of the period just answered (its sender lost the torque and
//!   sent it again) gets the same torque, unstepped, with this state's
//!   times.
//! - The watchdog: no state for the Start's `watchdog_us` of the board's
//!   clock, and the board stops answering and says [`Status::Hold`] once;
//!   the plant, whose torques stop, holds the arm in its own safe mode.
//!   The next state is answered again, after [`Status::Resumed`].
//! - A [`Payload::Query`] (off the loop, at a run's end) is answered by
//!   the board's glue with [`Board::usage`]: the stack's high-water mark
//!   and what the board has done.
//!
//! ```
//! use flexloop_firmware::{Board, Clock};
//! use flexloop_link::{Frame, Payload, Precision, Start, Status};
//! struct Fixed;
//! impl Clock for Fixed {
//!     const TICKS_PER_US: u64 = 25;
//!     fn ticks(&self) -> u64 { 0 }
//! }
//! let mut board = Board::new();
//! let start = Start {
//!     config: flexloop_control::PaperCase::MassLowStiffHighRobust.config(),
//!     elements: 2,
//!     precision: Precision::F64,
//!     watchdog_us: 20_000,
//! };
//! let mut sent = Vec::new();
//! board.take(Frame { seq: 0, payload: Payload::Start(start) }, &Fixed, &mut |f| sent.push(f));
//! assert_eq!(sent[0].payload, Payload::Status(Status::Ready { ticks_per_us: 25 }));
//! ```

#![no_std]
#![deny(missing_docs)]

use core::fmt::Write as _;
use flexloop_control::{Controller, Measurement};
use flexloop_link::{Frame, Payload, Precision, REASON_LEN, State, Status, Torque};

/// Elements per link of the law this image holds.
pub const ELEMENTS: u8 = 2;
/// Its generalized coordinates (3 + 8 · 2).
pub const COORDS: usize = 19;

type Law64 = Controller<2, 19, 16>;
type Law32 = Controller<2, 19, 16, f32>;

/// The law, once a Start has built it.
// One law at a time, in place: its size is paid once, and there is no heap
// to box it in.
#[allow(clippy::large_enum_variant)]
enum Law {
    None,
    F64(Law64),
    F32(Law32),
}

/// A span of ticks as the link carries it (at 25 MHz, 171 s at most).
fn ticks32(span: u64) -> u32 {
    u32::try_from(span).unwrap_or(u32::MAX)
}

/// The board's clock.
pub trait Clock {
    /// Ticks per µs.
    const TICKS_PER_US: u64;
    /// A free-running count of ticks.
    fn ticks(&self) -> u64;
}

/// What the board has done, for its status and the tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BoardCounts {
    /// States stepped.
    pub stepped: u64,
    /// States not stepped: before a Start, or of another mesh.
    pub refused: u64,
    /// Watchdog holds.
    pub holds: u64,
    /// States of the period just answered, answered again unstepped.
    pub repeated: u64,
}

/// The controller on the board: frames in, frames out.
pub struct Board {
    law: Law,
    seq: u32,
    /// When the first byte of the frame being taken came, in ticks.
    began: u64,
    watchdog_ticks: u64,
    /// When the last state (or the Start) came, in ticks.
    last_state: u64,
    last_k: u64,
    holding: bool,
    /// The last torque sent: a state of the same period again (its sender
    /// did not get the answer) is answered with it, not stepped again.
    last: Option<Torque>,
    counts: BoardCounts,
}

impl Default for Board {
    fn default() -> Self {
        Self::new()
    }
}

/// A reason cut to [`REASON_LEN`] bytes, at a character boundary.
struct Reason(heapless::String<REASON_LEN>);

impl core::fmt::Write for Reason {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        for c in s.chars() {
            // Full: the rest is dropped, the reason stays what fits.
            if self.0.push(c).is_err() {
                break;
            }
        }
        Ok(())
    }
}

fn refused(why: core::fmt::Arguments<'_>) -> Status {
    let mut r = Reason(heapless::String::new());
    let _ = r.write_fmt(why);
    Status::Refused { reason: r.0 }
}

impl Board {
    /// A board that waits for its Start.
    pub const fn new() -> Self {
        Self {
            law: Law::None,
            seq: 0,
            began: 0,
            watchdog_ticks: 0,
            last_state: 0,
            last_k: 0,
            holding: false,
            last: None,
            counts: BoardCounts {
                stepped: 0,
                refused: 0,
                holds: 0,
                repeated: 0,
            },
        }
    }

    /// What it has done.
    pub fn counts(&self) -> BoardCounts {
        self.counts
    }

    fn send(&mut self, payload: Payload, out: &mut impl FnMut(Frame)) {
        out(Frame {
            seq: self.seq,
            payload,
        });
        self.seq = self.seq.wrapping_add(1);
    }

    /// The first byte of a frame came in at `ticks` (the UART's loop says
    /// so; the frame's closing 0 is its [`Board::take`]).
    pub fn began(&mut self, ticks: u64) {
        self.began = ticks;
    }

    /// Takes one frame from the bridge; what it answers goes to `out`, in
    /// order.
    pub fn take<C: Clock>(&mut self, frame: Frame, clock: &C, out: &mut impl FnMut(Frame)) {
        match frame.payload {
            Payload::Start(s) => {
                let status = if s.elements != ELEMENTS {
                    self.law = Law::None;
                    refused(format_args!(
                        "this image holds the NE = {ELEMENTS} law, not NE = {}",
                        s.elements
                    ))
                } else {
                    match Law64::new(s.config) {
                        Ok(law) => {
                            self.law = match s.precision {
                                Precision::F64 => Law::F64(law),
                                Precision::F32 => Law::F32(law.cast()),
                            };
                            self.watchdog_ticks = u64::from(s.watchdog_us) * C::TICKS_PER_US;
                            self.last_state = clock.ticks();
                            self.holding = false;
                            self.last = None;
                            Status::Ready {
                                ticks_per_us: u32::try_from(C::TICKS_PER_US).unwrap_or(u32::MAX),
                            }
                        }
                        Err(e) => {
                            self.law = Law::None;
                            refused(format_args!("{e}"))
                        }
                    }
                };
                self.send(Payload::Status(status), out);
            }
            Payload::State(s) => self.state(&s, clock, out),
            // Frames the board sends, not takes. A Query is its glue's to
            // answer, with Board::usage: only the glue can read the stack.
            Payload::Torque(_) | Payload::Status(_) | Payload::Query => {}
        }
    }

    /// Answers a [`Payload::Query`]: the stack's high-water mark and size
    /// (bytes, as the board's glue measured them) and what the board has
    /// done, in a [`Status::Usage`].
    pub fn usage(&mut self, stack_bytes: u32, stack_size: u32, out: &mut impl FnMut(Frame)) {
        let c = self.counts;
        self.send(
            Payload::Status(Status::Usage {
                stack_bytes,
                stack_size,
                stepped: c.stepped,
                refused: c.refused,
                holds: c.holds,
            }),
            out,
        );
    }

    fn state<C: Clock>(&mut self, s: &State, clock: &C, out: &mut impl FnMut(Frame)) {
        let received = clock.ticks();
        if matches!(self.law, Law::None) || s.q.len() != COORDS || s.qd.len() != COORDS {
            self.counts.refused += 1;
            return;
        }
        let mut m = Measurement::<COORDS>::zeros();
        m.q.copy_from_slice(&s.q);
        m.qd.copy_from_slice(&s.qd);
        m.tip = s.tip;
        m.tip_vel = s.tip_vel;
        self.last_state = received;
        if self.holding {
            self.holding = false;
            self.send(Payload::Status(Status::Resumed { k: s.k }), out);
        }
        if let Some(t) = self.last.filter(|t| t.k == s.k) {
            self.counts.repeated += 1;
            let t = self.stamped(t, received, clock);
            self.send(Payload::Torque(t), out);
            return;
        }
        let t0 = clock.ticks();
        let cmd = match (&mut self.law, &s.hold) {
            (Law::F64(law), None) => law.step(s.t, &m),
            (Law::F32(law), None) => law.step(s.t, &m),
            (Law::F64(law), Some(q)) => law.hold(q, &m),
            (Law::F32(law), Some(q)) => law.hold(q, &m),
            (Law::None, _) => return,
        };
        let law_ticks = clock.ticks().wrapping_sub(t0);
        self.counts.stepped += 1;
        self.last_k = s.k;
        let torque = Torque {
            k: s.k,
            torque: cmd.torque,
            stage: cmd.stage as u8,
            flags: cmd.flags.0,
            law_ticks: ticks32(law_ticks),
            arrived_ticks: 0,
            receive_ticks: 0,
            reply_ticks: 0,
        };
        self.last = Some(torque);
        let torque = self.stamped(torque, received, clock);
        self.send(Payload::Torque(torque), out);
    }

    /// `t` with the times of the state it now answers, which closed at
    /// `received`: its first byte's, its transfer, the answer's so far.
    fn stamped<C: Clock>(&self, mut t: Torque, received: u64, clock: &C) -> Torque {
        t.arrived_ticks = self.began;
        t.receive_ticks = ticks32(received.wrapping_sub(self.began));
        t.reply_ticks = ticks32(clock.ticks().wrapping_sub(received));
        t
    }

    /// Called while no byte comes: once the watchdog's time has passed
    /// since the last state, stops answering and says [`Status::Hold`].
    pub fn idle<C: Clock>(&mut self, clock: &C, out: &mut impl FnMut(Frame)) {
        if matches!(self.law, Law::None) || self.holding {
            return;
        }
        if clock.ticks().wrapping_sub(self.last_state) > self.watchdog_ticks {
            self.holding = true;
            self.counts.holds += 1;
            let last_k = self.last_k;
            self.send(Payload::Status(Status::Hold { last_k }), out);
        }
    }
}
