//! A global allocator that counts allocations, so a process can report how
//! many its real-time loop made (there should be none). It counts for the
//! whole process and for each thread: a loop's [`AllocProbe`] reads its
//! own thread's count, so two loops in one process (a test) do not charge
//! each other's allocations.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

static COUNT: AtomicU64 = AtomicU64::new(0);

thread_local! {
    // Const-initialised and without a destructor: reading or bumping it
    // allocates nothing, so the allocator may use it.
    static THREAD_COUNT: Cell<u64> = const { Cell::new(0) };
}

fn count_one() {
    COUNT.fetch_add(1, Ordering::Relaxed);
    // A thread being torn down has no slot any more: not counted there.
    let _ = THREAD_COUNT.try_with(|c| c.set(c.get() + 1));
}

/// Forwards to the system allocator and counts every allocation. Install
/// with `#[global_allocator] static A: CountingAllocator = CountingAllocator;`.
#[derive(Debug, Default, Clone, Copy)]
pub struct CountingAllocator;

/// Allocations made so far through [`CountingAllocator`] (0 if it is not
/// the global allocator).
pub fn allocations() -> u64 {
    COUNT.load(Ordering::Relaxed)
}

/// Allocations the calling thread has made so far through
/// [`CountingAllocator`].
pub fn thread_allocations() -> u64 {
    THREAD_COUNT.try_with(Cell::get).unwrap_or(0)
}

// SAFETY: every call forwards to the system allocator unchanged; the
// counter is a relaxed atomic add.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_one();
        // SAFETY: same contract as ours.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count_one();
        // SAFETY: same contract as ours.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_one();
        // SAFETY: same contract as ours.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as ours.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Where in a loop body allocations happened: the loop calls
/// [`AllocProbe::mark`] after each of its sections, and the probe charges
/// whatever the counting allocator counted since the previous mark to that
/// section. It counts the calling thread's allocations (one thread-local
/// read per mark) and itself never allocates. A loop that allocates then
/// says where and when it first did.
#[derive(Debug, Clone, Copy)]
pub struct AllocProbe<const S: usize> {
    names: [&'static str; S],
    counts: [u64; S],
    last: u64,
    first: Option<(u64, &'static str)>,
}

impl<const S: usize> AllocProbe<S> {
    /// A probe over sections `names`, counting from now.
    pub fn new(names: [&'static str; S]) -> Self {
        Self {
            names,
            counts: [0; S],
            last: thread_allocations(),
            first: None,
        }
    }

    /// Forgets everything counted so far (the end of a set-up period).
    pub fn restart(&mut self) {
        *self = Self::new(self.names);
    }

    /// Charges the allocations since the previous mark to `section` of
    /// `cycle`. An index past the sections is charged to the last one.
    pub fn mark(&mut self, cycle: u64, section: usize) {
        let now = thread_allocations();
        let d = now.wrapping_sub(self.last);
        self.last = now;
        let i = section.min(S.saturating_sub(1));
        if let (true, Some(c), Some(name)) = (d > 0, self.counts.get_mut(i), self.names.get(i)) {
            *c += d;
            self.first.get_or_insert((cycle, *name));
        }
    }

    /// Allocations charged to the sections so far.
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// (section name, allocations) for each section.
    pub fn by_section(&self) -> impl Iterator<Item = (&'static str, u64)> + '_ {
        self.names.iter().copied().zip(self.counts.iter().copied())
    }

    /// The cycle and section name of the first allocation charged.
    pub fn first(&self) -> Option<(u64, &'static str)> {
        self.first
    }
}
