//! Real-time plumbing for the flexloop processes:
//! - [`PeriodicTimer`]: releases on an absolute grid with
//!   clock_nanosleep(TIMER_ABSTIME) on CLOCK_MONOTONIC, overruns skipping
//!   whole periods (counted) while keeping the phase; a [`Clock`] trait
//!   with a [`MockClock`] for tests;
//! - [`apply`]: mlockall, stack prefault, CPU pinning, SCHED_FIFO, each
//!   step reporting what it got and falling back where refused;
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

#![deny(missing_docs)]

mod clock;
mod hist;
mod setup;
mod timer;

pub use clock::{Clock, MockClock, MonotonicClock, monotonic_ns};
pub use hist::{LatencyHistogram, MAX_NS, Percentiles};
pub use setup::{Outcome, RtReport, RtRequest, apply};
pub use timer::{PeriodicTimer, Wakeup};

mod alloc_count;
pub use alloc_count::{AllocProbe, CountingAllocator, allocations};

mod stop;
pub use stop::{install_stop_handler, kill_self, request_stop, stop_requested};
