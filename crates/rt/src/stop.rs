//! A stop request from SIGINT or SIGTERM, polled by the loops so that they
//! end at a period boundary and write everything recorded so far.

use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    // Only an atomic store: async-signal-safe.
    STOP.store(true, Ordering::Relaxed);
}

/// Routes SIGINT and SIGTERM to [`stop_requested`] instead of killing the
/// process. Call once at start.
pub fn install_stop_handler() {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: installs a handler that only stores to an atomic.
        #[allow(unsafe_code)]
        unsafe {
            let mut action: libc::sigaction = core::mem::zeroed();
            action.sa_sigaction = on_signal as *const () as usize;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(sig, &action, core::ptr::null_mut());
        }
    }
}

/// True once SIGINT or SIGTERM has arrived (or [`request_stop`] was called).
pub fn stop_requested() -> bool {
    STOP.load(Ordering::Relaxed)
}

/// Asks the loops to stop, as a signal would.
pub fn request_stop() {
    STOP.store(true, Ordering::Relaxed);
}

/// Ends this process at once with SIGKILL, as `kill -9` would: no
/// destructors, no files, shared-memory resources left behind. For fault
/// injection only.
pub fn kill_self() -> ! {
    // SAFETY: sends SIGKILL to this process; nothing runs after it.
    #[allow(unsafe_code)]
    unsafe {
        libc::kill(libc::getpid(), libc::SIGKILL);
    }
    // SIGKILL cannot be caught; should delivery lag, do not return.
    std::process::abort()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_signal_sets_the_flag() {
        install_stop_handler();
        assert!(!stop_requested());
        // SAFETY: raises SIGTERM at this process, whose handler we own.
        #[allow(unsafe_code)]
        unsafe {
            libc::raise(libc::SIGTERM);
        }
        assert!(stop_requested());
    }
}
