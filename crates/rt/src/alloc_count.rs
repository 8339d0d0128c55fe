//! A global allocator that counts allocations, so a process can report how
//! many its real-time loop made (there should be none).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

static COUNT: AtomicU64 = AtomicU64::new(0);

/// Forwards to the system allocator and counts every allocation. Install
/// with `#[global_allocator] static A: CountingAllocator = CountingAllocator;`.
#[derive(Debug, Default, Clone, Copy)]
pub struct CountingAllocator;

/// Allocations made so far through [`CountingAllocator`] (0 if it is not
/// the global allocator).
pub fn allocations() -> u64 {
    COUNT.load(Ordering::Relaxed)
}

// SAFETY: every call forwards to the system allocator unchanged; the
// counter is a relaxed atomic add.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        COUNT.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as ours.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        COUNT.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as ours.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        COUNT.fetch_add(1, Ordering::Relaxed);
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
/// section. One relaxed atomic load per mark; the probe itself never
/// allocates. A loop that allocates then says where and when it first did.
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
            last: allocations(),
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
        let now = allocations();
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
