//! Where a result comes from: flexloop's version and commit, the kernel
//! and the CPU it ran on. Written into every summary.json and announced
//! to the recorder with the run's configuration.

use serde_json::{Value, json};

/// The first line of `path` that starts with `key`, after its `:`.
fn field(path: &str, key: &str) -> Option<String> {
    let text = std::fs::read_to_string(path).ok()?;
    let line = text.lines().find(|l| l.starts_with(key))?;
    Some(line.split_once(':')?.1.trim().to_string())
}

/// flexloop's version and commit, the kernel, the CPU model and count.
/// The real-time setup obtained is each process's `rt` beside it.
pub fn json() -> Value {
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .map(|s| s.trim().to_string())
        .ok();
    json!({
        "flexloop": env!("CARGO_PKG_VERSION"),
        "commit": env!("FLEXLOOP_COMMIT"),
        "kernel": kernel,
        "cpu_model": field("/proc/cpuinfo", "model name"),
        "cpus": std::thread::available_parallelism().map(|n| n.get()).ok(),
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn provenance_names_the_version_and_the_commit() {
        let p = super::json();
        assert_eq!(p["flexloop"], env!("CARGO_PKG_VERSION"));
        assert!(!p["commit"].as_str().unwrap().is_empty());
        // This project's machines are Linux: the kernel is known.
        assert!(p["kernel"].as_str().is_some_and(|k| !k.is_empty()), "{p}");
    }
}
