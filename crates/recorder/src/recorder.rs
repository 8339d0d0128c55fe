//! [`Recorder`]: turns what the loops published into channel messages for
//! a [`Sink`], and counts what it lost.

use crate::channels::Encoding;
use crate::channels::{self, Channel};
use crate::proto::Protobuf;
use crate::scene::{GeometryFactory, Scene};
use crate::sink::{OutMessage, Sink};
use crate::windows::{LatencyWindows, WINDOW_S};
use flexloop_ipc::Recorded;
use flexloop_msgs::{PeriodRecord, RunEvent, SOURCE_PLANT, TorqueCommand, event_kind};
use std::collections::{BTreeMap, VecDeque};
use std::sync::Arc;

use anyhow::{Result, anyhow};

/// Torques kept for matching with the plant's record of the same period.
const TORQUE_RING: usize = 256;

/// Torque sequence numbers remembered as read, newest first: four times
/// the subscribers' depth, so that a record read long after its torque
/// (the recorder drains a backlog of records after one of torques) finds
/// it read, not lost, once the ring has forgotten it. 2 KB of bits.
const TORQUE_WINDOW: u64 = 4 * flexloop_ipc::RECORDER_BUFFER as u64;

/// Periods whose torque the plant received and this recorder has not seen
/// yet, kept at most (beyond, the oldest is counted lost): the torque
/// buffer's depth and then some.
const AWAITED: usize = 8192;

/// The longest run configuration taken from the event pieces, bytes (a
/// run's is a few kB).
const CONFIG_LIMIT: usize = 1 << 20;

/// What the recorder counted.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Counts {
    /// Period records written.
    pub records: u64,
    /// Period records never received: gaps in their sequence numbers
    /// (the recorder fell behind by more than its buffer).
    pub records_lost: u64,
    /// Torques written.
    pub torques: u64,
    /// Gaps in the torques' sequence numbers: states the controller did
    /// not answer, and torques this recorder lost.
    pub torque_gaps: u64,
    /// Torques this recorder lost: periods whose record it read, which
    /// says the plant received their torque (a round trip was measured),
    /// and whose torque it never got. (Of a period whose record it lost
    /// too, it cannot tell.) With no record lost, `torque_gaps -
    /// torques_lost` is the states the controller did not answer.
    pub torques_lost: u64,
    /// Events written (configuration pieces included).
    pub events: u64,
    /// Events never received (gaps in each source's event numbers).
    pub events_lost: u64,
    /// Messages the sink refused (a write error, e.g. a full disk).
    pub messages_not_written: u64,
}

/// Turns received samples into messages for `S`.
#[derive(Debug)]
pub struct Recorder<S: Sink> {
    sink: S,
    /// Added to a CLOCK_MONOTONIC time to get ns since 1970.
    wall_offset: i128,
    counts: Counts,
    sequence: BTreeMap<Channel, u32>,
    next_record: Option<(u64, u64)>,
    next_torque: Option<(u64, u64)>,
    next_event: [Option<u64>; 3],
    torques: Vec<Option<TorqueCommand>>,
    /// (epoch, seq) of answered periods whose torque is still to come, in
    /// order.
    awaited: VecDeque<(u64, u64)>,
    /// Which of the newest torques were read.
    read: ReadWindow,
    config: [String; 3],
    first_error: Option<String>,
    scene: Option<Scene>,
    /// The run's minutes, from the records received.
    windows: LatencyWindows,
    /// The per-period channels' protobuf schemas, if they are written so.
    proto: Option<&'static Protobuf>,
}

