//! The CPU time this process, or one of its threads, has used
//! (`getrusage`), so a wait strategy's cost is seen beside its latency;
//! and the time a hypervisor took each CPU away (`steal` in /proc/stat),
//! so a VM's late wake-ups can be told from the loop's own.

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

/// The time each CPU has been stolen so far, s, by CPU number: what the
/// hypervisor ran instead of this VM while it had work (the 8th field of
/// a `cpuN` line of /proc/stat, in clock ticks). Empty where the kernel
/// does not say (not Linux, no /proc); a CPU whose line is missing or
/// damaged counts 0. Not for a real-time path: it reads a file.
pub fn steal_s() -> Vec<f64> {
    std::fs::read_to_string("/proc/stat").map_or_else(|_| Vec::new(), |t| parse_steal(&t))
}

/// What each CPU has had stolen since `before` (an earlier
/// [`steal_s`]), ms, by CPU number; a counter that went back counts 0.
pub fn steal_since_ms(before: &[f64]) -> Vec<f64> {
    steal_s()
        .iter()
        .zip(before)
        .map(|(now, then)| ((now - then).max(0.0) * 1e3).round())
        .collect()
}

/// [`steal_s`] from the text of /proc/stat.
fn parse_steal(text: &str) -> Vec<f64> {
    // The kernel reports in USER_HZ, 100 on every Linux ABI.
    const TICKS_PER_S: f64 = 100.0;
    /// More CPUs than any machine this runs on: a bound on a damaged file.
    const MAX_CPUS: usize = 4096;
    let mut steal = Vec::new();
    for line in text.lines() {
        let mut words = line.split_ascii_whitespace();
        let Some(cpu) = words.next().and_then(|w| w.strip_prefix("cpu")) else {
            continue;
        };
        let Ok(n) = cpu.parse::<usize>() else {
            continue; // the "cpu" line of all of them
        };
        if n >= MAX_CPUS {
            continue;
        }
        let ticks = words
            .nth(7)
            .and_then(|w| w.parse::<u64>().ok())
            .unwrap_or(0);
        if steal.len() <= n {
            steal.resize(n + 1, 0.0);
        }
        steal[n] = ticks as f64 / TICKS_PER_S;
    }
    steal
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steal_is_read_per_cpu_and_a_damaged_line_counts_nothing() {
        let text = "cpu  1 2 3 4 5 6 7 900 0 0\n\
                    cpu0 1 2 3 4 5 6 7 150 0 0\n\
                    cpu1 1 2 3 4 5 6 7 750 0 0\n\
                    cpu3 1 2 x\n\
                    cpu99999 1 2 3 4 5 6 7 8\n\
                    intr 12 34\n";
        assert_eq!(parse_steal(text), [1.5, 7.5, 0.0, 0.0]);
        assert!(parse_steal("").is_empty());
        if std::path::Path::new("/proc/stat").exists() {
            assert!(!steal_s().is_empty());
        }
    }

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
