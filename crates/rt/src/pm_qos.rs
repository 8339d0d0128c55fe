//! The PM QoS CPU latency request: `/dev/cpu_dma_latency` held open with
//! a 32-bit target in microseconds, as cyclictest does (unless given
//! `--laptop`) and as real-time robot controllers do.
//!
//! While at least one descriptor is open on the device, the kernel keeps
//! every CPU out of idle states whose exit latency exceeds the lowest target
//! written (0: no idle state deeper than polling; in a VM, no halt that hands
//! the vCPU back to the host). The request is system-wide, not per thread
//! or per CPU, and closing the descriptor withdraws it, so it lives exactly
//! as long as a [`CpuLatencyRequest`] value.
//!
//! The per-CPU files `/sys/devices/system/cpu/cpu*/power/pm_qos_resume_latency_us`
//! are a different constraint (a device resume latency set by writing the
//! file, which persists after the writer exits); they do not show this
//! request. Reading `/dev/cpu_dma_latency` does: [`read_cpu_latency_us`].

use std::fs::{File, OpenOptions};
use std::io::{self, Read, Write};
use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use crate::setup::Outcome;

/// The kernel's CPU latency QoS device.
pub const CPU_DMA_LATENCY: &str = "/dev/cpu_dma_latency";

/// The target asked for by default: 0 µs, as cyclictest asks.
pub const DEFAULT_CPU_LATENCY_US: u32 = 0;

/// A held CPU latency request: the open descriptor on
/// `/dev/cpu_dma_latency` (or another path, for tests). Dropping it closes
/// the descriptor, which releases the request.
#[derive(Debug)]
#[must_use = "the request is released when this value is dropped"]
pub struct CpuLatencyRequest {
    file: File,
    path: PathBuf,
    target_us: u32,
}

impl CpuLatencyRequest {
    /// Opens [`CPU_DMA_LATENCY`] and writes `target_us`; see [`Self::hold_at`].
    pub fn hold(target_us: u32) -> Result<Self, String> {
        Self::hold_at(CPU_DMA_LATENCY, target_us)
    }

    /// Opens `path` for writing, checks that it is a character device,
    /// writes `target_us` as the kernel's binary form (a native-endian
    /// 32-bit signed integer, 4 bytes) and keeps the descriptor. Where the
    /// effective value can be read back from `path`, checks that it is at
    /// most `target_us`. On failure, the reason, worded for a report
    /// (missing file, permission, ...).
    pub fn hold_at(path: impl AsRef<Path>, target_us: u32) -> Result<Self, String> {
        let path = path.as_ref();
        let shown = path.display();
        let value = i32::try_from(target_us).map_err(|_| {
            format!("target {target_us} µs is beyond the kernel's range (0..=2^31-1)")
        })?;
        let mut file = OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|e| open_refusal(path, &e))?;
        let is_device = file
            .metadata()
            .map(|m| m.file_type().is_char_device())
            .map_err(|e| format!("cannot stat {shown}: {e}"))?;
        if !is_device {
            return Err(format!(
                "{shown} is not a character device (not the kernel's PM QoS interface)"
            ));
        }
        match file.write(&value.to_ne_bytes()) {
            Ok(4) => {}
            Ok(n) => return Err(format!("short write to {shown} ({n} of 4 bytes)")),
            Err(e) => return Err(format!("cannot write {target_us} µs to {shown}: {e}")),
        }
        // Read back through a second descriptor (opening one adds a request
        // at the kernel's default, the loosest value, so it cannot lower
        // the aggregate). Kernels or devices that give no 4-byte answer are
        // taken at their word.
        if let Ok(effective) = read_cpu_latency_at(path)
            && effective > target_us
        {
            return Err(format!(
                "wrote {target_us} µs to {shown} but the kernel reads back {effective} µs"
            ));
        }
        Ok(Self {
            file,
            path: path.to_path_buf(),
            target_us,
        })
    }

    /// The target written, µs.
    pub fn target_us(&self) -> u32 {
        self.target_us
    }

    /// The path held open.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The report line for a held request: `held at N µs`.
    pub fn outcome(&self) -> Outcome {
        Outcome::Applied(format!("held at {} µs", self.target_us))
    }

    /// Releases the request now (the same as dropping it).
    pub fn release(self) {
        drop(self.file);
    }
}

