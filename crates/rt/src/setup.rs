//! Real-time setup of the calling thread, each step reporting what it
//! actually got (a refused step falls back, with a warning, and the loop
//! runs anyway: this is a development machine as often as a real cell).
//!
//! Two entry points do the same steps and differ only in who holds the
//! CPU latency request (the one step that lasts only as long as an open
//! descriptor): [`apply_scoped`] hands it back in an [`RtSetup`], released
//! when that is dropped; [`apply`] keeps it for the rest of the process
//! (until [`crate::release_cpu_latency`] or exit) and returns the report
//! alone.

use std::fmt;
use std::path::Path;

use crate::pm_qos::{self, CPU_DMA_LATENCY, CpuLatencyRequest, DEFAULT_CPU_LATENCY_US};

/// The SCHED_FIFO priority of [`RtRequest::realtime`]: cyclictest's `-p80`,
/// above threaded interrupt handlers (FIFO 50 by default), with room left
/// above it for anything that must preempt the loop.
pub const DEFAULT_FIFO_PRIORITY: i32 = 80;

/// The stack prefault of [`RtRequest::realtime`]: 256 KiB.
pub const DEFAULT_PREFAULT_STACK: usize = 256 * 1024;

/// What to ask for. `RtRequest::default()` (the same as [`RtRequest::none`])
/// asks for nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RtRequest {
    /// mlockall(MCL_CURRENT | MCL_FUTURE): no page faults in the loop.
    pub lock_memory: bool,
    /// Bytes of stack to touch now, so the loop's stack is resident.
    pub prefault_stack: usize,
    /// Pin the thread to this CPU.
    pub cpu: Option<usize>,
    /// SCHED_FIFO at this priority (1..99).
    pub fifo_priority: Option<i32>,
    /// PM QoS CPU latency target in µs, held on `/dev/cpu_dma_latency`
    /// (system-wide; see [`CpuLatencyRequest`]). None: not asked.
    pub cpu_latency_us: Option<u32>,
}

impl RtRequest {
    /// The documented real-time default: SCHED_FIFO at
    /// [`DEFAULT_FIFO_PRIORITY`] (80), mlockall, [`DEFAULT_PREFAULT_STACK`]
    /// of stack prefaulted, pinned to `cpu` if given, and the CPU latency
    /// request at [`DEFAULT_CPU_LATENCY_US`] (0 µs).
    pub fn realtime(cpu: Option<usize>) -> Self {
        Self {
            lock_memory: true,
            prefault_stack: DEFAULT_PREFAULT_STACK,
            cpu,
            fifo_priority: Some(DEFAULT_FIFO_PRIORITY),
            cpu_latency_us: Some(DEFAULT_CPU_LATENCY_US),
        }
    }

    /// Nothing asked for (`--no-rt`): every step is reported as not
    /// requested.
    pub fn none() -> Self {
        Self::default()
    }
}

/// The CPUs the two loops are pinned to by default: the first two this
/// process may run on, or `None` on a one-CPU machine (both loops then
/// share it, unpinned). Lists the CPUs, which allocates: call it before
/// the loop.
pub fn default_loop_cpus() -> Option<[usize; 2]> {
    let ids = core_affinity::get_core_ids()?;
    match ids.as_slice() {
        [a, b, ..] => Some([a.id, b.id]),
        _ => None,
    }
}

/// The result of one step.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// Not asked for.
    NotRequested,
    /// Done; what was got.
    Applied(String),
    /// Refused by the system; why (the loop falls back and runs).
    Refused(String),
}

impl fmt::Display for Outcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotRequested => write!(f, "not requested"),
            Self::Applied(s) => write!(f, "{s}"),
            Self::Refused(s) => write!(f, "REFUSED: {s}"),
        }
    }
}

/// What the setup got, step by step.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RtReport {
    /// Memory locking.
    pub memory: Outcome,
    /// Stack prefault.
    pub stack: Outcome,
    /// CPU pinning.
    pub cpu: Outcome,
    /// Scheduling policy and priority, as read back from the kernel.
    pub scheduler: Outcome,
    /// The PM QoS CPU latency request (`held at 0 µs`, or why not).
    pub cpu_latency: Outcome,
}