impl<S: Sink> Recorder<S> {
    /// A recorder writing to `sink`.
    pub fn new(sink: S) -> Self {
        let wall = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as i128);
        Self {
            sink,
            wall_offset: wall - flexloop_ipc::monotonic_ns() as i128,
            counts: Counts::default(),
            sequence: BTreeMap::new(),
            next_record: None,
            next_torque: None,
            next_event: [None; 3],
            torques: vec![None; TORQUE_RING],
            awaited: VecDeque::new(),
            read: ReadWindow::new(),
            config: Default::default(),
            first_error: None,
            scene: None,
            windows: LatencyWindows::new(WINDOW_S),
            proto: None,
        }
    }

    /// Writes the per-period channels in `encoding` (JSON unless told).
    ///
    /// # Errors
    /// The protobuf schemas cannot be made (a bug a test guards).
    pub fn with_encoding(mut self, encoding: Encoding) -> Result<Self> {
        self.proto = match encoding {
            Encoding::Protobuf => Some(Protobuf::shared()?),
            Encoding::Json => None,
        };
        Ok(self)
    }

    /// Draws the arm for Foxglove's 3D panel as well, at most `rate_hz`
    /// times per second of log time, with the geometry `factory` makes of
    /// each plant's configuration (see [`crate::scene`]).
    ///
    /// # Errors
    /// A rate that is not finite and positive (at most 1 GHz).
    pub fn with_scene(mut self, factory: Arc<GeometryFactory>, rate_hz: f64) -> Result<Self> {
        let frame_ns = flexloop_live::period_ns(rate_hz)
            .ok_or_else(|| anyhow!("the scene's rate must be positive, got {rate_hz} Hz"))?;
        self.scene = Some(Scene::new(factory, frame_ns));
        Ok(self)
    }

    /// Why the run has no 3D scene, if the geometry could not be made of
    /// the plant's configuration.
    pub fn scene_error(&self) -> Option<&str> {
        self.scene.as_ref().and_then(Scene::error)
    }

    /// What was counted so far.
    pub fn counts(&self) -> &Counts {
        &self.counts
    }

    /// The first write error, if any.
    pub fn first_error(&self) -> Option<&str> {
        self.first_error.as_deref()
    }

    fn wall(&self, mono_ns: u64) -> u64 {
        (mono_ns as i128 + self.wall_offset).max(0) as u64
    }

    /// Sends one message to the sink, counting a refusal. Returns `true`
    /// for the first refusal (the caller says so once).
    fn emit(&mut self, channel: Channel, mono_ns: u64, data: &[u8]) -> bool {
        self.emit_wall(channel, self.wall(mono_ns), data)
    }

    /// [`Self::emit`] at a time already in ns since 1970.
    fn emit_wall(&mut self, channel: Channel, wall_ns: u64, data: &[u8]) -> bool {
        let seq = self.sequence.entry(channel).or_insert(0);
        let m = OutMessage {
            channel,
            sequence: *seq,
            log_time: wall_ns,
            publish_time: wall_ns,
            data,
        };
        *seq = seq.wrapping_add(1);
        match self.sink.message(&m) {
            Ok(()) => false,
            Err(e) => {
                self.counts.messages_not_written += 1;
                if self.first_error.is_none() {
                    self.first_error = Some(format!("{e:#}"));
                    return true;
                }
                false
            }
        }
    }

    /// Records one received sample; `true` if it met the first write error.
    pub fn handle(&mut self, r: Recorded) -> bool {
        match r {
            Recorded::Record(p) => self.record(&p),
            Recorded::Torque(t) => self.torque(&t),
            Recorded::Event(e) => self.event(&e),
        }
    }

    fn record(&mut self, r: &PeriodRecord) -> bool {
        if let Some((epoch, next)) = self.next_record
            && epoch == r.epoch
            && r.seq > next
        {
            self.counts.records_lost = self.counts.records_lost.saturating_add(r.seq - next);
        }
        self.next_record = Some((r.epoch, r.seq.saturating_add(1)));
        self.counts.records += 1;
        let slot = &self.torques[r.seq as usize % TORQUE_RING];
        let torque = slot.filter(|t| t.seq == r.seq && t.plant_epoch == r.epoch);
        if r.round_trip_ns != u64::MAX && torque.is_none() {
            // The plant got this period's torque; the recorder has not.
            let key = (r.epoch, r.seq);
            if self.read.has(r.epoch, r.seq) {
                // Read and written, long enough ago for the ring to have
                // dropped it: not lost, only not paired with its record.
            } else if self
                .next_torque
                // Torques come in order: one newer than this was read already.
                .is_some_and(|next| next > (r.epoch, r.seq.saturating_add(1)))
            {
                self.counts.torques_lost += 1;
            } else {
                self.awaited.push_back(key);
                if self.awaited.len() > AWAITED {
                    self.awaited.pop_front();
                    self.counts.torques_lost += 1;
                }
            }
        }
        let (state, lat) = match self.proto {
            Some(p) => (p.state(r), p.latency(r, torque.as_ref())),
            None => (
                channels::state_json(r),
                channels::latency_json(r, torque.as_ref()),
            ),
        };
        let a = self.emit(Channel::State, r.state_publish_ns, &state);
        let b = self.emit(Channel::Latency, r.state_publish_ns, &lat);
        let wall = self.wall(r.state_publish_ns);
        let scene = self.scene.as_mut().map(|s| s.record(r, wall));
        let c = self.emit_scene(scene.unwrap_or_default());
        // The window this record is the first after: written now.
        let d = match self.windows.add(r) {
            Some(row) => self.emit(
                Channel::Windows,
                r.state_publish_ns,
                &channels::window_json(&row),
            ),
            None => false,
        };
        a || b || c || d
    }

    fn emit_scene(&mut self, messages: Vec<crate::scene::SceneMessage>) -> bool {
        let mut first = false;
        for (channel, wall, data) in messages {
            first |= self.emit_wall(channel, wall, &data);
        }
        first
    }

    fn torque(&mut self, t: &TorqueCommand) -> bool {
        if let Some((epoch, next)) = self.next_torque
            && epoch == t.plant_epoch
            && t.seq > next
        {
            self.counts.torque_gaps = self.counts.torque_gaps.saturating_add(t.seq - next);
        }
        self.next_torque = Some((t.plant_epoch, t.seq.saturating_add(1)));
        self.counts.torques += 1;
        // Torques come in order: an awaited one older than this never will.
        let key = (t.plant_epoch, t.seq);
        while let Some(&front) = self.awaited.front() {
            if front > key {
                break;
            }
            self.awaited.pop_front();
            self.counts.torques_lost += u64::from(front < key);
        }
        self.torques[t.seq as usize % TORQUE_RING] = Some(*t);
        self.read.mark(t.plant_epoch, t.seq);
        let msg = match self.proto {
            Some(p) => p.torque(t),
            None => channels::torque_json(t),
        };
        self.emit(Channel::Torque, t.publish_ns, &msg)
    }

    fn event(&mut self, e: &RunEvent) -> bool {
        let src = (e.source as usize).min(2);
        if let Some(next) = self.next_event[src]
            && e.seq > next
        {
            self.counts.events_lost = self.counts.events_lost.saturating_add(e.seq - next);
        }
        self.next_event[src] = Some(e.seq.saturating_add(1));
        self.counts.events += 1;
        if e.kind == event_kind::CONFIG {
            // Pieces of one JSON document; complete once it parses. One
            // that never does is dropped at CONFIG_LIMIT (counted as an
            // event lost), so that a sender cannot grow it without end.
            if self.config[src].len() + e.text().len() > CONFIG_LIMIT {
                self.config[src].clear();
                self.counts.events_lost = self.counts.events_lost.saturating_add(1);
                return false;
            }
            self.config[src].push_str(e.text());
            if let Ok(config) = serde_json::from_str::<serde_json::Value>(&self.config[src]) {
                self.config[src].clear();
                let msg = channels::config_json(e.source, &config);
                let a = self.emit(Channel::Config, e.time_ns, &msg);
                // A plant's configuration is a new arm (and path) to draw.
                let wall = self.wall(e.time_ns);
                let scene = match &mut self.scene {
                    Some(s) if e.source == SOURCE_PLANT => s.configure(&config, wall),
                    _ => Vec::new(),
                };
                let b = self.emit_scene(scene);
                return a || b;
            }
            return false;
        }
        self.emit(Channel::Events, e.time_ns, &channels::event_json(e))
    }

    /// The recorder's counts as a message (about once a second).
    pub fn status(&mut self) -> bool {
        let c = &self.counts;
        let msg = serde_json::to_vec(&serde_json::json!({
            "records": c.records,
            "records_lost": c.records_lost,
            "torques": c.torques,
            "torque_gaps": c.torque_gaps,
            "torques_lost": c.torques_lost,
            "events": c.events,
            "events_lost": c.events_lost,
            "messages_not_written": c.messages_not_written,
            "write_error": self.first_error,
        }))
        .unwrap_or_default();
        self.emit(Channel::Recorder, flexloop_ipc::monotonic_ns(), &msg)
    }

    /// Makes what was written durable (closes the MCAP chunk).
    pub fn tick(&mut self) -> anyhow::Result<()> {
        self.sink.tick()
    }

    /// Writes the final status and closes the sink.
    pub fn close(mut self) -> (Counts, anyhow::Result<()>) {
        // Drained to the end: an awaited torque did not come.
        self.counts.torques_lost += self.awaited.len() as u64;
        self.awaited.clear();
        let scene = self.scene.as_mut().map(Scene::finish);
        self.emit_scene(scene.unwrap_or_default());
        if let Some(row) = self.windows.finish() {
            let msg = channels::window_json(&row);
            self.emit(Channel::Windows, flexloop_ipc::monotonic_ns(), &msg);
        }
        self.status();
        let c = self.counts.clone();
        let memory = flexloop_rt::process_memory();
        let kb = |v: Option<u64>| v.map_or_else(String::new, |v| v.to_string());
        let notes = [
            ("records", c.records.to_string()),
            ("records_lost", c.records_lost.to_string()),
            ("torques", c.torques.to_string()),
            ("torque_gaps", c.torque_gaps.to_string()),
            ("torques_lost", c.torques_lost.to_string()),
            ("events", c.events.to_string()),
            ("events_lost", c.events_lost.to_string()),
            ("messages_not_written", c.messages_not_written.to_string()),
            ("wall_offset_ns", self.wall(0).to_string()),
            // The recorder's own memory at its end (a long run's check
            // that it did not grow; summary.json's memory.recorder).
            ("rss_kb", kb(memory.rss_kb)),
            ("peak_rss_kb", kb(memory.peak_rss_kb)),
            ("anon_rss_kb", kb(memory.anon_rss_kb)),
        ];
        let r = self.sink.close(&notes);
        (c, r)
    }
}