fn open_refusal(path: &Path, e: &io::Error) -> String {
    let shown = path.display();
    match e.kind() {
        io::ErrorKind::NotFound => {
            format!("no {shown} (kernel without CPU latency QoS?): {e}")
        }
        io::ErrorKind::PermissionDenied => {
            format!("cannot open {shown} for writing: {e}")
        }
        _ => format!("cannot open {shown}: {e}"),
    }
}

/// Asks for `target_us` (None: asks nothing) and says what was got; the
/// guard, if any, holds the request.
pub(crate) fn request(path: &Path, target_us: Option<u32>) -> (Outcome, Option<CpuLatencyRequest>) {
    match target_us {
        None => (Outcome::NotRequested, None),
        Some(t) => match CpuLatencyRequest::hold_at(path, t) {
            Ok(held) => (held.outcome(), Some(held)),
            Err(why) => (Outcome::Refused(why), None),
        },
    }
}

/// The current effective (system-wide, lowest held) CPU latency target in
/// µs, read from [`CPU_DMA_LATENCY`]. With no request held, the kernel
/// reports its default, 2,000,000,000 µs on current kernels.
pub fn read_cpu_latency_us() -> io::Result<u32> {
    read_cpu_latency_at(CPU_DMA_LATENCY)
}

/// [`read_cpu_latency_us`] at another path: reads exactly 4 bytes as a
/// native-endian 32-bit integer. An error if the device gives fewer bytes
/// (not every kernel lets it be read) or a negative value.
pub fn read_cpu_latency_at(path: impl AsRef<Path>) -> io::Result<u32> {
    let mut buf = [0u8; 4];
    File::open(path.as_ref())?.read_exact(&mut buf)?;
    u32::try_from(i32::from_ne_bytes(buf))
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidData, "negative CPU latency read back"))
}

/// Requests held for the whole process by [`crate::apply`]: at most one
/// per distinct target.
static PROCESS_HELD: Mutex<Vec<CpuLatencyRequest>> = Mutex::new(Vec::new());

/// Tests that hold or read the real device run one at a time (the request
/// is system-wide and the process slot is shared).
#[cfg(test)]
pub(crate) static TEST_DEVICE: Mutex<()> = Mutex::new(());

/// For [`crate::apply`]: asks for `target_us` and keeps the guard in the
/// process-wide slot; a target already held there is not asked again.
pub(crate) fn request_for_process(path: &Path, target_us: Option<u32>) -> Outcome {
    let Some(t) = target_us else {
        return Outcome::NotRequested;
    };
    let mut held = PROCESS_HELD.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(r) = held.iter().find(|r| r.target_us == t && r.path == path) {
        return r.outcome();
    }
    let (outcome, guard) = request(path, Some(t));
    held.extend(guard);
    outcome
}

