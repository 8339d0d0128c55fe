//! The few system calls this crate makes itself: the monotonic clock and a
//! nanosecond-resolution wait on a file descriptor. All `unsafe` code of the
//! crate is here.

#![allow(unsafe_code)]

use iceoryx2::prelude::FileDescriptorBased;

const NS_PER_S: u64 = 1_000_000_000;

/// CLOCK_MONOTONIC in nanoseconds. No allocation, no lock, no panic.
pub(crate) fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec that outlives the call.
    // CLOCK_MONOTONIC always exists on Linux, so the call cannot fail with a
    // valid pointer; `ts` stays zero if it ever did.
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    (ts.tv_sec as u64)
        .wrapping_mul(NS_PER_S)
        .wrapping_add(ts.tv_nsec as u64)
}

/// This process's effective user id.
pub(crate) fn effective_uid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

/// The raw descriptor of an iceoryx2 listener (its unix datagram socket).
/// It stays valid as long as the listener lives.
pub(crate) fn raw_fd<T: FileDescriptorBased>(port: &T) -> i32 {
    // SAFETY: `native_handle` is unsafe only because the caller could close
    // the descriptor behind its owner's back; we never close it, we only
    // poll it while the owning listener is alive (both live in the same
    // ports struct, see `plant.rs` and `controller.rs`, or the listener is
    // borrowed for the wait, see `wait_on_listener` in `wake.rs`).
    unsafe { port.file_descriptor().native_handle() }
}

/// What [`wait_readable`] saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Poll {
    /// The descriptor has data (a notification) to read.
    Readable,
    /// The timeout passed, or a signal interrupted the wait: re-check the
    /// clock.
    TimedOutOrInterrupted,
}

/// Waits until `fd` is readable or `timeout_ns` passed (`None`: no
/// timeout). Uses `ppoll`, whose timeout is a `timespec` served by a
/// high-resolution timer, unlike `SO_RCVTIMEO` (what iceoryx2's
/// `Listener::timed_wait` uses, rounded up to the kernel tick) or the
/// WaitSet (whole milliseconds). No allocation.
pub(crate) fn wait_readable(fd: i32, timeout_ns: Option<u64>) -> Result<Poll, &'static str> {
    let mut pfd = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    let ts;
    let ts_ptr: *const libc::timespec = match timeout_ns {
        Some(ns) => {
            ts = libc::timespec {
                tv_sec: (ns / NS_PER_S) as libc::time_t,
                tv_nsec: (ns % NS_PER_S) as libc::c_long,
            };
            &ts
        }
        None => core::ptr::null(),
    };
    // SAFETY: `pfd` is one valid pollfd (nfds = 1); `ts_ptr` is null or
    // points at `ts`, which lives until the end of this function; a null
    // signal mask keeps the thread's mask.
    let rc = unsafe { libc::ppoll(&mut pfd, 1, ts_ptr, core::ptr::null()) };
    if rc > 0 {
        if pfd.revents & libc::POLLNVAL != 0 {
            return Err("the listener's file descriptor is not open");
        }
        return Ok(Poll::Readable);
    }
    if rc == 0 {
        return Ok(Poll::TimedOutOrInterrupted);
    }
    // `last_os_error` reads errno into a plain integer: no allocation.
    match std::io::Error::last_os_error().raw_os_error() {
        Some(libc::EINTR) => Ok(Poll::TimedOutOrInterrupted),
        _ => Err("ppoll on the listener's file descriptor failed"),
    }
}