/// The torque sequence numbers of one epoch read among the newest
/// [`TORQUE_WINDOW`], as bits.
#[derive(Debug)]
struct ReadWindow {
    epoch: u64,
    /// One past the newest sequence number marked.
    next: u64,
    bits: Vec<u64>,
}

impl ReadWindow {
    fn new() -> Self {
        Self {
            epoch: 0,
            next: 0,
            bits: vec![0; (TORQUE_WINDOW / 64) as usize],
        }
    }

    fn slot(seq: u64) -> (usize, u64) {
        let i = seq % TORQUE_WINDOW;
        ((i / 64) as usize, 1 << (i % 64))
    }

    fn mark(&mut self, epoch: u64, seq: u64) {
        if epoch != self.epoch {
            self.epoch = epoch;
            self.next = 0;
            self.bits.fill(0);
        }
        if seq >= self.next {
            // The numbers skipped were not read: forget what their slots
            // held from a window ago.
            if seq - self.next >= TORQUE_WINDOW {
                self.bits.fill(0);
            } else {
                for s in self.next..seq {
                    let (w, b) = Self::slot(s);
                    self.bits[w] &= !b;
                }
            }
            self.next = seq.saturating_add(1);
        } else if self.next - seq > TORQUE_WINDOW {
            return;
        }
        let (w, b) = Self::slot(seq);
        self.bits[w] |= b;
    }