/// How to grant each step, for the warning line of a refused one.
const HINTS: [(&str, &str); 5] = [
    (
        "memory lock",
        "raise the memlock limit (ulimit -l unlimited, or memlock in \
         /etc/security/limits.conf) or grant CAP_IPC_LOCK",
    ),
    ("stack prefault", "nothing to grant"),
    (
        "CPU pinning",
        "choose a CPU in the process's allowed set (taskset -p, the cgroup's cpuset)",
    ),
    (
        "scheduler",
        "grant CAP_SYS_NICE (setcap cap_sys_nice+ep on the binary) or an rtprio \
         limit (ulimit -r 99, rtprio in /etc/security/limits.conf)",
    ),
    (
        "CPU latency request",
        "run as root or give the user write access to /dev/cpu_dma_latency (a udev \
         rule: KERNEL==\"cpu_dma_latency\", GROUP=\"realtime\", MODE=\"0660\"); a \
         missing file means a kernel without PM QoS",
    ),
];

impl RtReport {
    /// The report of a request for nothing: every step not requested.
    pub fn not_requested() -> Self {
        Self {
            memory: Outcome::NotRequested,
            stack: Outcome::NotRequested,
            cpu: Outcome::NotRequested,
            scheduler: Outcome::NotRequested,
            cpu_latency: Outcome::NotRequested,
        }
    }

    /// One warning line per refused step: what, why, and how to grant it.
    pub fn warnings(&self) -> Vec<String> {
        [
            &self.memory,
            &self.stack,
            &self.cpu,
            &self.scheduler,
            &self.cpu_latency,
        ]
        .iter()
        .zip(HINTS)
        .filter_map(|(o, (what, hint))| match o {
            Outcome::Refused(why) => Some(format!(
                "{what} refused ({why}); running without it. To grant: {hint}"
            )),
            _ => None,
        })
        .collect()
    }
}

/// A real-time setup whose CPU latency request lives as long as this value
/// (see [`apply_scoped`]).
#[derive(Debug)]
#[must_use = "dropping the setup releases its CPU latency request"]
pub struct RtSetup {
    /// What each step got.
    pub report: RtReport,
    cpu_latency: Option<CpuLatencyRequest>,
}

impl RtSetup {
    /// The held CPU latency request, if it was asked for and obtained.
    pub fn cpu_latency(&self) -> Option<&CpuLatencyRequest> {
        self.cpu_latency.as_ref()
    }

    /// Releases the CPU latency request now and returns the report (the
    /// scheduler, pinning and memory lock stay as they are: they belong to
    /// the thread and the process, not to this value).
    pub fn release(self) -> RtReport {
        self.report
    }
}

fn errno_text() -> String {
    std::io::Error::last_os_error().to_string()
}

#[inline(never)]
fn touch_stack(bytes: usize) -> usize {
    // Touch one byte per page of a stack buffer of up to 1 MiB.
    const MAX: usize = 1 << 20;
    let mut buf = [0u8; MAX];
    let n = bytes.min(MAX);
    for i in (0..n).step_by(4096) {
        buf[i] = 1;
    }
    std::hint::black_box(&buf);
    n
}

/// Applies `req` to the calling thread (scheduler, pinning, stack) and
/// process (memory lock, CPU latency request, which is system-wide), and
/// hands back the CPU latency request: it is held until the returned
/// [`RtSetup`] is dropped. Keep that value alive for the whole loop.
pub fn apply_scoped(req: &RtRequest) -> RtSetup {
    apply_scoped_at(Path::new(CPU_DMA_LATENCY), req)
}

/// [`apply_scoped`] with the CPU latency request on another path (tests).
pub(crate) fn apply_scoped_at(dev: &Path, req: &RtRequest) -> RtSetup {
    let mut report = thread_steps(req);
    let (outcome, held) = pm_qos::request(dev, req.cpu_latency_us);
    report.cpu_latency = outcome;
    RtSetup {
        report,
        cpu_latency: held,
    }
}

/// Applies `req` as [`apply_scoped`] does, but keeps the CPU latency
/// request for the rest of the process: until
/// [`crate::release_cpu_latency`] or exit. Asking again for a target
/// already held this way reuses its descriptor. For loops that are whole
/// processes; where the request must end with the loop, use
/// [`apply_scoped`].
pub fn apply(req: &RtRequest) -> RtReport {
    apply_at(Path::new(CPU_DMA_LATENCY), req)
}

/// [`apply`] with the CPU latency request on another path (tests).
pub(crate) fn apply_at(dev: &Path, req: &RtRequest) -> RtReport {
    let mut report = thread_steps(req);
    report.cpu_latency = pm_qos::request_for_process(dev, req.cpu_latency_us);
    report
}

