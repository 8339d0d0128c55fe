//! The host's end of the link over a stream socket (QEMU's UART0 on a
//! Unix socket): frames out, whole frames in by a deadline. Feature `std`.
//! A [`Line`] may damage the bytes either way, for tests of a bad line;
//! [`Clean`] leaves them alone.
//!
//! ```
//! use flexloop_link::host::{Clean, HostLink};
//! use flexloop_link::{Frame, Payload};
//! use std::time::{Duration, Instant};
//! let (a, b) = std::os::unix::net::UnixStream::pair()?;
//! let (mut host, mut board) = (HostLink::new(a, Clean), HostLink::new(b, Clean));
//! host.send(Payload::Query)?;
//! let got = board.receive(Instant::now() + Duration::from_secs(1));
//! assert_eq!(got, Some(Frame { seq: 0, payload: Payload::Query }));
//! assert_eq!(board.receive(Instant::now()), None, "nothing more by the deadline");
//! # Ok::<(), std::io::Error>(())
//! ```

use crate::{Counts, Decoder, Frame, MAX_WIRE, Payload, encode};
use std::io::{Error, ErrorKind, Read, Write};
use std::os::unix::net::UnixStream;
use std::string::ToString;
use std::time::{Duration, Instant};

/// What the line does to the bytes on their way: nothing ([`Clean`]), or
/// a fault injector's damage.
pub trait Line {
    /// May change an encoded frame before it is written: `wire` is the
    /// frame without its closing 0.
    fn outgoing(&mut self, wire: &mut [u8]) {
        let _ = wire;
    }

    /// May change a byte read before the decoder sees it.
    fn incoming(&mut self, byte: u8) -> u8 {
        byte
    }
}

/// A line that leaves the bytes alone.
#[derive(Debug, Clone, Copy, Default)]
pub struct Clean;

impl Line for Clean {}

/// The host's end of the link ([module docs](self)).
pub struct HostLink<L: Line> {
    stream: UnixStream,
    rx: Decoder,
    seq: u32,
    wire: [u8; MAX_WIRE],
    buf: [u8; 2048],
    /// Bytes read but not yet decoded: `buf[at..len]`.
    at: usize,
    len: usize,
    dead: bool,
    line: L,
}

impl<L: Line> HostLink<L> {
    /// The link over `stream`, its bytes passing `line`.
    pub fn new(stream: UnixStream, line: L) -> Self {
        Self {
            stream,
            rx: Decoder::new(),
            seq: 0,
            wire: [0; MAX_WIRE],
            buf: [0; 2048],
            at: 0,
            len: 0,
            dead: false,
            line,
        }
    }

    /// Sends `payload` as the next frame; its length on the wire. An
    /// error if it does not encode, or the link is gone (then
    /// [`is_dead`](Self::is_dead)).
    pub fn send(&mut self, payload: Payload) -> std::io::Result<usize> {
        let frame = Frame {
            seq: self.seq,
            payload,
        };
        self.seq = self.seq.wrapping_add(1);
        let n = encode(&frame, &mut self.wire)
            .map_err(|e| Error::new(ErrorKind::InvalidInput, e.to_string()))?;
        self.line.outgoing(&mut self.wire[..n - 1]);
        let sent = self.stream.write_all(&self.wire[..n]);
        self.dead |= sent.is_err();
        sent.map(|()| n)
    }

    /// The next whole frame that passes the checks, or `None` once
    /// `deadline` has passed or the link is gone.
    pub fn receive(&mut self, deadline: Instant) -> Option<Frame> {
        loop {
            while self.at < self.len {
                let b = self.line.incoming(self.buf[self.at]);
                self.at += 1;
                if let Some(f) = self.rx.push(b) {
                    return Some(f);
                }
            }
            let left = deadline.checked_duration_since(Instant::now())?;
            let timeout = Some(left.max(Duration::from_micros(1)));
            if self.dead || self.stream.set_read_timeout(timeout).is_err() {
                return None;
            }
            match self.stream.read(&mut self.buf) {
                Ok(0) | Err(_) if Instant::now() >= deadline => return None,
                Ok(0) => {
                    self.dead = true;
                    return None;
                }
                Ok(n) => {
                    self.at = 0;
                    self.len = n;
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                    ) => {}
                Err(_) => {
                    self.dead = true;
                    return None;
                }
            }
        }
    }

    /// The link is gone: the other end closed it, or a write failed.
    pub fn is_dead(&self) -> bool {
        self.dead
    }

    /// What the decoder counted of the frames received.
    pub fn counts(&self) -> Counts {
        self.rx.counts()
    }

    /// The line.
    pub fn line(&self) -> &L {
        &self.line
    }

    /// The line, to change how it acts from here on.
    pub fn line_mut(&mut self) -> &mut L {
        &mut self.line
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Flips the first byte of every frame out.
    struct FlipFirst(u64);
    impl Line for FlipFirst {
        fn outgoing(&mut self, wire: &mut [u8]) {
            wire[0] ^= 0x5a;
            self.0 += 1;
        }
    }

    #[test]
    fn a_damaged_frame_is_refused_and_a_closed_link_is_dead() {
        let (a, b) = UnixStream::pair().unwrap();
        let (mut host, mut board) = (HostLink::new(a, FlipFirst(0)), HostLink::new(b, Clean));
        host.send(Payload::Query).unwrap();
        let soon = || Instant::now() + Duration::from_millis(200);
        assert_eq!(board.receive(soon()), None);
        assert_eq!(board.counts().bad, 1, "{:?}", board.counts());
        assert_eq!(host.line().0, 1);
        drop(host);
        assert_eq!(board.receive(soon()), None);
        assert!(board.is_dead());
        assert!(board.send(Payload::Query).is_err());
    }
}