    fn has(&self, epoch: u64, seq: u64) -> bool {
        let (w, b) = Self::slot(seq);
        epoch == self.epoch
            && seq < self.next
            && self.next - seq <= TORQUE_WINDOW
            && self.bits[w] & b != 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sink that takes everything.
    struct Null;
    impl Sink for Null {
        fn message(&mut self, _: &OutMessage<'_>) -> anyhow::Result<()> {
            Ok(())
        }
    }

    /// A sink that keeps the latency windows' messages where the test
    /// sees them, after the recorder's close too.
    #[derive(Default, Clone)]
    struct WindowsKept(std::rc::Rc<std::cell::RefCell<Vec<crate::windows::WindowRow>>>);
    impl Sink for WindowsKept {
        fn message(&mut self, m: &OutMessage<'_>) -> anyhow::Result<()> {
            if m.channel == Channel::Windows {
                self.0.borrow_mut().push(serde_json::from_slice(m.data)?);
            }
            Ok(())
        }
    }

    #[test]
    fn each_minute_of_records_is_one_window_message_as_it_ends_and_the_last_at_the_close() {
        let kept = WindowsKept::default();
        let mut rec = Recorder::new(kept.clone());
        // 130 s at 10 Hz, every tenth period missed.
        for seq in 0..1300u64 {
            rec.handle(Recorded::Record(PeriodRecord {
                seq,
                epoch: 1,
                t: seq as f64 * 0.1,
                wakeup_ns: 4_000,
                round_trip_ns: if seq % 10 == 0 { u64::MAX } else { 60_000 },
                missed: u32::from(seq % 10 == 0),
                ..PeriodRecord::default()
            }));
            // A minute's message comes with the first record after it.
            let written = kept.0.borrow().len();
            assert_eq!(written, usize::from(seq >= 600) + usize::from(seq >= 1200));
        }
        let _ = rec.close();
        let rows = kept.0.borrow();
        assert_eq!(rows.len(), 3, "the close writes the last minute, cut short");
        assert_eq!(
            (rows[0].window, rows[0].periods, rows[0].misses),
            (0, 600, 60)
        );
        assert_eq!((rows[1].t_start, rows[1].answered), (60.0, 540));
        assert!(
            (59.9..60.1).contains(&rows[1].round_trip_max_us),
            "{:?}",
            rows[1]
        );
        assert_eq!((rows[2].window, rows[2].periods), (2, 100));
    }

    fn record(seq: u64, answered: bool) -> Recorded {
        Recorded::Record(PeriodRecord {
            seq,
            epoch: 1,
            round_trip_ns: if answered { 50_000 } else { u64::MAX },
            ..PeriodRecord::default()
        })
    }

    fn torque(seq: u64) -> Recorded {
        Recorded::Torque(TorqueCommand {
            seq,
            plant_epoch: 1,
            ..TorqueCommand::default()
        })
    }

    fn counts(samples: &[Recorded]) -> Counts {
        let mut rec = Recorder::new(Null);
        for s in samples {
            rec.handle(*s);
        }
        rec.close().0
    }

    /// A torque the plant got but the recorder did not is lost, whichever
    /// of the record and the torques the recorder reads first; a state
    /// the controller did not answer is a gap, not a loss.
    #[test]
    fn lost_torques_are_told_from_unanswered_states() {
        // Torque before its record, record before its torque: nothing lost.
        let c = counts(&[torque(0), record(0, true), record(1, true), torque(1)]);
        assert_eq!((c.torques_lost, c.torque_gaps), (0, 0));
        // Period 1 unanswered (a miss): a gap, no loss.
        let c = counts(&[
            record(0, true),
            torque(0),
            record(1, false),
            record(2, true),
            torque(2),
        ]);
        assert_eq!((c.torques_lost, c.torque_gaps), (0, 1));
        // Torque 1 answered but never read, seen as a gap once torque 2
        // comes, before or after record 1.
        let c = counts(&[
            record(0, true),
            torque(0),
            record(1, true),
            torque(2),
            record(2, true),
        ]);
        assert_eq!((c.torques_lost, c.torque_gaps), (1, 1));
        let c = counts(&[
            record(0, true),
            torque(0),
            torque(2),
            record(1, true),
            record(2, true),
        ]);
        assert_eq!((c.torques_lost, c.torque_gaps), (1, 1));
        // The last torques never read: lost at the end.
        let c = counts(&[record(0, true), torque(0), record(1, true), record(2, true)]);
        assert_eq!((c.torques_lost, c.torque_gaps), (2, 0));
    }

    /// A recorder that reads its records far behind its torques (a backlog
    /// drained after the torques') loses none of them, and still counts
    /// the one torque it never read.
    #[test]
    fn records_read_long_after_their_torques_lose_nothing() {
        let n = 3 * TORQUE_RING as u64;
        let torques = (0..n).filter(|&k| k != 100).map(torque);
        let records = (0..n).map(|k| record(k, true));
        let c = counts(&torques.chain(records).collect::<Vec<_>>());
        assert_eq!((c.torques_lost, c.torque_gaps), (1, 1));
        assert_eq!((c.torques, c.records), (n - 1, n));
        // Beyond the window a torque is no longer known as read: lost.
        let n = TORQUE_WINDOW + 10;
        let c = counts(
            &(0..n)
                .map(torque)
                .chain([record(0, true)])
                .collect::<Vec<_>>(),
        );
        assert_eq!(c.torques_lost, 1);
    }

    #[test]
    fn the_read_window_forgets_skipped_numbers_and_other_epochs() {
        let mut w = ReadWindow::new();
        w.mark(1, 5);
        assert!(w.has(1, 5) && !w.has(1, 4) && !w.has(2, 5) && !w.has(1, 6));
        w.mark(1, 5 + TORQUE_WINDOW);
        assert!(!w.has(1, 5), "more than a window old");
        w.mark(1, 6 + TORQUE_WINDOW + 3);
        assert!(w.has(1, 5 + TORQUE_WINDOW) && !w.has(1, 6 + TORQUE_WINDOW));
        w.mark(2, 0);
        assert!(w.has(2, 0) && !w.has(1, 5 + TORQUE_WINDOW));
    }
}