/// The steps other than the CPU latency request.
fn thread_steps(req: &RtRequest) -> RtReport {
    let memory = if req.lock_memory {
        // SAFETY: mlockall takes flags only.
        #[allow(unsafe_code)]
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if rc == 0 {
            Outcome::Applied("mlockall(current|future)".into())
        } else {
            Outcome::Refused(errno_text())
        }
    } else {
        Outcome::NotRequested
    };
    let stack = if req.prefault_stack > 0 {
        Outcome::Applied(format!(
            "{} KiB touched",
            touch_stack(req.prefault_stack) / 1024
        ))
    } else {
        Outcome::NotRequested
    };
    let cpu = match req.cpu {
        None => Outcome::NotRequested,
        Some(c) => match core_affinity::get_core_ids() {
            None => Outcome::Refused("cannot list CPUs".into()),
            Some(ids) => match ids.into_iter().find(|id| id.id == c) {
                None => Outcome::Refused(format!("no CPU {c} available to this process")),
                Some(id) => {
                    if core_affinity::set_for_current(id) {
                        Outcome::Applied(format!("pinned to CPU {c}"))
                    } else {
                        Outcome::Refused(format!("could not pin to CPU {c}"))
                    }
                }
            },
        },
    };
    let scheduler = match req.fifo_priority {
        None => Outcome::NotRequested,
        Some(p) => {
            let param = libc::sched_param { sched_priority: p };
            // SAFETY: sched_setscheduler on the calling thread (pid 0) with
            // a valid parameter struct.
            #[allow(unsafe_code)]
            let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
            if rc != 0 {
                Outcome::Refused(format!("SCHED_FIFO {p}: {}", errno_text()))
            } else {
                // Read back what the kernel actually gave.
                let mut got = libc::sched_param { sched_priority: 0 };
                // SAFETY: as above, reading into a valid struct.
                #[allow(unsafe_code)]
                let (policy, _) = unsafe {
                    (
                        libc::sched_getscheduler(0),
                        libc::sched_getparam(0, &mut got),
                    )
                };
                if policy == libc::SCHED_FIFO && got.sched_priority == p {
                    Outcome::Applied(format!("SCHED_FIFO priority {p}"))
                } else {
                    Outcome::Refused(format!(
                        "asked SCHED_FIFO {p}, got policy {policy} priority {}",
                        got.sched_priority
                    ))
                }
            }
        }
    };
    RtReport {
        memory,
        stack,
        cpu,
        scheduler,
        cpu_latency: Outcome::NotRequested,
    }
}

/// Makes glibc's malloc keep one arena for every thread of the process.
/// Call it before starting a second thread that allocates (the plant's
/// record writer): each further thread would get an arena of its own,
/// 64 MB of address space, which `mlockall` counts as locked memory
/// (VmLck) although almost none of it is ever touched. The loops do not
/// allocate, so the arena's lock is never theirs to wait on.
pub fn one_malloc_arena() {
    // SAFETY: mallopt takes two integers and changes a malloc parameter.
    #[cfg(target_env = "gnu")]
    #[allow(unsafe_code)]
    unsafe {
        libc::mallopt(libc::M_ARENA_MAX, 1);
    }
}

