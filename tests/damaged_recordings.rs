//! Damaged recordings through the readers: seeded mutations (byte flips,
//! truncations, inflated record lengths, zeroed and duplicated ranges) of
//! a real small recording, each read the way `flexloop report` reads it
//! (in-process, [`flexloop::report::analyse`]) and followed the way
//! `flexloop top` follows it; a few through the `flexloop report` binary.
//! Every outcome must be a result or a clean error: no panic, no abort,
//! no hang, and memory bounded by the file's size.
//!
//! A binary of its own: its allocator watches the reading thread.
//! `FLEXLOOP_FUZZ_CASES` raises the number of cases (docs/performance.md,
//! "Damaged recordings", for the corpus run).

#![allow(unsafe_code)]

use flexloop_ipc::Recorded;
use flexloop_msgs::{RunEvent, SOURCE_CONTROLLER, SOURCE_PLANT, TorqueCommand};
use flexloop_recorder::{Encoding, Follow, Keep, Pieces, Recorder, Split};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestRunner};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock, mpsc};
use std::time::Duration;

// ---- The allocator: bytes live on a watched thread, and their peak ----

thread_local! {
    static WATCHED: Cell<bool> = const { Cell::new(false) };
    static LIVE: Cell<usize> = const { Cell::new(0) };
    static PEAK: Cell<usize> = const { Cell::new(0) };
}

/// One allocation larger than this on a watched thread ends the process
/// with a message (a reader that believed a damaged length); the bound a
/// case is held to is tighter, and checked after it.
static LARGEST: AtomicUsize = AtomicUsize::new(usize::MAX);

struct Watching;

fn grew(n: usize) {
    let _ = WATCHED.try_with(|w| {
        if !w.get() {
            return;
        }
        if n > LARGEST.load(Ordering::Relaxed) {
            // Unwatched from here: saying where allocates.
            w.set(false);
            eprintln!(
                "damaged_recordings: the reader asked for one allocation of {n} B, more than the file allows, at\n{}",
                std::backtrace::Backtrace::force_capture()
            );
            std::process::abort();
        }
        let live = LIVE.with(|l| {
            l.set(l.get() + n);
            l.get()
        });
        PEAK.with(|p| p.set(p.get().max(live)));
    });
}

fn shrank(n: usize) {
    let _ = WATCHED.try_with(|w| {
        if w.get() {
            LIVE.with(|l| l.set(l.get().saturating_sub(n)));
        }
    });
}

