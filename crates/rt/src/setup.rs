//! Real-time setup of the calling thread, each step reporting what it
//! actually got (a refused step falls back, with a warning, and the loop
//! runs anyway: this is a development machine as often as a real cell).

use std::fmt;

/// What to ask for.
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
}

impl RtReport {
    /// One warning line per refused step.
    pub fn warnings(&self) -> Vec<String> {
        [
            ("memory lock", &self.memory),
            ("stack prefault", &self.stack),
            ("CPU pinning", &self.cpu),
            ("scheduler", &self.scheduler),
        ]
        .iter()
        .filter_map(|(what, o)| match o {
            Outcome::Refused(why) => Some(format!("{what} refused ({why}); running without it")),
            _ => None,
        })
        .collect()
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

/// Applies `req` to the calling thread.
pub fn apply(req: &RtRequest) -> RtReport {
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
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_requested_touches_nothing() {
        let r = apply(&RtRequest::default());
        assert_eq!(r.memory, Outcome::NotRequested);
        assert!(r.warnings().is_empty());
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
    }
}
