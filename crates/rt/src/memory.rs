//! A process's memory as the kernel counts it (/proc/self/status): what
//! each process of a run reports at its end, so that runs of different
//! lengths can be compared (their memory must not differ).

/// Resident, peak resident and locked memory, kB; `None` where the kernel
/// does not say (not Linux, or a field it lacks).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ProcessMemory {
    /// VmRSS: resident now.
    pub rss_kb: Option<u64>,
    /// VmHWM: the largest resident so far.
    pub peak_rss_kb: Option<u64>,
    /// VmLck: locked (mlockall).
    pub locked_kb: Option<u64>,
    /// RssAnon: the resident part that is the process's own (heap, stack),
    /// without shared memory (the iceoryx2 segments, which count in
    /// VmRSS once a page of them is touched) or mapped files.
    pub anon_rss_kb: Option<u64>,
}

/// This process's memory now. Allocates (it reads a file): not for a
/// loop.
///
/// ```
/// let m = flexloop_rt::process_memory();
/// if cfg!(target_os = "linux") {
///     assert!(m.rss_kb.unwrap() > 0);
///     assert!(m.peak_rss_kb >= m.rss_kb);
/// }
/// ```
pub fn process_memory() -> ProcessMemory {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    of_status(&status)
}

/// The figures of a /proc/PID/status text.
fn of_status(status: &str) -> ProcessMemory {
    let kb = |key: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(key)?.strip_prefix(':'))
            .and_then(|v| v.trim().strip_suffix("kB")?.trim().parse::<u64>().ok())
    };
    ProcessMemory {
        rss_kb: kb("VmRSS"),
        peak_rss_kb: kb("VmHWM"),
        locked_kb: kb("VmLck"),
        anon_rss_kb: kb("RssAnon"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_status_fields_are_read_and_missing_or_odd_ones_are_none() {
        let m = of_status(
            "Name:\tx\nVmHWM:\t   2048 kB\nVmRSS:\t1024 kB\nVmLck:\tmany kB\nRssAnon:\t512 kB\n",
        );
        assert_eq!(m.anon_rss_kb, Some(512));
        assert_eq!(m.rss_kb, Some(1024));
        assert_eq!(m.peak_rss_kb, Some(2048));
        assert_eq!(m.locked_kb, None);
        assert_eq!(of_status(""), ProcessMemory::default());
    }
}