// SAFETY: every call goes to the system allocator unchanged; only a
// thread's byte counts are kept beside it.
unsafe impl GlobalAlloc for Watching {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        grew(layout.size());
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        grew(layout.size());
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        shrank(layout.size());
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size > layout.size() {
            grew(new_size - layout.size());
        } else {
            shrank(layout.size() - new_size);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static A: Watching = Watching;

// ---- A real small recording ----

/// A scratch directory, removed on drop.
struct Dir(PathBuf);

impl Dir {
    fn new(tag: &str) -> Self {
        let d = std::env::temp_dir().join(format!("flexloop-damaged-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        Self(d)
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The configuration `flexloop run`'s processes announce, as the plant
/// does (src/process.rs), split into config events.
fn config_events(source: u32, seq: &mut u64, text: &str) -> Vec<RunEvent> {
    let mut out = Vec::new();
    let mut rest = text;
    while !rest.is_empty() {
        let mut e = RunEvent::new(source, flexloop_msgs::event_kind::CONFIG, 0, 0.0, 0.0);
        let n = e.set_text(rest);
        e.seq = *seq;
        *seq += 1;
        out.push(e);
        rest = &rest[n..];
    }
    out
}

/// A 0.5 s real-time-like run of paper-case1 recorded as the recorder
/// records one: the real plant's records (an offline run), with timing
/// figures and torques beside them, both processes' configurations, an
/// event, the 3D scene, chunks closed every 100 periods, the default
/// encoding (protobuf per-period channels), closed with its counts. The
/// plant announces `period_s` (the run's own unless told).
fn make_recording(path: &Path, period_s: Option<f64>) {
    let mut scenario = flexloop::scenario::Scenario::preset("paper-case1").unwrap();
    scenario.duration_s = 0.5;
    let cfg = scenario.to_config().unwrap();
    let samples = flexloop::sim::simulate(&cfg, &mut |_| {}).unwrap().samples;
    let meta = BTreeMap::from([("instance".to_owned(), "damaged".to_owned())]);
    let pieces = Pieces::create_in(
        path,
        &meta,
        Split::default(),
        Keep::default(),
        None,
        Encoding::default(),
    )
    .unwrap();
    let factory: Arc<flexloop_recorder::GeometryFactory> = Arc::new(flexloop::scene::geometry);
    let mut rec = Recorder::new(pieces)
        .with_encoding(Encoding::default())
        .unwrap()
        .with_scene(factory, 50.0)
        .unwrap();
    let (mut plant_seq, mut controller_seq) = (0, 0);
    for (source, role, seq) in [
        (SOURCE_CONTROLLER, "controller", &mut controller_seq),
        (SOURCE_PLANT, "plant", &mut plant_seq),
    ] {
        let text = serde_json::json!({
            "role": role,
            "case": scenario.name,
            "description": scenario.description,
            "rate_hz": scenario.rate_hz,
            "duration_s": scenario.duration_s,
            "period_s": period_s.unwrap_or(cfg.period),
            "cycles": cfg.cycles,
            "lockstep": false,
            "deadline_us": 800.0,
            "wake": "spin",
            "instance": "damaged",
            "scenario": scenario,
        })
        .to_string();
        for e in config_events(source, seq, &text) {
            rec.handle(Recorded::Event(e));
        }
    }
    let t0 = 1_000_000_000u64;
    for (k, r) in samples.iter().enumerate() {
        let k = k as u64;
        let publish = t0 + k * 1_000_000;
        let mut r = *r;
        r.epoch = 7;
        r.seq = k;
        r.release_ns = publish - 20_000;
        r.state_publish_ns = publish;
        r.wakeup_ns = 3_000 + (k * 7919) % 5_000;
        r.round_trip_ns = 40_000 + (k * 104_729) % 20_000;
        r.integration_ns = 15_000;
        let torque = TorqueCommand {
            seq: k,
            plant_epoch: 7,
            state_publish_ns: publish,
            receive_ns: publish + 8_000,
            computed_ns: publish + 20_000,
            publish_ns: publish + 25_000,
            torque: r.torque,
            stage: r.stage,
            flags: 0,
            ..TorqueCommand::default()
        };
        rec.handle(Recorded::Torque(torque));
        rec.handle(Recorded::Record(r));
        if k == 250 {
            let mut e = RunEvent::new(
                SOURCE_PLANT,
                flexloop_msgs::event_kind::DEADLINE_MISS,
                k,
                r.t,
                1.0,
            );
            e.seq = plant_seq;
            e.time_ns = publish;
            rec.handle(Recorded::Event(e));
        }
        if k % 100 == 99 {
            rec.tick().unwrap();
        }
    }
    rec.status();
    let (_, closed) = rec.close();
    closed.unwrap();
}

/// The recording, made once, as bytes.
fn recording() -> &'static [u8] {
    static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
    BYTES.get_or_init(|| {
        let d = Dir::new("original");
        let path = d.0.join("run.mcap");
        make_recording(&path, None);
        std::fs::read(&path).unwrap()
    })
}

// ---- Mutations ----

/// Where the top-level records of an MCAP file are: (offset of the
/// opcode, length field's value).
fn records(bytes: &[u8]) -> Vec<(usize, u64)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap());
        out.push((at, len));
        match (at as u64 + 9).checked_add(len) {
            Some(next) if next <= bytes.len() as u64 => at = next as usize,
            _ => break,
        }
    }
    out
}

/// One damage done to a file.
#[derive(Debug, Clone)]
enum Mutation {
    /// One bit flipped.
    Flip(prop::sample::Index, u8),
    /// Cut to a fraction of its length.
    Truncate(prop::sample::Index),
    /// A top-level record's length (or, for a chunk, its uncompressed or
    /// compressed size) overwritten with a large value.
    Inflate(prop::sample::Index, u8, u64),
    /// A range zeroed.
    Zero(prop::sample::Index, usize),
    /// A range copied in at another place.
    Duplicate(prop::sample::Index, prop::sample::Index, usize),
    /// A chunk's content changed (what its CRC would catch, unless it is
    /// made right: a hostile file), compressed again.
    InChunk(prop::sample::Index, Inner, bool),
}

/// What is changed inside a chunk.
#[derive(Debug, Clone)]
enum Inner {
    /// One bit of its records flipped.
    Flip(prop::sample::Index, u8),
    /// One record's length overwritten.
    Inflate(prop::sample::Index, u64),
    /// A u32 inside one record (its number, modulo the records there)
    /// overwritten, `offset` bytes into its fields (a schema's name length
    /// at 2, a channel's topic length at 4).
    Length32(usize, u8, u32),
}

fn huge() -> impl Strategy<Value = u64> {
    prop_oneof![
        Just(u64::MAX),
        Just(1 << 62),
        Just(378_020_893_722_411_257),
        Just(60 << 20),
        Just(1 << 32),
        1u64..(8 << 20),
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        3 => (any::<prop::sample::Index>(), 0u8..8).prop_map(|(i, b)| Mutation::Flip(i, b)),
        1 => any::<prop::sample::Index>().prop_map(Mutation::Truncate),
        3 => (any::<prop::sample::Index>(), 0u8..3, huge())
            .prop_map(|(i, f, v)| Mutation::Inflate(i, f, v)),
        1 => (any::<prop::sample::Index>(), 1usize..4096).prop_map(|(i, n)| Mutation::Zero(i, n)),
        1 => (any::<prop::sample::Index>(), any::<prop::sample::Index>(), 1usize..4096)
            .prop_map(|(a, b, n)| Mutation::Duplicate(a, b, n)),
        3 => (any::<prop::sample::Index>(), inner(), any::<bool>())
            .prop_map(|(i, what, crc)| Mutation::InChunk(i, what, crc)),
    ]
}

fn inner() -> impl Strategy<Value = Inner> {
    prop_oneof![
        (any::<prop::sample::Index>(), 0u8..8).prop_map(|(i, b)| Inner::Flip(i, b)),
        (any::<prop::sample::Index>(), huge()).prop_map(|(i, v)| Inner::Inflate(i, v)),
        (any::<usize>(), 0u8..16, any::<u32>()).prop_map(|(i, at, v)| Inner::Length32(i, at, v)),
    ]
}

/// `what` done to the records of the chunk at `at` (a top-level record
/// of opcode 0x06), compressed again with the CRC made right (`crc`) or
/// zeroed (not checked).
fn change_chunk(bytes: &mut Vec<u8>, at: usize, what: &Inner, crc: bool) -> Option<()> {
    let body = at + 9;
    let len = u64::from_le_bytes(bytes.get(at + 1..body)?.try_into().ok()?) as usize;
    let rec = bytes.get(body..body.checked_add(len)?)?;
    let name_len = u32::from_le_bytes(rec.get(28..32)?.try_into().ok()?) as usize;
    let name = rec.get(32..32 + name_len)?.to_vec();
    let data = rec.get(32 + name_len + 8..)?;
    let mut records = match name.as_slice() {
        b"zstd" => zstd::bulk::decompress(data, 16 << 20).ok()?,
        _ => data.to_vec(),
    };
    match what {
        Inner::Flip(i, bit) if !records.is_empty() => {
            let k = i.index(records.len());
            records[k] ^= 1 << bit;
        }
        Inner::Inflate(i, value) => {
            let recs = inner_records(&records);
            if recs.is_empty() {
                return None;
            }
            let k = recs[i.index(recs.len())];
            records[k + 1..k + 9].copy_from_slice(&value.to_le_bytes());
        }
        Inner::Length32(i, offset, value) => {
            let recs = inner_records(&records);
            let k = recs.get(i % recs.len().max(1))? + 9 + usize::from(*offset);
            records
                .get_mut(k..k + 4)?
                .copy_from_slice(&value.to_le_bytes());
        }
        Inner::Flip(..) => return None,
    }
    let compressed = match name.as_slice() {
        b"zstd" => zstd::bulk::compress(&records, 1).ok()?,
        _ => records.clone(),
    };
    let mut new = rec[..16].to_vec();
    new.extend_from_slice(&(records.len() as u64).to_le_bytes());
    let sum = if crc { crc32fast::hash(&records) } else { 0 };
    new.extend_from_slice(&sum.to_le_bytes());
    new.extend_from_slice(&(name_len as u32).to_le_bytes());
    new.extend_from_slice(&name);
    new.extend_from_slice(&(compressed.len() as u64).to_le_bytes());
    new.extend_from_slice(&compressed);
    let mut whole = vec![0x06];
    whole.extend_from_slice(&(new.len() as u64).to_le_bytes());
    whole.extend_from_slice(&new);
    bytes.splice(at..body + len, whole);
    Some(())
}

/// Where the records of a chunk's content begin.
fn inner_records(records: &[u8]) -> Vec<usize> {
    let mut out = Vec::new();
    let mut at = 0;
    while at + 9 <= records.len() {
        out.push(at);
        let len = u64::from_le_bytes(records[at + 1..at + 9].try_into().unwrap());
        match (at as u64 + 9).checked_add(len) {
            Some(next) if next <= records.len() as u64 => at = next as usize,
            _ => break,
        }
    }
    out
}

fn apply(bytes: &mut Vec<u8>, m: &Mutation) {
    if bytes.is_empty() {
        return;
    }
    match m {
        Mutation::Flip(i, bit) => {
            let at = i.index(bytes.len());
            bytes[at] ^= 1 << bit;
        }
        Mutation::Truncate(i) => bytes.truncate(i.index(bytes.len())),
        Mutation::Inflate(i, field, value) => {
            let recs = records(bytes);
            if recs.is_empty() {
                return;
            }
            let (at, _) = recs[i.index(recs.len())];
            // The record's length, or a chunk's uncompressed size (after
            // its start and end times) or compressed size (after its CRC
            // and compression name).
            let chunk = bytes[at] == 0x06;
            let field_at = match (chunk, field) {
                (true, 1) => at + 9 + 16,
                (true, 2) => {
                    let name_len = bytes
                        .get(at + 9 + 28..at + 9 + 32)
                        .map_or(0, |b| u32::from_le_bytes(b.try_into().unwrap()) as usize);
                    at + 9 + 32 + name_len
                }
                _ => at + 1,
            };
            if let Some(b) = bytes.get_mut(field_at..field_at + 8) {
                b.copy_from_slice(&value.to_le_bytes());
            }
        }
        Mutation::Zero(i, n) => {
            let at = i.index(bytes.len());
            let end = (at + n).min(bytes.len());
            bytes[at..end].fill(0);
        }
        Mutation::Duplicate(from, to, n) => {
            let from = from.index(bytes.len());
            let n = (*n).min(bytes.len() - from);
            let to = to.index(bytes.len());
            let piece = bytes[from..from + n].to_vec();
            bytes.splice(to..to, piece);
        }
        Mutation::InChunk(i, what, crc) => {
            let chunks: Vec<usize> = records(bytes)
                .into_iter()
                .filter(|(at, _)| bytes[*at] == 0x06)
                .map(|(at, _)| at)
                .collect();
            if !chunks.is_empty() {
                let _ = change_chunk(bytes, chunks[i.index(chunks.len())], what, *crc);
            }
        }
    }
}

// ---- Reading a case ----

/// What a reader made of a file.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
enum Outcome {
    /// Read to its end: the recorder closed it.
    Whole,
    /// Read up to where it ends, unclosed (a cut like a kill's).
    Unfinished,
    /// Read up to its damage, reported from what came before; the kind
    /// of damage.
    ReadUpToDamage(&'static str),
    /// Refused with an error: the exit code `flexloop report` gives it,
    /// and the kind.
    Refused(u8, &'static str),
}

/// A short name for what a reader said of a damaged file (for the
/// outcome counts).
fn kind(message: &str) -> &'static str {
    let kinds = [
        ("CRC", "bad CRC"),
        ("past the file's end", "a record past the file's end"),
        (
            "more than a file of this size holds",
            "a record longer than the file allows",
        ),
        ("not an MCAP file", "not MCAP"),
        ("no state messages", "no state message"),
        ("misses periods", "periods missing"),
        ("period_s", "a period no run can have"),
        ("before its channel record", "a message before its channel"),
        ("decompress", "chunk does not decompress"),
        ("magic", "bad magic"),
    ];
    kinds
        .iter()
        .find(|(key, _)| message.contains(key))
        .map_or("other", |(_, name)| name)
}

/// `flexloop report`'s reading of `path` in-process (without the
/// figures), on a thread of its own, watched: its outcome and the peak of
/// the bytes it allocated. A panic is an `Err`; a hang fails the test.
fn report_of(path: &Path, out: &Path) -> Result<(Outcome, usize), String> {
    let (path, out) = (path.to_owned(), out.to_owned());
    let (tx, rx) = mpsc::channel();
    let reading = std::thread::spawn(move || {
        WATCHED.with(|w| w.set(true));
        let made = flexloop_recorder::Reader::open(&path)
            .map_err(flexloop::BadInput::wrap)
            .and_then(|reader| {
                let o = flexloop::report::Output {
                    dir: &out,
                    keep_hgrms: false,
                    plots: false,
                };
                flexloop::report::analyse(reader, &path, &o)
            });
        let outcome = match &made {
            Ok(r) if r.info.damaged.is_some() => {
                Outcome::ReadUpToDamage(kind(&r.info.damaged.as_ref().unwrap().why))
            }
            Ok(r) if r.info.finished => Outcome::Whole,
            Ok(_) => Outcome::Unfinished,
            Err(e) => {
                let line = format!("{e:#}");
                assert!(
                    !line.contains('\n'),
                    "an error of more than one line: {line}"
                );
                assert!(!line.contains('\x1b'), "an error with an escape: {line:?}");
                Outcome::Refused(flexloop::exit_code(e), kind(&line))
            }
        };
        drop(made);
        WATCHED.with(|w| w.set(false));
        let _ = tx.send((outcome, PEAK.with(Cell::get)));
    });
    match rx.recv_timeout(Duration::from_secs(120)) {
        Ok(r) => {
            reading
                .join()
                .map_err(|_| "the reader panicked".to_owned())?;
            Ok(r)
        }
        Err(mpsc::RecvTimeoutError::Disconnected) => Err(match reading.join() {
            Err(p) => format!(
                "the reader panicked: {}",
                p.downcast_ref::<String>()
                    .map(String::as_str)
                    .or_else(|| p.downcast_ref::<&str>().copied())
                    .unwrap_or("?")
            ),
            Ok(()) => "the reader stopped without an answer".into(),
        }),
        Err(mpsc::RecvTimeoutError::Timeout) => Err("no answer in 120 s: a hang".into()),
    }
}

/// `flexloop top`'s following of `path` (polled until it has nothing
/// more, as a file no longer written), its view drawn: a result or an
/// error, and no control character in the view.
fn top_of(path: &Path) -> Result<(), String> {
    let path = path.to_owned();
    let following = std::thread::spawn(move || {
        let mut top = flexloop::top::Top::default();
        if let Ok(mut f) = Follow::open(&path) {
            for _ in 0..3 {
                match f.poll(|m| top.take(&m)) {
                    Ok(_) if !f.ended() => continue,
                    _ => break,
                }
            }
        }
        let table = top.table();
        assert!(
            !table.chars().any(|c| c.is_control() && c != '\n'),
            "a control character in top's view: {table:?}"
        );
    });
    following.join().map_err(|_| "top panicked".to_owned())
}

/// Outcomes counted over a run of cases (printed for docs/performance.md).
static OUTCOMES: Mutex<BTreeMap<Outcome, u64>> = Mutex::new(BTreeMap::new());

/// The cases' seed: fixed, so that a run repeats; `FLEXLOOP_FUZZ_SEED`
/// draws others.
fn seed() -> u64 {
    std::env::var("FLEXLOOP_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(23)
}

fn cases() -> u32 {
    std::env::var("FLEXLOOP_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200)
}

/// The bound of a case's memory: what the undamaged file takes, and
/// twice the longest record read from a file of its size (a chunk
/// buffered and decompressed): its size, or 4 MiB for a small file.
fn memory_bound(intact_peak: usize, file_len: usize) -> usize {
    intact_peak + 2 * file_len.max(4 << 20)
}

#[test]
fn every_damaged_copy_is_read_or_refused_cleanly_in_bounded_memory() {
    let original = recording();
    let d = Dir::new("cases");
    let out = d.0.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let intact = d.0.join("intact.mcap");
    std::fs::write(&intact, original).unwrap();
    let (outcome, intact_peak) = report_of(&intact, &out).unwrap();
    assert_eq!(outcome, Outcome::Whole);
    LARGEST.store(2 * original.len().max(4 << 20), Ordering::Relaxed);
    let path = d.0.join("run.mcap");
    let config = Config {
        cases: cases(),
        rng_seed: RngSeed::Fixed(seed()),
        max_shrink_iters: 32,
        failure_persistence: None,
        ..Config::default()
    };
    let mut runner = TestRunner::new(config);
    let result = runner.run(&prop::collection::vec(mutation(), 1..4), |ms| {
        let mut bytes = original.to_vec();
        for m in &ms {
            apply(&mut bytes, m);
        }
        std::fs::write(&path, &bytes).unwrap();
        let (outcome, peak) = report_of(&path, &out).map_err(TestCaseError::fail)?;
        prop_assert!(
            peak <= memory_bound(intact_peak, bytes.len()),
            "{outcome:?} peaked at {peak} B for a file of {} B (the intact one: {intact_peak} B)",
            bytes.len()
        );
        top_of(&path).map_err(TestCaseError::fail)?;
        *OUTCOMES.lock().unwrap().entry(outcome).or_default() += 1;
        Ok(())
    });
    eprintln!(
        "{} cases (seed {}) of a {} B recording:",
        cases(),
        seed(),
        original.len()
    );
    for (outcome, n) in OUTCOMES.lock().unwrap().iter() {
        eprintln!("  {n:>6} {outcome:?}");
    }
    result.unwrap();
}

/// A plant configuration whose `period_s` no run can have (1 ns: the
/// coordinated-omission correction would record each wake-up's lateness
/// once per nanosecond in it) is refused as damage, not looped on.
#[test]
fn a_crafted_period_is_refused_not_looped_on() {
    let d = Dir::new("period");
    let path = d.0.join("run.mcap");
    make_recording(&path, Some(1e-9));
    let out = d.0.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let r = report_of(&path, &out).unwrap();
    assert_eq!(r.0, Outcome::Refused(1, "a period no run can have"));
    let r = report(&path, &out);
    assert_eq!(r.code, Some(1), "{}", r.stderr);
    assert!(r.stderr.contains("period_s"), "{}", r.stderr);
}

/// What `flexloop report` did: its exit code (`None`: killed by a
/// signal) and what it wrote on stderr.
struct Ran {
    code: Option<i32>,
    stderr: String,
}

/// `flexloop report PATH --out OUT --no-plots`, given 120 s to answer
/// (a hang fails).
fn report(path: &Path, out: &Path) -> Ran {
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_flexloop"))
        .arg("report")
        .arg(path)
        .arg("--out")
        .arg(out)
        .arg("--no-plots")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            panic!("flexloop report {} gave no answer in 120 s", path.display());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let o = child.wait_with_output().unwrap();
    Ran {
        code: o.status.code(),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
    }
}

/// Damaged copies through the `flexloop report` binary: exit 2 for a
/// file that is no recording, 1 for a damaged one (its outputs written
/// from what came before the damage, and where it stopped said on one
/// line), 0 for one cut off as by a kill; never a signal.
#[test]
fn the_report_binary_exits_1_for_damage_and_2_for_no_recording() {
    let original = recording();
    let d = Dir::new("binary");
    let chunks: Vec<usize> = records(original)
        .into_iter()
        .filter(|(at, _)| original[*at] == 0x06)
        .map(|(at, _)| at)
        .collect();
    assert!(chunks.len() >= 4, "{} chunks", chunks.len());
    let middle = chunks[chunks.len() / 2];
    let mut inflated = original.to_vec();
    inflated[middle + 1..middle + 9].copy_from_slice(&378_020_893_722_411_257u64.to_le_bytes());
    // The chunk's CRC (after its start and end times and its size) off
    // by one bit: its content no longer matches it.
    let mut bad_crc = original.to_vec();
    bad_crc[middle + 9 + 24] ^= 1;
    let mut zeroed = original.to_vec();
    zeroed[middle..middle + 300].fill(0);
    let cases: [(&str, Vec<u8>, i32); 6] = [
        ("text", b"not a recording at all\n".to_vec(), 2),
        ("empty", Vec::new(), 2),
        ("cut", original[..original.len() / 2].to_vec(), 0),
        ("inflated", inflated, 1),
        ("bad-crc", bad_crc, 1),
        ("zeroed", zeroed, 1),
    ];
    for (name, bytes, want) in cases {
        let path = d.0.join(format!("{name}.mcap"));
        std::fs::write(&path, &bytes).unwrap();
        let out = d.0.join(format!("out-{name}"));
        std::fs::create_dir_all(&out).unwrap();
        let r = report(&path, &out);
        assert_eq!(r.code, Some(want), "{name}: {}", r.stderr);
        assert!(!r.stderr.contains('\x1b'), "{name}: {:?}", r.stderr);
        if want != 0 {
            assert_eq!(r.stderr.lines().count(), 1, "{name}: {}", r.stderr);
        }
        if want == 1 {
            assert!(r.stderr.contains("damaged at byte"), "{name}: {}", r.stderr);
            assert!(
                r.stderr.contains("read up to period"),
                "{name}: {}",
                r.stderr
            );
            // Reported from what came before the damage.
            let summary: serde_json::Value =
                serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
            let cycles = summary["cycles"].as_u64().unwrap();
            assert!((1..500).contains(&cycles), "{name}: {cycles} periods");
        }
    }
}

/// The fuzzing's find: a channel record (in a chunk whose CRC is made
/// right) whose topic claims 2 GiB. The `mcap` crate's parser reserved
/// that much before finding the record too short; the reader now checks
/// a record's lengths against it first: damage, no allocation.
#[test]
fn a_topic_claiming_2_gib_is_damage_not_an_allocation() {
    let original = recording();
    LARGEST.store(2 * original.len().max(4 << 20), Ordering::Relaxed);
    let chunk = records(original)
        .into_iter()
        .find(|(at, _)| original[*at] == 0x06)
        .unwrap()
        .0;
    // The first chunk's first channel record.
    let body = &original[chunk + 9..];
    let name_len = u32::from_le_bytes(body[28..32].try_into().unwrap()) as usize;
    let compressed_len =
        u64::from_le_bytes(body[32 + name_len..40 + name_len].try_into().unwrap()) as usize;
    let content =
        zstd::bulk::decompress(&body[40 + name_len..][..compressed_len], 16 << 20).unwrap();
    let starts = inner_records(&content);
    let channel = starts.iter().position(|&k| content[k] == 0x04).unwrap();
    let what = Inner::Length32(channel, 4, 1 << 31);
    let mut bytes = original.to_vec();
    change_chunk(&mut bytes, chunk, &what, true).unwrap();
    let d = Dir::new("topic");
    let path = d.0.join("run.mcap");
    std::fs::write(&path, &bytes).unwrap();
    let out = d.0.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let (outcome, _) = report_of(&path, &out).unwrap();
    assert!(
        matches!(outcome, Outcome::Refused(1, _) | Outcome::ReadUpToDamage(_)),
        "{outcome:?}"
    );
}