/// Gives the heap pages malloc holds free back to the system
/// (`malloc_trim`): for a long-lived process that frees a large structure
/// now and then (the recorder, each piece's writer index), whose resident
/// memory would otherwise stay at its largest. Not for a loop: it takes
/// malloc's lock. A no-op outside glibc.
pub fn release_free_heap() {
    // SAFETY: malloc_trim takes an integer and releases free pages only.
    #[cfg(target_env = "gnu")]
    #[allow(unsafe_code)]
    unsafe {
        libc::malloc_trim(0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pm_qos::{TEST_DEVICE, read_cpu_latency_us, release_cpu_latency};

    const MISSING: &str = "/nonexistent/flexloop/cpu_dma_latency";

    #[test]
    fn nothing_requested_touches_nothing() {
        let r = apply(&RtRequest::default());
        assert_eq!(r, RtReport::not_requested());
        assert!(r.warnings().is_empty());
        let s = apply_scoped(&RtRequest::none());
        assert_eq!(s.report, RtReport::not_requested());
        assert!(s.cpu_latency().is_none());
    }

    #[test]
    fn pinning_to_a_cpu_that_does_not_exist_is_refused_not_fatal() {
        let r = apply(&RtRequest {
            cpu: Some(100_000),
            prefault_stack: 64 * 1024,
            ..RtRequest::default()
        });
        assert!(matches!(r.cpu, Outcome::Refused(_)), "{r:?}");
        assert_eq!(r.stack, Outcome::Applied("64 KiB touched".into()));
        assert_eq!(r.warnings().len(), 1);
        assert!(r.warnings()[0].starts_with("CPU pinning refused"));
    }

    #[test]
    fn the_realtime_default_is_the_documented_one() {
        let r = RtRequest::realtime(Some(1));
        assert_eq!(
            r,
            RtRequest {
                lock_memory: true,
                prefault_stack: 256 * 1024,
                cpu: Some(1),
                fifo_priority: Some(80),
                cpu_latency_us: Some(0),
            }
        );
        assert_eq!(RtRequest::realtime(None).cpu, None);
        assert_eq!(RtRequest::none(), RtRequest::default());
        assert_eq!(RtRequest::none().cpu_latency_us, None);
    }

    #[test]
    fn every_refused_step_warns_once_with_how_to_grant_it() {
        let no = |s: &str| Outcome::Refused(s.into());
        let r = RtReport {
            memory: no("Cannot allocate memory"),
            stack: Outcome::Applied("256 KiB touched".into()),
            cpu: no("no CPU 7"),
            scheduler: no("SCHED_FIFO 80: Operation not permitted"),
            cpu_latency: no("cannot open /dev/cpu_dma_latency for writing: Permission denied"),
        };
        let w = r.warnings();
        assert_eq!(w.len(), 4, "{w:#?}");
        for (line, (what, key)) in w.iter().zip([
            ("memory lock", "memlock"),
            ("CPU pinning", "cpuset"),
            ("scheduler", "CAP_SYS_NICE"),
            ("CPU latency request", "udev"),
        ]) {
            assert!(line.starts_with(&format!("{what} refused (")), "{line}");
            assert!(line.contains("To grant: ") && line.contains(key), "{line}");
            assert!(!line.contains('\n'), "one line: {line}");
        }
        assert!(w[2].contains("ulimit -r"), "{}", w[2]);
    }

    #[test]
    fn a_refused_cpu_latency_request_is_reported_and_the_rest_goes_on() {
        let req = RtRequest {
            prefault_stack: 64 * 1024,
            cpu_latency_us: Some(0),
            ..RtRequest::none()
        };
        let s = apply_scoped_at(Path::new(MISSING), &req);
        assert!(s.cpu_latency().is_none());
        assert!(matches!(&s.report.cpu_latency, Outcome::Refused(w) if w.contains(MISSING)));
        assert_eq!(s.report.stack, Outcome::Applied("64 KiB touched".into()));
        let w = s.report.warnings();
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(
            w[0].starts_with("CPU latency request refused (no "),
            "{}",
            w[0]
        );

        // The process-wide form keeps nothing when refused.
        let _device = TEST_DEVICE.lock().unwrap_or_else(|p| p.into_inner());
        release_cpu_latency();
        let r = apply_at(Path::new(MISSING), &req);
        assert!(matches!(r.cpu_latency, Outcome::Refused(_)), "{r:?}");
        assert_eq!(release_cpu_latency(), 0);
    }

    #[test]
    fn a_scoped_setup_holds_the_request_until_dropped() {
        if !Path::new(CPU_DMA_LATENCY).exists() {
            println!("skipped: no {CPU_DMA_LATENCY} on this machine");
            return;
        }
        let _device = TEST_DEVICE.lock().unwrap_or_else(|p| p.into_inner());
        let before = read_cpu_latency_us().ok();
        let s = apply_scoped(&RtRequest {
            cpu_latency_us: Some(0),
            ..RtRequest::none()
        });
        match &s.report.cpu_latency {
            Outcome::Applied(got) => assert_eq!(got, "held at 0 µs"),
            Outcome::Refused(why) => {
                println!("skipped: the request is refused here ({why})");
                return;
            }
            Outcome::NotRequested => panic!("asked for, reported as not requested"),
        }
        assert_eq!(s.cpu_latency().map(|h| h.target_us()), Some(0));
        let Some(before) = before else {
            println!("skipped the read-back: {CPU_DMA_LATENCY} cannot be read here");
            return;
        };
        assert_eq!(read_cpu_latency_us().unwrap(), 0, "while held");
        let report = s.release();
        assert!(report.warnings().is_empty());
        if before == 0 {
            println!("another process holds the request at 0 µs: its release cannot be seen");
        } else {
            assert_eq!(read_cpu_latency_us().unwrap(), before, "after release");
        }
    }
}
