//! The reader's memory does not grow with the recording: the peak of the
//! bytes allocated while reading a file ten times longer is the same
//! within a chunk's worth. A binary of its own: its allocator counts
//! every thread, so nothing else may run beside it.

use flexloop_recorder::{Channel, Keep, OutMessage, Pieces, Reader, Sink, Split};
use std::alloc::{GlobalAlloc, Layout, System};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

fn grew(n: usize) {
    let live = LIVE.fetch_add(n, Ordering::Relaxed) + n;
    PEAK.fetch_max(live, Ordering::Relaxed);
}

// SAFETY: every call is passed on to the system allocator unchanged; only
// the byte counts are added.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        grew(layout.size());
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size > layout.size() {
            grew(new_size - layout.size());
        } else {
            LIVE.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static A: Counting = Counting;

/// A recording of `n` state messages of about 200 bytes, little of
/// which compresses.
fn write(out: &Path, n: u64) {
    let mut p = Pieces::create(
        out,
        &BTreeMap::new(),
        Split::default(),
        Keep::default(),
        None,
    )
    .unwrap();
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    for k in 0..n {
        let mut noise = String::new();
        for _ in 0..10 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            noise.push_str(&format!("{x:016x}"));
        }
        let data = format!(r#"{{"seq":{k},"noise":"{noise}"}}"#);
        p.message(&OutMessage {
            channel: Channel::State,
            sequence: k as u32,
            log_time: k * 1_000_000,
            publish_time: k * 1_000_000,
            data: data.as_bytes(),
        })
        .unwrap();
        if k % 500 == 499 {
            p.tick().unwrap();
        }
    }
    p.close(&[]).unwrap();
}

/// Reads `path` whole; the peak of the bytes allocated meanwhile, above
/// what was allocated before, and the messages read.
fn peak_reading(path: &Path) -> (usize, u64) {
    let before = LIVE.load(Ordering::Relaxed);
    PEAK.store(before, Ordering::Relaxed);
    let mut n = 0;
    let mut bytes = 0;
    for m in Reader::open(path).unwrap() {
        let m = m.unwrap();
        n += 1;
        bytes += m.data.len();
    }
    assert!(bytes > 0);
    (PEAK.load(Ordering::Relaxed) - before, n)
}

#[test]
fn reading_a_recording_ten_times_longer_takes_no_more_memory() {
    let dir = std::env::temp_dir().join(format!("flexloop-bounded-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (short, long) = (dir.join("short.mcap"), dir.join("long.mcap"));
    write(&short, 5_000);
    write(&long, 50_000);
    let long_bytes = std::fs::metadata(&long).unwrap().len();
    let (a, na) = peak_reading(&short);
    let (b, nb) = peak_reading(&long);
    std::fs::remove_dir_all(&dir).unwrap();
    eprintln!("peak reading: {a} B ({na} messages), {b} B ({nb} messages, {long_bytes} B)");
    assert_eq!((na, nb), (5_000, 50_000));
    assert!(long_bytes > 4 << 20, "{long_bytes} B");
    // Holding the file, or its messages, would add megabytes.
    assert!(
        b < a + (512 << 10),
        "reading {long_bytes} B peaked at {b} B, against {a} B for a tenth of it"
    );
    assert!(b < 8 << 20, "{b} B");
}
