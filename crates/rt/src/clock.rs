//! Time for the periodic loops: a clock trait with the real CLOCK_MONOTONIC
//! and a mock that tests advance by hand.

/// A monotonic clock in nanoseconds that can sleep until an absolute time.
pub trait Clock {
    /// Now, ns.
    fn now_ns(&self) -> u64;
    /// Sleeps until the absolute time `t_ns` (returns at once if it passed).
    fn sleep_until(&mut self, t_ns: u64);
    /// Polls the clock until `t_ns`, never sleeping: for the last µs
    /// before a release, where a sleep would wake late.
    fn spin_until(&mut self, t_ns: u64) {
        while self.now_ns() < t_ns {
            core::hint::spin_loop();
        }
    }
}

/// CLOCK_MONOTONIC with clock_nanosleep(TIMER_ABSTIME): sleeping to an
/// absolute time keeps the phase grid whatever the wake-up latency was.
#[derive(Debug, Default, Clone, Copy)]
pub struct MonotonicClock;

/// CLOCK_MONOTONIC now, ns. No allocation.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec into the valid pointer.
    #[allow(unsafe_code)]
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        monotonic_ns()
    }

    fn sleep_until(&mut self, t_ns: u64) {
        let ts = libc::timespec {
            tv_sec: (t_ns / 1_000_000_000) as libc::time_t,
            tv_nsec: (t_ns % 1_000_000_000) as libc::c_long,
        };
        // EINTR (a signal) returns early: sleep again to the same absolute
        // time, so the phase is kept.
        loop {
            // SAFETY: clock_nanosleep reads a valid timespec; the remainder
            // pointer may be null with TIMER_ABSTIME.
            #[allow(unsafe_code)]
            let rc = unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &ts,
                    core::ptr::null_mut(),
                )
            };
            if rc != libc::EINTR {
                break;
            }
        }
    }
}

/// A clock for tests: time moves only when told to, or when slept on
/// (optionally oversleeping by a programmed lateness).
#[derive(Debug, Default, Clone)]
pub struct MockClock {
    /// Current time, ns.
    pub now: u64,
    /// Added to every sleep's target (simulated wake-up latency), ns.
    pub lateness: u64,
}

impl Clock for MockClock {
    fn now_ns(&self) -> u64 {
        self.now
    }

    fn spin_until(&mut self, t_ns: u64) {
        self.now = self.now.max(t_ns);
    }

    fn sleep_until(&mut self, t_ns: u64) {
        if t_ns > self.now {
            self.now = t_ns + self.lateness;
        } else {
            self.now += self.lateness;
        }
    }
}
