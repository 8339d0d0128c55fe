//! The plant process's writer thread: the loop hands each record to it
//! through a wait-free ring ([`rtrb`]), and it streams them to the run's
//! files ([`RecordStream`]). The loop never writes, allocates or waits
//! for it, except in lockstep (no deadline), where it waits for room so
//! that trajectory.csv loses nothing.

use crate::record_stream::{RecordStream, Streamed};
use anyhow::{Result, anyhow};
use flexloop_msgs::PeriodRecord;
use flexloop_node::RecordSink;
use std::thread::JoinHandle;
use std::time::Duration;

/// Records the ring holds: 4 s at 1 kHz, 5.5 MB allocated once, the same
/// for a run of any length.
pub const RING_RECORDS: usize = 4096;

/// The loop's end of the ring.
pub struct RingSink {
    tx: rtrb::Producer<PeriodRecord>,
    /// Wait for room instead of dropping (lockstep).
    wait: bool,
    /// Records dropped because the ring was full (the writer fell 4 s
    /// behind).
    pub lost: u64,
}

impl RecordSink for RingSink {
    fn take(&mut self, r: &PeriodRecord) {
        while self.tx.is_full() {
            if !self.wait {
                self.lost += 1;
                return;
            }
            // Lockstep: no deadline; let the writer drain.
            std::thread::yield_now();
        }
        // Cannot fail: there is room, and only this end pushes.
        let _ = self.tx.push(*r);
    }
}

/// The writer thread's handle.
pub struct Writer {
    handle: JoinHandle<Result<Streamed>>,
}

/// Starts the writer thread on `stream`; `wait` for a lockstep run.
pub fn start(stream: RecordStream, wait: bool) -> Result<(RingSink, Writer)> {
    let (mut tx, mut rx) = rtrb::RingBuffer::new(RING_RECORDS);
    // Every slot written once now, so that the process's memory is what
    // it will be from the first period on (and locked, under mlockall).
    while tx.push(PeriodRecord::default()).is_ok() {}
    while rx.pop().is_ok() {}
    let handle = std::thread::Builder::new()
        .name("flexloop-records".into())
        .spawn(move || drain(rx, stream))?;
    Ok((RingSink { tx, wait, lost: 0 }, Writer { handle }))
}

/// Takes records until the loop's end is dropped and the ring is empty. A
/// write error stops the writing, not the draining: the loop must never
/// find the ring full because a disk is.
fn drain(mut rx: rtrb::Consumer<PeriodRecord>, mut stream: RecordStream) -> Result<Streamed> {
    let mut failed: Option<anyhow::Error> = None;
    loop {
        match rx.pop() {
            Ok(r) => {
                if failed.is_none()
                    && let Err(e) = stream.push(&r)
                {
                    failed = Some(e);
                }
            }
            Err(_) if rx.is_abandoned() && rx.is_empty() => break,
            Err(_) => std::thread::sleep(Duration::from_millis(1)),
        }
    }
    match failed {
        Some(e) => Err(e),
        None => stream.finish(),
    }
}

impl Writer {
    /// Waits for the writer once the loop's end is dropped.
    pub fn finish(self, sink: RingSink) -> Result<(Streamed, u64)> {
        let lost = sink.lost;
        drop(sink);
        let streamed = self
            .handle
            .join()
            .map_err(|_| anyhow!("the record writer thread panicked"))??;
        Ok((streamed, lost))
    }
}
