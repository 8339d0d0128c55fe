//! The CPU time this process, or one of its threads, has used
//! (`getrusage`), so a wait strategy's cost is seen beside its latency.

/// CPU time used so far, s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CpuTime {
    /// In user space.
    pub user_s: f64,
    /// In the kernel on the process's behalf.
    pub system_s: f64,
}

impl CpuTime {
    /// User and system time together, s.
    pub fn total_s(&self) -> f64 {
        self.user_s + self.system_s
    }
}

/// This process's CPU time, all its threads (zero if the call failed).
pub fn cpu_time() -> CpuTime {
    rusage(libc::RUSAGE_SELF)
}

/// The calling thread's CPU time (a loop's, without its process's other
/// threads).
pub fn thread_cpu_time() -> CpuTime {
    rusage(libc::RUSAGE_THREAD)
}

fn rusage(who: libc::c_int) -> CpuTime {
    // SAFETY: getrusage writes the struct it is given, which lives past
    // the call; a zeroed rusage is a valid value of it.
    #[allow(unsafe_code)]
    let u = unsafe {
        let mut u: libc::rusage = core::mem::zeroed();
        if libc::getrusage(who, &mut u) != 0 {
            return CpuTime::default();
        }
        u
    };
    let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    CpuTime {
        user_s: s(u.ru_utime),
        system_s: s(u.ru_stime),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn work_shows_as_user_time() {
        let before = cpu_time();
        let mut x = 0u64;
        let start = std::time::Instant::now();
        while start.elapsed() < std::time::Duration::from_millis(30) {
            x = x.wrapping_add(std::hint::black_box(1));
        }
        let after = cpu_time();
        assert!(x > 0);
        assert!(after.total_s() > before.total_s(), "{before:?} {after:?}");
        // A thread that sleeps takes none of it.
        let idle = std::thread::spawn(|| {
            let t0 = thread_cpu_time();
            std::thread::sleep(std::time::Duration::from_millis(30));
            thread_cpu_time().total_s() - t0.total_s()
        });
        assert!(idle.join().unwrap() < 0.02);
    }
}
