//! Where recorded messages go: the [`Sink`] every message passes through.
//! The MCAP file is one sink; a live view (Foxglove WebSocket) is meant to
//! be another, fed by the same calls ([`Tee`] sends each message to two).

use crate::channels::Channel;

/// One message on its way out: a channel, its sequence number on that
/// channel, its times (ns since the Unix epoch) and its JSON bytes.
#[derive(Debug, Clone, Copy)]
pub struct OutMessage<'a> {
    /// The channel it belongs to.
    pub channel: Channel,
    /// Per-channel sequence number, from 0, modulo 2^32 (it wraps to 0;
    /// readers take a wrap for the next number, not a gap); it runs on
    /// across the pieces of a split recording.
    pub sequence: u32,
    /// When it was recorded (the loop's own time stamp), ns since 1970.
    pub log_time: u64,
    /// When it was published, ns since 1970.
    pub publish_time: u64,
    /// The message, JSON matching the channel's schema.
    pub data: &'a [u8],
}

/// A destination for recorded messages. The recorder calls
/// [`Sink::message`] for every message it makes, in order, and
/// [`Sink::tick`] about every [`crate::FLUSH_EVERY_MS`] ms.
pub trait Sink {
    /// Takes one message. An error means this message did not reach the
    /// sink; the recorder counts it and goes on.
    fn message(&mut self, m: &OutMessage<'_>) -> anyhow::Result<()>;
    /// Makes what was taken so far durable (a closed MCAP chunk) or
    /// visible; called about every [`crate::FLUSH_EVERY_MS`] ms.
    fn tick(&mut self) -> anyhow::Result<()> {
        Ok(())
    }
    /// The end of the recording: close what is open. `notes` are the
    /// recorder's final counts (name, value), for the file's metadata.
    fn close(&mut self, notes: &[(&str, String)]) -> anyhow::Result<()> {
        let _ = notes;
        Ok(())
    }
}

/// Two sinks fed with the same messages (the file and a live view); an
/// error of either is reported, the other still gets the message.
#[derive(Debug)]
pub struct Tee<A, B>(pub A, pub B);

impl<A: Sink, B: Sink> Sink for Tee<A, B> {
    fn message(&mut self, m: &OutMessage<'_>) -> anyhow::Result<()> {
        let a = self.0.message(m);
        let b = self.1.message(m);
        a.and(b)
    }
    fn tick(&mut self) -> anyhow::Result<()> {
        let a = self.0.tick();
        let b = self.1.tick();
        a.and(b)
    }
    fn close(&mut self, notes: &[(&str, String)]) -> anyhow::Result<()> {
        let a = self.0.close(notes);
        let b = self.1.close(notes);
        a.and(b)
    }
}

impl<S: Sink + ?Sized> Sink for Box<S> {
    fn message(&mut self, m: &OutMessage<'_>) -> anyhow::Result<()> {
        (**self).message(m)
    }
    fn tick(&mut self) -> anyhow::Result<()> {
        (**self).tick()
    }
    fn close(&mut self, notes: &[(&str, String)]) -> anyhow::Result<()> {
        (**self).close(notes)
    }
}
