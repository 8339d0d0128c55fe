//! Real-time plumbing for the flexloop processes:
//! - [`PeriodicTimer`]: releases on an absolute grid with
//!   clock_nanosleep(TIMER_ABSTIME) on CLOCK_MONOTONIC, overruns skipping
//!   whole periods (counted) while keeping the phase, optionally waking
//!   early by a learned [`Lead`] and spinning to the release; a [`Clock`]
//!   trait with a [`MockClock`] for tests;
//! - [`QuantileTracker`]: a running quantile of heavy-tailed timings in
//!   two integers;
//! - [`apply`] / [`apply_scoped`]: mlockall, stack prefault, CPU
//!   pinning, SCHED_FIFO and the PM QoS CPU latency request, each step
//!   reporting what it got (refused steps fall back, with a warning that
//!   says how to grant them); [`RtRequest::realtime`] is the documented
//!   default (FIFO 80, mlockall, pinning, 0 µs), [`RtRequest::none`] asks
//!   for nothing;
//! - [`CpuLatencyRequest`]: `/dev/cpu_dma_latency` held open at a target
//!   (as cyclictest does), released on drop; [`read_cpu_latency_us`] reads
//!   back the kernel's effective value;
//! - [`LatencyHistogram`]: HdrHistograms with fixed bounds, saturating
//!   records and coordinated-omission correction, created before the loop;
//!   .hgrm text written after it.
//!
//! ```
//! use flexloop_rt::{LatencyHistogram, MockClock, PeriodicTimer};
//! let mut timer = PeriodicTimer::new(MockClock { now: 0, lateness: 2_000 }, 0, 1_000_000);
//! let mut wake = LatencyHistogram::new("plant_wakeup");
//! for _ in 0..10 {
//!     let w = timer.wait();
//!     wake.record_corrected(w.lateness_ns(), 1_000_000);
//! }
//! assert_eq!(wake.count(), 10);
//! assert!((wake.percentiles().p50 - 2.0).abs() < 0.01); // µs
//! ```
//!
//! Real-time setup for one loop, the CPU latency request held for as long
//! as `rt` lives (a refused step is a warning, never an error):
//!
//! ```no_run
//! use flexloop_rt::{RtRequest, apply_scoped};
//! let rt = apply_scoped(&RtRequest::realtime(Some(0)));
//! for w in rt.report.warnings() {
//!     eprintln!("warning: {w}");
//! }
//! // ... the loop ...
//! drop(rt); // releases /dev/cpu_dma_latency
//! ```

#![deny(missing_docs)]

mod clock;
mod cpu;
mod hist;
mod memory;
mod pm_qos;
mod quantile;
mod setup;
mod timer;

pub use clock::{Clock, MockClock, MonotonicClock, monotonic_ns};
pub use cpu::{CpuTime, cpu_time, steal_s, steal_since_ms, thread_cpu_time};
pub use hist::{LatencyHistogram, MAX_NS, Percentiles};
pub use memory::{ProcessMemory, process_memory};
pub use pm_qos::{
    CPU_DMA_LATENCY, CpuLatencyRequest, DEFAULT_CPU_LATENCY_US, read_cpu_latency_at,
    read_cpu_latency_us, release_cpu_latency,
};
pub use quantile::QuantileTracker;
pub use setup::{
    DEFAULT_FIFO_PRIORITY, DEFAULT_PREFAULT_STACK, Outcome, RtReport, RtRequest, RtSetup, apply,
    apply_scoped, default_loop_cpus, one_malloc_arena, release_free_heap,
};
pub use timer::{LEAD_PERCENT, LEAD_WARMUP, Lead, MAX_LEAD_NS, PeriodicTimer, Wakeup, max_lead_ns};

mod alloc_count;
pub use alloc_count::{AllocProbe, CountingAllocator, allocations, thread_allocations};

mod stop;
pub use stop::{install_stop_handler, kill_self, request_stop, stop_requested};