/// Releases every CPU latency request that [`crate::apply`] holds for the
/// process (those of [`crate::apply_scoped`] live in their [`crate::RtSetup`]).
/// Returns how many descriptors were closed. Without this call they are
/// released when the process exits.
pub fn release_cpu_latency() -> usize {
    let mut held = PROCESS_HELD.lock().unwrap_or_else(|p| p.into_inner());
    let n = held.len();
    held.clear();
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    fn device_or_skip() -> Option<std::sync::MutexGuard<'static, ()>> {
        if !Path::new(CPU_DMA_LATENCY).exists() {
            println!("skipped: no {CPU_DMA_LATENCY} on this machine");
            return None;
        }
        Some(TEST_DEVICE.lock().unwrap_or_else(|p| p.into_inner()))
    }

    #[test]
    fn a_held_request_reads_back_and_its_release_restores_the_previous_value() {
        let Some(_device) = device_or_skip() else {
            return;
        };
        let before = match read_cpu_latency_us() {
            Ok(v) => v,
            Err(e) => {
                println!("skipped: {CPU_DMA_LATENCY} cannot be read back here ({e})");
                return;
            }
        };
        let held = match CpuLatencyRequest::hold(0) {
            Ok(h) => h,
            Err(why) => {
                // Not root, no udev rule: the refusal is what is tested then.
                println!("skipped: the request is refused here ({why})");
                return;
            }
        };
        assert_eq!(held.outcome(), Outcome::Applied("held at 0 µs".into()));
        assert_eq!(held.target_us(), 0);
        assert_eq!(read_cpu_latency_us().unwrap(), 0, "while held");
        held.release();
        let after = read_cpu_latency_us().unwrap();
        if before == 0 {
            println!("another process holds the request at 0 µs: its release cannot be seen");
        } else {
            assert_eq!(
                after, before,
                "after release (unless another process changed its own request meanwhile)"
            );
        }
    }

    #[test]
    fn a_guard_holds_until_dropped() {
        let Some(_device) = device_or_skip() else {
            return;
        };
        let Ok(before) = read_cpu_latency_us() else {
            println!("skipped: {CPU_DMA_LATENCY} cannot be read back here");
            return;
        };
        if before <= 5 {
            println!("skipped: another process holds {before} µs, lower than this test's 5");
            return;
        }
        {
            let Ok(_held) = CpuLatencyRequest::hold(5) else {
                println!("skipped: the request is refused here");
                return;
            };
            assert!(read_cpu_latency_us().unwrap() <= 5);
        }
        assert_eq!(read_cpu_latency_us().unwrap(), before);
    }

    #[test]
    fn a_missing_device_is_refused_with_the_reason() {
        let path = "/nonexistent/flexloop/cpu_dma_latency";
        let (o, guard) = request(Path::new(path), Some(0));
        assert!(guard.is_none());
        match o {
            Outcome::Refused(why) => {
                assert!(why.contains(path) && why.contains("no "), "{why}")
            }
            other => panic!("not refused: {other:?}"),
        }
    }

    #[test]
    fn a_directory_or_a_plain_file_is_refused() {
        let dir = std::env::temp_dir();
        let (o, g) = request(&dir, Some(0));
        assert!(matches!(o, Outcome::Refused(_)) && g.is_none(), "{o:?}");

        let file = dir.join(format!("flexloop-rt-pmqos-{}", std::process::id()));
        std::fs::write(&file, [0u8; 4]).unwrap();
        let (o, g) = request(&file, Some(0));
        std::fs::remove_file(&file).unwrap();
        assert!(g.is_none());
        match o {
            Outcome::Refused(why) => assert!(why.contains("not a character device"), "{why}"),
            other => panic!("not refused: {other:?}"),
        }
    }

    #[test]
    fn a_target_beyond_the_kernel_range_is_refused_before_opening() {
        let (o, g) = request(Path::new("/nonexistent"), Some(u32::MAX));
        assert!(g.is_none());
        assert!(
            matches!(&o, Outcome::Refused(w) if w.contains("range")),
            "{o:?}"
        );
    }

    #[test]
    fn nothing_asked_is_not_requested() {
        let (o, g) = request(Path::new(CPU_DMA_LATENCY), None);
        assert_eq!(o, Outcome::NotRequested);
        assert!(g.is_none());
    }

    #[test]
    fn a_device_that_reads_back_nothing_is_an_error_not_a_value() {
        // /dev/null reads as end of file.
        assert!(read_cpu_latency_at("/dev/null").is_err());
    }

    #[test]
    fn the_process_slot_holds_once_per_target_and_releases() {
        let Some(_device) = device_or_skip() else {
            return;
        };
        let dev = Path::new(CPU_DMA_LATENCY);
        release_cpu_latency();
        let first = request_for_process(dev, Some(0));
        if let Outcome::Refused(why) = &first {
            println!("skipped: the request is refused here ({why})");
            return;
        }
        assert_eq!(first, Outcome::Applied("held at 0 µs".into()));
        assert_eq!(request_for_process(dev, Some(0)), first);
        if let Ok(v) = read_cpu_latency_us() {
            assert_eq!(v, 0, "held by the process slot");
        }
        assert_eq!(release_cpu_latency(), 1, "one descriptor for one target");
        assert_eq!(release_cpu_latency(), 0);
    }
}
