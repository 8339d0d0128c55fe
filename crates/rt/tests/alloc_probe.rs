//! The allocation probe charges allocations to the section where they
//! happened, under the counting allocator; each probe counts its own
//! thread's allocations only.

use flexloop_rt::{AllocProbe, CountingAllocator};

#[global_allocator]
static A: CountingAllocator = CountingAllocator;

#[test]
fn charges_allocations_to_their_section_and_cycle() {
    let mut probe = AllocProbe::new(["quiet", "noisy"]);
    let mut keep = Vec::with_capacity(16);
    // Set-up that allocates is forgotten by restart.
    keep.push(vec![0u8; 8]);
    probe.restart();
    for cycle in 0..10u64 {
        let x = std::hint::black_box(cycle * 2);
        probe.mark(cycle, 0);
        if cycle >= 3 {
            keep.push(vec![x as u8; 16]);
        }
        probe.mark(cycle, 1);
    }
    let after_loop = probe;
    // An index past the sections is charged to the last one.
    keep.push(vec![1u8; 4]);
    probe.mark(10, 99);
    // Checked only now: collecting and comparing allocate too.
    assert_eq!(after_loop.total(), 7);
    let by: Vec<_> = after_loop.by_section().collect();
    assert_eq!(by, vec![("quiet", 0), ("noisy", 7)]);
    assert_eq!(after_loop.first(), Some((3, "noisy")));
    assert_eq!(probe.total(), 8);
    assert_eq!(keep.len(), 9);
}

#[test]
fn another_threads_allocations_are_not_charged() {
    use std::sync::{Arc, Barrier};
    // Everything that allocates on this thread happens before the probe:
    // the thread, its closure and the barriers.
    let (start, done) = (Arc::new(Barrier::new(2)), Arc::new(Barrier::new(2)));
    let (s, d) = (start.clone(), done.clone());
    let other = std::thread::spawn(move || {
        s.wait();
        let n = std::hint::black_box(vec![7u8; 64]).len();
        d.wait();
        n
    });
    let mut probe = AllocProbe::new(["loop"]);
    start.wait();
    done.wait();
    probe.mark(0, 0);
    let seen = probe;
    assert_eq!(other.join().unwrap(), 64);
    assert_eq!(seen.total(), 0);
    // The same probe does see this thread's own.
    let mut own = AllocProbe::new(["loop"]);
    let v = std::hint::black_box(vec![1u8; 8]);
    own.mark(0, 0);
    let counted = own.total();
    drop(v);
    assert_eq!(counted, 1);
}
